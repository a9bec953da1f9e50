"""The closed-loop certificate of a structure with an SPR controller: the passivity theorem, on the full model.

The loop is ``u = -Kp B' q - G y`` with the collocated rate ``y = B' q'``
(``Kp`` optional, the rigid position loop) and the strictly proper
controller ``G = (Ac, Bc, Cc)``. With the plant storage ``V_p = (q' K_eff q
+ q'' M q') / 2``, ``K_eff = K + B Kp B'``, and the controller's KYP matrix
``P_c`` (``P_c Ac + Ac' P_c = -Q_c < 0``, ``P_c Bc = Cc'``), the sum ``V =
V_p + x_c' P_c x_c / 2`` satisfies exactly::

    dV/dt = -q'' D_s q' - x_c' Q_c x_c / 2 <= 0

(the interconnection terms cancel: the passivity theorem). With ``M > 0``,
``K_eff > 0`` and ``D_s > 0`` proved (in double precision, or, when that is
undecided -- a slender structure beyond about 10^3 DOF -- for the stored data
in extended precision, :mod:`lmispr.certify.structure.extended`, with
``K_eff`` and ``D_s`` formed exactly), ``V`` is positive definite and
``dV/dt = 0`` forces ``q' = 0`` and ``x_c = 0``, hence ``K_eff q = 0``: the
closed loop is asymptotically stable (LaSalle). :class:`LoopCertificate`
records the plant's energy certificate
(:class:`~lmispr.certify.structure.energy.StructureCertificate` with the
definiteness tests of ``M``, ``K_eff``, ``D_s``) and the controller's SPR
certificate (:func:`lmispr.certify_spr`); :meth:`LoopCertificate.verify`
re-checks both independently.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .numerics.verdict import Verdict

__all__ = ["LoopCertificate", "certify_loop"]


@dataclass(frozen=True, eq=False)
class LoopCertificate:
    """Closed-loop asymptotic stability of a structure with an SPR controller, by the passivity theorem.

    Attributes
    ----------
    verdict : Verdict
        CERTIFIED when the plant's energy certificate (with ``M, K_eff,
        D_s > 0`` proved) and the controller's SPR certificate are both
        CERTIFIED and verified; INCONCLUSIVE otherwise (the passivity
        theorem cannot refute).
    plant : StructureCertificate
        ``certify_pr`` of the model with ``K_eff = K + B Kp B'``.
    controller : Certificate
        ``certify_spr((Ac, Bc, Cc))``.
    Kp : numpy.ndarray or None
    reason : str
    evidence : dict
    seconds : float
    """

    verdict: Verdict
    plant: Any
    controller: Any
    Kp: np.ndarray | None
    reason: str
    evidence: Mapping[str, Any] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def is_stable(self) -> bool:
        """True when CERTIFIED."""
        return self.verdict is Verdict.CERTIFIED

    def verify(self) -> bool:
        """Both certificates re-checked, and the strict definiteness of ``M, K_eff, D_s`` re-proved."""
        if self.verdict is not Verdict.CERTIFIED:
            return False
        from .structure.definiteness import ORDERINGS
        from .structure.energy import _dff_eigs, _k_eff, energy_tests

        if not (self.controller.is_spr and self.controller.verify()):
            return False
        pc, model = self.plant, self.plant.model
        st = pc.storage
        if pc.verdict is not Verdict.CERTIFIED or st is None or model is None or not model.collocated:
            return False
        if (self.Kp is None) != (st.Kp is None) or (self.Kp is not None and not np.array_equal(self.Kp, st.Kp)):
            return False
        Ke = _k_eff(model, self.Kp)
        if (abs(st.K - Ke).max() if Ke.nnz else 0.0) != 0.0 or abs(st.M - model.sparse("M")).max() != 0.0:
            return False
        # the strict tests, with the other orderings (double first, then extended precision for the exact data)
        t = energy_tests(model, True, 0.0, Kp=self.Kp, ordering=ORDERINGS[1])
        if not all(t[k].holds is True and t[k].kind == "positive_definite" for k in ("M", "K", "D")):
            return False
        lam, b = _dff_eigs(np.asarray(model.Dff))
        return bool(lam >= -b)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary."""
        from .certificate import _to_json

        return {"verdict": self.verdict.value, "reason": self.reason, "Kp": _to_json(self.Kp),
                "plant": self.plant.to_dict() if self.plant is not None else None,
                "controller": {"verdict": self.controller.verdict.value, "reason": self.controller.reason,
                               "P": _to_json(self.controller.P)} if self.controller is not None else None,
                "evidence": _to_json(dict(self.evidence)), "seconds": float(self.seconds)}


def certify_loop(model: Any, controller: Any, Kp: Any = None) -> LoopCertificate:
    """Certify asymptotic stability of ``model`` under ``u = -Kp B' q - G y`` (see the module docstring).

    Parameters
    ----------
    model : SecondOrderModel
        Collocated (``Cv = B'``, ``Cq = 0``).
    controller : tuple
        ``(Ac, Bc, Cc)`` (strictly proper).
    Kp : float or array_like, optional
        The position-loop gain (SPD ``m x m``; a scalar means ``Kp I``).

    Examples
    --------
    >>> import numpy as np
    >>> from lmispr.plants import fe_beam
    >>> loop = certify_loop(fe_beam(100), ([[-5.0]], [[1.0]], [[5.0]]))
    >>> loop.verdict.value, loop.reason, loop.verify()
    ('certified', 'passivity_theorem', True)
    """
    from ..plant import as_kp
    from ..plants.second_order import SecondOrderModel
    from .api import certify_spr
    from .structure.energy import certify_second_order

    t0 = time.perf_counter()
    if not isinstance(model, SecondOrderModel):
        raise TypeError(f"model must be a SecondOrderModel, found {type(model).__name__}")
    Ac, Bc, Cc = (np.atleast_2d(np.asarray(x, dtype=float)) for x in controller)
    kp = None if Kp is None else as_kp(Kp, model.n_inputs)
    cc = certify_spr((Ac, Bc, Cc))
    if not model.collocated:
        return LoopCertificate(Verdict.INCONCLUSIVE, None, cc, kp, "not_collocated",
                               {"explanation": "the passivity theorem needs the collocated rate output"},
                               time.perf_counter() - t0)
    pc = certify_second_order(model, strict=False, Kp=kp)
    ev: dict[str, Any] = {"controller_verdict": cc.verdict.value, "plant_verdict": pc.verdict.value}
    tests = getattr(pc, "tests", {})
    strict_ok = all(k in tests and tests[k].holds is True and tests[k].kind == "positive_definite"
                    for k in ("M", "K", "D"))
    ev["definite"] = {k: (tests[k].kind if tests[k].holds else None) for k in tests}
    ev["precision"] = {k: tests[k].ordering for k in tests}
    ev["test_seconds"] = {k: tests[k].seconds for k in tests}
    ev["factor_nnz"] = {k: tests[k].factor_nnz for k in tests}     # nnz(L + U) of the double tests (0: not run)
    if pc.verdict is not Verdict.CERTIFIED:
        return LoopCertificate(Verdict.INCONCLUSIVE, pc, cc, kp, "plant_not_certified_pr", ev,
                               time.perf_counter() - t0)
    if not (cc.is_spr and cc.verify()):
        return LoopCertificate(Verdict.INCONCLUSIVE, pc, cc, kp, "controller_not_certified_spr", ev,
                               time.perf_counter() - t0)
    if not strict_ok:
        ev["explanation"] = ("the passivity theorem gives Lyapunov stability, but asymptotic stability needs M, "
                             "K + B Kp B' and D_s positive definite, which could not all be proved")
        return LoopCertificate(Verdict.INCONCLUSIVE, pc, cc, kp, "definiteness_undecided", ev,
                               time.perf_counter() - t0)
    ev["argument"] = ("V = (q'K_eff q + q''Mq')/2 + x_c'P_c x_c/2 > 0, dV/dt = -q''D_s q' - x_c'Q_c x_c/2 <= 0; "
                      "LaSalle with D_s > 0, K_eff > 0")
    ev["certify_seconds"] = time.perf_counter() - t0
    loop = LoopCertificate(Verdict.CERTIFIED, pc, cc, kp, "passivity_theorem", ev, 0.0)
    t1 = time.perf_counter()
    ok = loop.verify()                          # the independent re-check (other orderings) before it is issued
    ev["verify_seconds"] = time.perf_counter() - t1
    if not ok:
        return LoopCertificate(Verdict.INCONCLUSIVE, pc, cc, kp, "verification_failed", ev, time.perf_counter() - t0)
    return LoopCertificate(Verdict.CERTIFIED, pc, cc, kp, "passivity_theorem", ev, time.perf_counter() - t0)
