"""The shared state of the exact and the sweep tests: tolerances, the scaled realization, ``rho``.

``rho(w) = lambda_min(G(jw) + G(jw)^H) / (2 ||G(jw)||)`` (for a scalar ``g``
this is ``cos(arg g(jw))``) is the decision metric of every frequency-domain
test; :class:`AxisTest` is their result type.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ...systems import StateSpaceData, as_real_number, as_statespace_data
from .frequency import FrequencyEvaluator
from .realization import RealizationScaling, scale_realization
from .reduction import SPRReduction
from .working import WorkingRealization, working_realization

__all__ = [
    "AxisTest",
    "DEFAULTS",
    "merge_tolerances",
]


_EPS = float(np.finfo(float).eps)


# rho is normalised by max(||G(jw)||, _RHO_FLOOR * magnitude of the summed terms), so that the
# rounding error of a G(jw) that cancels to (nearly) zero gives |rho| well below any tolerance.
_RHO_FLOOR = 1e-6


#: Default tolerances of the exact test (all relative; see :func:`spr_test`).
DEFAULTS: Mapping[str, float] = {
    "tol": 1e-9,
    "hurwitz_tol": 1e-9,
    "axis_tol": 1e-5,
    "feedthrough_tol": 1e-12,
}


@dataclass(frozen=True)
class AxisTest:
    """The outcome of the exact imaginary-axis test.

    Attributes
    ----------
    holds : bool or None
        True: the property (SPR for :func:`spr_test`, PR for
        :func:`pr_test`) holds; False: it fails, and ``evidence`` holds a
        witness; None: undecided (see ``reason``).
    strict : bool
        Whether the strict (SPR) property was tested.
    reason : str
        A short machine-readable reason (``"spr"``, ``"pr"``,
        ``"not_hurwitz"``, ``"hermitian_part_not_positive_definite"``, ...).
    evidence : dict
        Witness and diagnostics, in the units of the realization passed in.
    seconds : float
        Wall-clock time.
    """

    holds: bool | None
    strict: bool
    reason: str
    evidence: Mapping[str, Any]
    seconds: float
    _analysis: Any = field(default=None, repr=False, compare=False)


@dataclass
class _Analysis:
    given: StateSpaceData           # as passed in
    work: WorkingRealization        # the realization the tests run on (see lmispr.certify.numerics.working)
    scaled: StateSpaceData          # the working realization, normalised by powers of two
    scaling: RealizationScaling
    ev: FrequencyEvaluator
    tols: dict[str, float]
    strict: bool
    holds: bool | None = None
    reason: str = ""
    evidence: dict[str, Any] = field(default_factory=dict)
    reduction: SPRReduction | None = None
    ham: np.ndarray | None = None
    schur: tuple[np.ndarray, np.ndarray, int] | None = None
    ham_eigenvalues: np.ndarray | None = None   # eigenvalues of ham when no Schur form was computed
    gref: float = 1.0
    null_dim: int = 0
    ev_r: FrequencyEvaluator | None = None   # the reduced system K (strict test with D + D' singular)

    @property
    def data(self) -> StateSpaceData:
        """The working realization (unscaled)."""
        return self.work.system

    # ---- frequency evaluation on the scaled system
    @staticmethod
    def _rho(ev: FrequencyEvaluator, w: Any) -> tuple[np.ndarray, np.ndarray]:
        rho, lam, _, _ = ev.channel_margin(w, _RHO_FLOOR)
        bad = ~np.isfinite(rho)        # at a pole on the imaginary axis: no information
        rho[bad], lam[bad] = np.inf, np.inf
        return rho, lam

    def rho_G(self, w: Any) -> tuple[np.ndarray, np.ndarray]:
        """``rho`` of ``G`` itself (channel-scaled, see :meth:`FrequencyEvaluator.channel_margin`)."""
        return self._rho(self.ev, w)

    def rho(self, w: Any) -> tuple[np.ndarray, np.ndarray]:
        """The decision metric: ``rho`` of the reduced system when there is one, else of ``G``.

        For singular ``D + D'`` the Hermitian part of ``G`` decays faster than
        ``G`` at high frequency, so its normalised value is not a meaningful
        distance to the boundary there; the reduced system ``K`` has
        ``D_r + D_r' > 0`` and no such decay, and ``G + G^H > 0`` exactly where
        ``K + K^H > 0`` (see :mod:`lmispr.certify.numerics.reduction`).
        """
        return self._rho(self.ev_r if self.ev_r is not None else self.ev, w)

    def witness(self, w_s: float, rho: float, src: str = "") -> dict[str, Any]:
        sc = self.scaling
        rg, _ = self.rho_G([w_s])
        lg = self.ev.lambda_min([w_s])
        out = {"omega": float(sc.omega_to_original(w_s)), "lambda_min": float(lg[0] / sc.g ** 2),
               "rho": float(rg[0])}
        if self.ev_r is not None and src != "zero_of_G":
            out["rho_reduced"] = float(rho)
            out["metric"] = "reduced"
        else:
            out["metric"] = "G"
        return out


def merge_tolerances(defaults: Mapping[str, float], overrides: Mapping[str, Any]) -> dict[str, float]:
    """``defaults`` updated by ``overrides``: known keys only, each a finite nonnegative number."""
    out = dict(defaults)
    for k, v in overrides.items():
        if k not in defaults:
            raise TypeError(f"unknown tolerance {k!r}; expected one of {', '.join(defaults)}")
        out[k] = as_real_number(v, k, nonnegative=True)
    return out


def _tols(overrides: Mapping[str, Any]) -> dict[str, float]:
    return merge_tolerances(DEFAULTS, overrides)


def _setup(sys: Any, strict: bool, tols: Mapping[str, Any], work: WorkingRealization | None = None) -> _Analysis:
    """The analysis of ``sys`` on its working realization (computed unless given)."""
    data = as_statespace_data(sys, "sys", square=True)
    if work is None:
        work = working_realization(data)
    scaled, scaling = scale_realization(work.system, balance=work.kind == "given")
    ev = FrequencyEvaluator(scaled.A, scaled.B, scaled.C, scaled.D,
                            blocks=work.blocks if work.kind == "modal" else None)
    an = _Analysis(data, work, scaled, scaling, ev, _tols(tols), strict)
    an.evidence["working_realization"] = work.kind
    an.evidence["similarity_condition"] = float(work.cond)
    nb = float(np.linalg.norm(scaled.B, 2)) if scaled.B.size else 0.0
    nc = float(np.linalg.norm(scaled.C, 2)) if scaled.C.size else 0.0
    an.gref = max(1.0 if (nb > 0 and nc > 0) else 0.0, float(np.linalg.norm(scaled.D, 2))) or 1.0
    return an


def _result(an: _Analysis, t0: float) -> AxisTest:
    ev = dict(an.evidence)
    ev.setdefault("reason", an.reason)
    return AxisTest(an.holds, an.strict, an.reason, ev, time.perf_counter() - t0, an)
