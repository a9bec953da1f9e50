"""The certification routes: exact test plus Riccati or invariant-subspace certificate, the LMI, the sweep.

Every route works on the working realization of :mod:`lmispr.certify.numerics.working`
and returns an :class:`Outcome`; :mod:`lmispr.certify.api` turns it into a
:class:`~lmispr.certify.api.Certificate`. Nothing is CERTIFIED unless the
certificate passed :func:`~lmispr.certify.checks.kyp.check_certificate` (the
KYP check on the working realization and the similarity residuals), and
nothing is REFUTED unless :func:`~lmispr.certify.checks.kyp.check_refutation`
confirms the witness on the system as given.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ...systems import StateSpaceData
from ..numerics.analysis import AxisTest, _Analysis, _setup
from ..checks.kyp import check_certificate, check_kyp_certificate, check_refutation
from ..numerics.conditions import _pr_necessary, necessary_conditions
from .exact import _pr_analysis, _spr_analysis
from .lmi import LMI_MEMORY_FRACTION, lmi_resource_estimate, memory_budget, solve_kyp_lmi
from .passive import _hurwitz_blocks, cb_allowance, modal_terms_certificate, pr_working_certificate
from ..numerics.reduction import feedthrough_split, polish_equality
from .riccati import certificate_to_given, strict_working_certificate
from ..numerics.sweep import _pr_violation, sweep_test
from ..numerics.verdict import Verdict, map_solver_status

__all__ = ["Outcome", "exact_route", "lmi_route", "sweep_route", "EXACT_KEYS"]

#: The tolerances of the exact test (the rest belong to the check and the LMI).
EXACT_KEYS = ("tol", "hurwitz_tol", "axis_tol", "feedthrough_tol")


@dataclass
class Outcome:
    """What a route decided, before it becomes a :class:`~lmispr.certify.api.Certificate`."""

    verdict: Verdict
    P: np.ndarray | None = None
    P_working: np.ndarray | None = None
    working: StateSpaceData | None = None
    T: np.ndarray | None = None
    margins: dict[str, Any] = field(default_factory=dict)
    evidence: dict[str, Any] = field(default_factory=dict)
    solver: dict[str, Any] = field(default_factory=dict)


def _exact_tols(tols: Mapping[str, float]) -> dict[str, float]:
    return {k: tols[k] for k in EXACT_KEYS}


def _evidence(an: _Analysis, res: AxisTest | None = None) -> dict[str, Any]:
    ev = dict(res.evidence) if res is not None else dict(an.evidence)
    ev["reason"] = res.reason if res is not None else an.reason
    ev["null_dim"] = int(an.null_dim)
    return ev


def _refuted(an: _Analysis, strict: bool, tols: Mapping[str, float], ev: dict[str, Any],
             solver: dict[str, Any]) -> Outcome:
    """REFUTED if the witness is confirmed on the system as given, else INCONCLUSIVE."""
    if check_refutation(an.given, ev, strict, _exact_tols(tols), work=an.work):
        return Outcome(Verdict.REFUTED, evidence=ev, solver=solver)
    ev = dict(ev)
    ev["unconfirmed_reason"] = ev.get("reason")
    ev["reason"] = "refutation_not_confirmed"
    return Outcome(Verdict.INCONCLUSIVE, evidence=ev, solver=solver)


def _certified(an: _Analysis, P_w: np.ndarray, strict: bool, tols: Mapping[str, float], ev: dict[str, Any],
               solver: dict[str, Any]) -> tuple[Outcome | None, list[str]]:
    """Check ``P_w`` on the working realization (and map it to the given one); None with the failures."""
    null_dim = int(an.null_dim)
    work = an.work
    P = certificate_to_given(an, P_w) if not work.identity else P_w
    working = None if work.identity else work.system
    T = None if work.identity else work.T
    ok, margins, info = check_certificate(an.given, P, strict, null_dim, tols, working=working, T=T, P_working=P_w)
    if not ok:
        return None, list(info.get("failures", []))
    ev = dict(ev)
    ev.update({k: v for k, v in info.items() if k != "failures"})
    ev["reason"] = "spr" if strict else "pr"
    ev["null_dim"] = null_dim
    margins["hurwitz_margin"] = float(an.evidence.get("hurwitz_margin", float("nan")))
    if info.get("decided_in") == "given":       # proved on the given data; the working realization carries nothing
        working, T = None, None
    return Outcome(Verdict.CERTIFIED, P=P, P_working=None if working is None else P_w, working=working, T=T,
                   margins=margins, evidence=ev, solver=solver), []


def _confirm_sub_refutation(an: _Analysis, ref: AxisTest, tols: Mapping[str, float]) -> bool:
    """A frequency witness of a part of ``G`` (its Hurwitz part), re-decided on ``G`` itself."""
    w = ref.evidence.get("omega")
    if w is None or not np.isfinite(w):
        return False
    _pr_violation(an, float(w) / an.scaling.c, -1.0, "subsystem", tols["tol"])
    return an.holds is False


def _dc_singular(work: Any, rtol: float = 1e-8) -> bool:
    """Whether ``G(0) + G(0)'`` is singular at ``rtol`` relative to its terms (then ``G`` is not SPR).

    ``G(0) = D - sum_k C_k A_k^-1 B_k`` over the blocks of the modal working
    realization (``O(n m^2)``); a collocated structure with velocity output
    has ``G(0) = 0``.
    """
    W = work.system
    G0 = np.array(W.D, dtype=float)
    mag = np.abs(W.D).astype(float)
    for i0, k in work.blocks:
        sl = slice(i0, i0 + k)
        try:
            X = np.linalg.solve(W.A[sl, sl], W.B[sl])
        except np.linalg.LinAlgError:
            return False
        G0 = G0 - W.C[:, sl] @ X
        mag = mag + np.abs(W.C[:, sl]) @ np.abs(X)
    lam = float(np.linalg.eigvalsh(G0 + G0.T)[0])
    return lam <= rtol * max(float(np.linalg.norm(mag, 2)), 1e-300)


def _modal_terms_route(data: StateSpaceData, tols: Mapping[str, float], ts: float
                       ) -> tuple[tuple[Outcome, _Analysis, dict[str, Any]] | None, Any]:
    """PR by the block-diagonal certificate of PR modal terms, before any frequency analysis.

    The exact PR test for singular ``D + D'`` needs the QZ of a ``2n + m``
    pencil (7 s of a 400-state beam's 9 s); when the modal terms are PR
    (:func:`~lmispr.certify.continuous.passive.modal_terms_certificate`) and the
    certificate passes the check, that test is not needed. Returns the
    route's result (or None) and the working realization, for reuse.
    """
    an = _setup(data, False, _exact_tols(tols))
    if not _pr_necessary(an) and an.holds is False:
        return None, an.work
    if an.work.kind != "modal" or data.nstates == 0:
        return None, an.work
    P_w, info = modal_terms_certificate(an.work)
    if P_w is None:
        return None, an.work
    an.null_dim = feedthrough_split(an.given.D, tol=tols["feedthrough_tol"],
                                    scale=an.gref / an.scaling.g ** 2).null_dim
    ev = _evidence(an)
    ev["riccati"] = (f"invariant subspaces: {len(an.work.blocks)} modal terms, each PR "
                     f"(PB residual {info['PB_residual']:.2g}, damping slack {info['damping_slack']:.2g})")
    ev["exact_test"] = {"holds": None, "reason": "not needed: the modal-terms certificate passed the check",
                        "seconds": 0.0}
    if np.all(_hurwitz_blocks(an.work)) and not _dc_singular(an.work):
        return None, an.work          # possibly SPR: the strict Riccati certificate (with a margin) is preferred
    out, _ = _certified(an, P_w, False, tols, ev, {"name": "invariant", "status": "verified",
                                                   "seconds": time.perf_counter() - ts})
    return ((out, an, ev) if out is not None else None), an.work


def _schur_retry(an: _Analysis, tols: Mapping[str, float], ev: dict[str, Any], ts: float, fails: list[str]
                 ) -> tuple[Outcome | None, list[str]]:
    """The strict certificate again from the ordered Schur form, after the one from the eigenvalues failed."""
    an.ham_eigenvalues = None
    P_w, msg = strict_working_certificate(an)
    ev["riccati"] = msg
    for k in ("stable_subspace", "riccati_weighting", "riccati_decision_ratio"):
        ev[k] = an.evidence.get(k)
    ev["eigenvalue_subspace_failures"] = list(fails)
    if P_w is None:
        return None, fails
    return _certified(an, P_w, True, tols, ev, {"name": "riccati", "status": "verified",
                                                "seconds": time.perf_counter() - ts})


def exact_route(data: StateSpaceData, strict: bool, tols: Mapping[str, float]
                ) -> tuple[Outcome | None, _Analysis, dict[str, Any]]:
    """The exact test and a certificate without semidefinite programming.

    Returns ``(outcome, analysis, evidence)``; ``outcome`` is None when
    neither a verified certificate nor a confirmed refutation was found (the
    caller then falls back to the LMI or reports INCONCLUSIVE with
    ``evidence``).

    Examples
    --------
    >>> from lmispr.certify.api import DEFAULT_TOLERANCES
    >>> from lmispr.systems import as_statespace_data
    >>> out, an, ev = exact_route(as_statespace_data(([[-1.0]], [[1.0]], [[2.0]])), True, DEFAULT_TOLERANCES)
    >>> out.verdict.value, out.solver["name"]
    ('certified', 'riccati')
    """
    ts = time.perf_counter()
    ht = _exact_tols(tols)
    work = None
    if not strict:
        quick, work = _modal_terms_route(data, tols, ts)
        if quick is not None:
            return quick
    an = _spr_analysis(data, ht, want_schur=True) if strict else _pr_analysis(data, ht, work=work)
    ev = _evidence(an)
    exact = {"holds": an.holds, "reason": an.reason, "seconds": time.perf_counter() - ts}
    if an.holds is False:
        return _refuted(an, strict, tols, ev, {"name": None, "status": "exact test",
                                               "seconds": exact["seconds"]}), an, ev
    P_w, msg, ref = None, "", None
    if strict and (an.holds is True or an.reason == "hermitian_part_margin_below_tol"):
        P_w, msg = strict_working_certificate(an)
        for k in ("stable_subspace", "riccati_weighting", "riccati_decision_ratio"):
            if k in an.evidence:
                ev[k] = an.evidence[k]
    elif not strict and (an.holds is True or an.reason in ("marginally_stable", "hermitian_part_undecided")):
        P_w, msg, ref = pr_working_certificate(an.work, an.tols, cb_allow=cb_allowance(an.given, an.tols, an.work))
        an.null_dim = feedthrough_split(an.given.D, tol=tols["feedthrough_tol"],
                                        scale=an.gref / an.scaling.g ** 2).null_dim
        if ref is not None and _confirm_sub_refutation(an, ref, tols):
            ev = _evidence(an)
            return _refuted(an, strict, tols, ev, {"name": None, "status": "exact test (Hurwitz part)"}), an, ev
    ev["riccati"] = msg
    ev["exact_test"] = exact
    fails: list[str] = []
    if P_w is not None:
        name = "static" if data.nstates == 0 else ("riccati" if strict or not ("lossless" in msg or "invariant" in msg)
                                                      else "invariant")
        out, fails = _certified(an, P_w, strict, tols, ev, {"name": name, "status": "verified",
                                                              "seconds": time.perf_counter() - ts})
        if out is None and strict and an.evidence.get("stable_subspace") == "eigenvalues":
            out, fails = _schur_retry(an, tols, ev, ts, fails)
        if out is not None:
            return out, an, ev
    ev["riccati_check_failures"] = fails
    ev["reason"] = "no_verified_certificate" if an.holds else an.reason
    if not strict and an.holds is None and an.reason == "marginally_stable":
        # the exact PR test does not scan the axis of a marginally stable system: a violation of the
        # Hermitian part between the axis poles is found by the sweep, before any LMI
        sw = sweep_test(data, strict=False, **ht)
        if sw.holds is False:
            wev = _evidence(sw._analysis, sw)
            out = _refuted(sw._analysis, strict, tols, wev, {"name": None, "status": "sweep (marginally stable)",
                                                              "seconds": time.perf_counter() - ts})
            if out.verdict is Verdict.REFUTED:
                return out, an, ev
    return None, an, ev


def lmi_route(data: StateSpaceData, strict: bool, tols: Mapping[str, float], solver: Any, solver_options: Any,
              time_limit: float | None, evidence: Mapping[str, Any], an: _Analysis | None = None) -> Outcome:
    """The KYP-LMI route on the working realization: necessary conditions, the SDP, the check, a sweep.

    Examples
    --------
    >>> from lmispr.certify.api import DEFAULT_TOLERANCES
    >>> from lmispr.systems import as_statespace_data
    >>> out = lmi_route(as_statespace_data(([[-1.0]], [[1.0]], [[2.0]])), True, DEFAULT_TOLERANCES, None, None,
    ...                 None, {})
    >>> out.verdict.value, out.solver["name"]
    ('certified', 'CLARABEL')
    """
    ht = _exact_tols(tols)
    if an is None:
        nec = necessary_conditions(data, strict=strict, **ht)
        an = nec._analysis
        if nec.holds is False:
            return _refuted(an, strict, tols, _evidence(an, nec), {"name": None, "status": "not run"})
    ev = dict(evidence)
    ev.update({k: v for k, v in _evidence(an).items() if k not in ev})
    if data.nstates == 0:
        chk = check_kyp_certificate(data.A, data.B, data.C, data.D, np.zeros((0, 0)), strict=strict,
                                    null_dim=an.null_dim, pr_rtol=tols["pr_rtol"],
                                    feedthrough_tol=tols["feedthrough_tol"])
        if chk.ok:
            ev["reason"] = "spr" if strict else "pr"
            return Outcome(Verdict.CERTIFIED, P=np.zeros((0, 0)), margins=dict(chk.margins), evidence=ev,
                           solver={"name": "static", "status": "verified"})
        return Outcome(Verdict.INCONCLUSIVE, margins=dict(chk.margins), evidence=ev,
                       solver={"name": "static", "status": "failed"})
    null_dim = int(an.null_dim)
    sd, sc = an.scaled, an.scaling
    D = None if not np.any(sd.D != 0) and null_dim == data.ninputs else sd.D
    budget = memory_budget(tols.get("lmi_memory_fraction", LMI_MEMORY_FRACTION))
    res = solve_kyp_lmi(sd.A, sd.B, sd.C, D, strict=strict, null_dim=null_dim, solver=solver,
                        solver_options=solver_options, time_limit=time_limit, memory_budget=budget)
    info = {"name": res.solver, "status": res.status, "seconds": res.seconds, "t": res.t,
            "attempts": [dict(a) for a in res.attempts]}
    if res.status in ("too_large", "too_slow"):
        est = lmi_resource_estimate(data.nstates, data.ninputs - null_dim, res.solver,
                                    float(np.count_nonzero(sd.A)) / max(data.nstates ** 2, 1))
        ev.update({"lmi_memory_estimate": est["bytes"], "lmi_memory_budget": budget,
                   "lmi_time_estimate": est["seconds"], "decide_with": _decide_with(an, strict)})
    mapped = map_solver_status(res.status)
    ev["lmi_t"] = res.t
    if mapped is None and res.P is not None and res.t > tols["lmi_tol"]:
        P_w = polish_equality(sc.P_to_original(res.P), an.data, null_dim)
        out, fails = _certified(an, P_w, strict, tols, ev, info)
        if out is not None:
            return out
        ev["lmi_check_failures"] = fails
    # no certificate: look for a checkable witness with a dense frequency sweep
    sw = sweep_test(data, strict=strict, **ht)
    if sw.holds is False:
        wev = _evidence(sw._analysis, sw)
        wev["lmi_t"] = res.t
        wev["lmi_status"] = res.status
        return _refuted(sw._analysis, strict, tols, wev, info)
    ev["reason"] = ("lmi_" + res.status) if mapped is not None else (
        "lmi_margin_not_positive" if not res.t > tols["lmi_tol"] else "lmi_certificate_failed_check")
    ev["sweep_min_rho"] = sw.evidence.get("min_rho")
    return Outcome(Verdict.INCONCLUSIVE, evidence=ev, solver=info)


def _decide_with(an: _Analysis | None, strict: bool) -> str:
    """What would decide instead of an LMI that does not fit (for the evidence of ``lmi_too_large``)."""
    what = "SPR" if strict else "PR"
    if an is not None and an.holds is True:
        return (f"the exact test ({'Hamiltonian' if strict else 'Hamiltonian/pencil'}) says {what} but no "
                f"Riccati or invariant-subspace certificate passed the check; a certificate needs a reduced model "
                f"(or a larger lmi_memory_fraction)")
    return (f"method='sweep' can still refute {what}; a certificate needs the exact/invariant-subspace route on "
            f"a reduced or better-conditioned realization (or a larger lmi_memory_fraction)")


def sweep_route(data: StateSpaceData, strict: bool, tols: Mapping[str, float]) -> Outcome:
    """Necessary conditions and a frequency sweep: it can only refute.

    Examples
    --------
    >>> from lmispr.certify.api import DEFAULT_TOLERANCES
    >>> from lmispr.systems import as_statespace_data
    >>> sweep_route(as_statespace_data(([[-1.0]], [[1.0]], [[-2.0]])), True, DEFAULT_TOLERANCES).verdict.value
    'refuted'
    """
    sw = sweep_test(data, strict=strict, **_exact_tols(tols))
    ev = _evidence(sw._analysis, sw)
    solver = {"name": None, "status": "sweep"}
    if sw.holds is False:
        return _refuted(sw._analysis, strict, tols, ev, solver)
    if sw.holds is True:        # a static gain: the necessary conditions decide, but the sweep
        ev["reason"] = "sweep_never_certifies"   # never certifies
    return Outcome(Verdict.INCONCLUSIVE, evidence=ev, solver=solver)
