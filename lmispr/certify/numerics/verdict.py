"""The three-way verdict of a certification and the map from solver statuses to it."""

from __future__ import annotations

import enum
from typing import Any, Mapping

__all__ = ["Verdict", "SOLVER_STATUS_MAP", "map_solver_status"]


class Verdict(str, enum.Enum):
    """The three-way outcome of a certification."""

    CERTIFIED = "certified"
    REFUTED = "refuted"
    INCONCLUSIVE = "inconclusive"

    def __str__(self) -> str:
        return self.value


#: How a cvxpy solver status maps to a verdict. ``None`` means "no verdict
#: from the status": the margin ``t*`` and the independent check of ``P``
#: decide. No status maps to CERTIFIED, and any status not listed is
#: INCONCLUSIVE (see :func:`map_solver_status`). The margin program is always
#: feasible and bounded, so "infeasible" and "unbounded" mean solver failure.
SOLVER_STATUS_MAP: Mapping[str, Verdict | None] = {
    "optimal": None,
    "optimal_inaccurate": Verdict.INCONCLUSIVE,
    "infeasible": Verdict.INCONCLUSIVE,
    "infeasible_inaccurate": Verdict.INCONCLUSIVE,
    "unbounded": Verdict.INCONCLUSIVE,
    "unbounded_inaccurate": Verdict.INCONCLUSIVE,
    "infeasible_or_unbounded": Verdict.INCONCLUSIVE,
    "user_limit": Verdict.INCONCLUSIVE,
    "solver_error": Verdict.INCONCLUSIVE,
    "timeout": Verdict.INCONCLUSIVE,
    "too_slow": Verdict.INCONCLUSIVE,         # refused before it started: the setup estimate exceeds the time limit
    "too_large": Verdict.INCONCLUSIVE,        # refused before it started: the memory estimate exceeds the budget
    "unknown": Verdict.INCONCLUSIVE,
}


def map_solver_status(status: Any) -> Verdict | None:
    """Map a solver status through :data:`SOLVER_STATUS_MAP` (unknown: INCONCLUSIVE).

    Examples
    --------
    >>> map_solver_status("optimal") is None, map_solver_status("optimal_inaccurate").value
    (True, 'inconclusive')
    >>> map_solver_status("something new").value
    'inconclusive'
    """
    return SOLVER_STATUS_MAP.get(str(status).lower(), Verdict.INCONCLUSIVE)
