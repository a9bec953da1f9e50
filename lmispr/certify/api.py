"""Certification of strict and non-strict positive realness, with checkable witnesses.

:func:`certify_spr` answers whether an LTI system is strictly positive real
(SPR) and :func:`certify_pr` whether it is positive real (PR); both return a
:class:`Certificate` with a three-way :class:`Verdict`:

* ``CERTIFIED``: a KYP matrix passed the independent numpy check
  (:meth:`Certificate.verify`, :func:`lmispr.certify.checks.kyp.check_certificate`).
  It is built and checked on the *working realization*
  ``(T^-1 A T, T^-1 B, C T, D)`` of :mod:`lmispr.certify.numerics.working` (recorded
  in ``working``, ``T`` and ``P_working``, with the similarity residuals),
  and mapped to the given coordinates as ``P = T^-T P_working T^-1``. No
  CERTIFIED verdict is issued without such a ``P``.
* ``REFUTED``: ``evidence`` holds a witness that :meth:`Certificate.verify`
  re-checks on ``system`` against its rounding-error bound: an eigenvalue of
  ``A`` that is not in the open left half-plane (with whether it is a
  hidden, uncontrollable or unobservable mode), a frequency ``omega`` where
  ``G(j omega) + G(j omega)^H`` is not positive definite, a zero of ``G``
  on the imaginary axis (for singular ``D + D'``), ``D + D'`` not positive
  semidefinite, ``CB`` not symmetric positive definite, or a failed
  high-frequency condition. A refutation is only issued when that re-check
  confirms it.
* ``INCONCLUSIVE``: neither (for example an inaccurate solver status, a
  solver error or time-out, a certificate that failed the check, or a
  quantity whose rounding-error bound swamps its margin: the evidence then
  holds both numbers).

**Semantics** (Forbes and Damaren, Definitions 1 and 2; Tao and Ioannou).
``G`` is SPR when ``A`` is Hurwitz, ``G(jw) + G(jw)^H > 0`` for all real
``w`` including ``w = 0``, and, for singular ``D + D'`` (in particular
``D = 0``), the limit conditions hold: ``CB = (CB)' > 0`` and
``-(CAB + (CAB)') > 0`` for ``D = 0`` (see :mod:`lmispr.certify.numerics.reduction` for
the general feedthrough). Consequently a weak SPR system (the limit
``w^2 (G + G^H)`` singular) and a system with a zero on the imaginary axis
are REFUTED by :func:`certify_spr` (and certified by :func:`certify_pr`).

**Numerical decisions** (:mod:`lmispr.certify.numerics.decisions`). Every quantity
that decides a verdict is compared with a threshold that does not depend on
the coordinates (the tolerance times the quantity's own scale: a Markov
parameter's Jacobi-scaled eigenvalue, a per-channel scaled Hermitian part, a
spectral radius) and with a bound on its own rounding error computed from
the data. It decides when it clears the threshold by
:data:`~lmispr.certify.numerics.decisions.DECISION_FACTOR` times its bound; it
refutes when it lies, with its bound, at or below the threshold and is not
resolvably positive; otherwise the test is undecided and only a certificate
that passes its own check can still certify.

*The realization is certified as given*, in the sense of its transfer
matrix and its stability: ``A`` must be Hurwitz, so a hidden unstable or
marginally stable mode is always REFUTED, even when the transfer matrix is
SPR. A non-minimal realization whose hidden modes are stable is certified
directly (a KYP matrix exists for every asymptotically stable realization of
an SPR transfer matrix; the reduction in :mod:`lmispr.certify.numerics.reduction`
needs no minimality); no minimal part is taken. When a hidden mode refutes,
the evidence names it (``hidden_mode``, ``hidden_eigenvalue``) and carries
the verdict of the minimal realization (``minimal_verdict``); with
``minimal=True`` the minimal realization, i.e. the transfer matrix, is
certified instead.

*Ill-conditioned coordinates.* ``P`` is the KYP matrix of ``system`` in exact
arithmetic. When the given coordinates are too ill-conditioned for its KYP
inequality to be checked in double precision there
(``evidence["P_checked_in_given"]`` False), the certificate is ``P_working``
on ``working``: it is checked there, ``working`` is similar to ``system`` up
to the recorded residuals (at rounding level), and ``P`` is checked to be
``T^-T P_working T^-1``; ``evidence["certificate_transfers"]`` says whether
the KYP margin also exceeds the perturbation that would make the similarity
exact (a first-order bound), i.e. whether the certificate is a proof for the
given floating-point data themselves.

**Discrete time** (``dt > 0``): ``A`` Schur stable and
``G(e^{j theta}) + G(e^{j theta})^H > 0`` on the whole unit circle, with the
discrete KYP certificate ``[[A'PA - P, A'PB - C'], [B'PA - C, B'PB - (D +
D')]] < 0``, ``P > 0`` (``<= 0`` for PR); see :mod:`lmispr.certify.discrete.routes`
(the Cayley map to continuous time, whose verdicts are re-checked on the
discrete data) and :mod:`lmispr.certify.checks.discrete_kyp`.

``certify_pr`` certifies the existence of ``P > 0`` with the non-strict KYP
inequality, i.e. a passive realization with storage ``x' P x``. Hurwitz
realizations are decided by the exact test; marginally stable ones
(eigenvalues on the imaginary axis, such as ``1/s`` or an undamped
collocated structure) by the invariant-subspace certificate of
:mod:`lmispr.certify.continuous.passive` (the lossless part from linear equations, the
rest from Riccati equations; a lightly damped structure whose modal terms
are each PR by the block-diagonal certificate of
:func:`lmispr.certify.continuous.passive.modal_terms_certificate`), with the LMI as the
last resort; when no certificate is found for a marginally stable system, a
frequency sweep looks for a violation between its axis poles before the LMI.
An eigenvalue decidedly in the open right half-plane is REFUTED.

**Tolerances** (keywords of both functions):

``tol`` (1e-9)
    Strictness of the frequency-domain and Markov-parameter conditions:
    the channel-scaled ``lambda_min(S (G + G^H) S)`` at most ``tol`` times
    twice the scaled magnitude of its terms is a violation for SPR (below
    ``-tol`` times twice the scaled gain for PR); Jacobi-scaled eigenvalues
    of ``CB`` and of the high-frequency matrix must exceed it. All subject
    to the decision rule above.
``hurwitz_tol`` (1e-9)
    An eigenvalue with ``-Re lambda`` (with its bound) at most
    ``hurwitz_tol rho(A)`` refutes stability, unless it is negative beyond
    its own error bound (a ``1e-7``-damped slow mode of a structure spanning
    four decades is stable when its bound resolves the damping); so does a
    zero of ``G`` that close to the imaginary axis.
``axis_tol`` (1e-5)
    Hamiltonian eigenvalues this close to the imaginary axis are examined.
``feedthrough_tol`` (1e-12)
    Eigenvalues of ``D + D'`` below it are treated as zero.
``rtol`` (0), ``eq_rtol`` (0), ``pr_rtol`` (1e-7)
    The independent check of ``P``: extra relative margins on top of the
    rounding-error bounds of the check (by default none: definiteness must
    hold beyond ten times a bound on the rounding error of forming and
    diagonalising the tested matrix, or exactly, in rational arithmetic, for
    small ill-conditioned cases; ``P B = C'`` on the null space of ``D + D'``
    must hold, channel by channel, to ten times its rounding bound, plus the
    asymmetry of ``CB`` that the data cannot resolve), and the non-strict
    slack (see :func:`lmispr.certify.checks.kyp.check_kyp_certificate`).
``lmi_tol`` (0)
    The LMI's margin ``t*`` must exceed it before its ``P`` is checked (the
    check, not ``t*``, decides).
``given_refine_max_states`` (150), ``given_refine_seconds`` (5)
    When a strict certificate built in a working realization does not pass
    a plain double-precision KYP check in the given coordinates in most
    summation orders (:func:`lmispr.certify.checks.plain.robust_plain_pass`),
    or does not transfer (``certificate_transfers``), and the system has at
    most ``given_refine_max_states`` states (0 switches this off), margin
    SDPs are solved (Clarabel up to 30 states, SCS above; within
    ``given_refine_seconds`` in all): first in the working metric, to gain
    the transfer, then in the given metric, to pass the plain check. A
    result replaces the certificate only if it passes the independent check
    and, respectively, gains the transfer or passes the plain check without
    losing the transfer; see :mod:`lmispr.certify.continuous.given` and
    ``evidence["given_refinement"]``.
``auto_lmi_seconds`` (20)
    ``method="auto"``: the time limit per solver of the LMI fallback (at
    most ``time_limit``).
``rigorous_transfer_max_states`` (150)
    When the first-order bound does not show that a certificate built in a
    working realization transfers to the given data
    (``evidence["certificate_transfers"]``), the reported ``P`` is checked
    on the given floats in ball arithmetic (python-flint, the extra
    ``lmispr[rigorous]``) up to this many states (0 switches it off); a
    proof sets ``certificate_transfers`` True with ``transfer_basis``
    ``"rigorous"`` (``evidence["rigorous_transfer"]`` has the record).
``rigorous_check_max_states`` (200)
    The independent check decides a strict certificate whose only failures
    are of its rounding floor in ball arithmetic (python-flint) up to this
    many states (0 switches it off); ``margins["rigorous"]`` records it.
    Without python-flint the floor decides, so ``verify()`` of such a
    certificate is False there.
``lmi_memory_fraction`` (0.25)
    The LMI's memory budget as a fraction of the physical memory (at most
    half of what an address-space limit ``RLIMIT_AS`` leaves). Before any
    solver is built its peak memory is estimated
    (:func:`lmispr.certify.continuous.lmi.lmi_resource_estimate`, measured: about
    ``52 (n + r)^4`` bytes for Clarabel, ``r`` the rank of ``D + D'``, times
    a safety factor 1.5); a solver that does not fit is not run, and when
    none fits the verdict is INCONCLUSIVE with reason ``lmi_too_large``, the
    estimate, the budget and ``decide_with`` (what would decide instead) in
    the evidence. Interior-point solvers abort the process on a failed
    allocation (Clarabel is written in Rust), so this is what keeps a large
    model from killing a notebook. The routes without an SDP (exact,
    invariant-subspace, sweep) need ``O(n^2)`` memory
    (:func:`lmispr.certify.continuous.lmi.dense_resource_estimate`, about ``800 n^2``
    bytes measured, times 1.5); beyond ``max(lmi_memory_fraction, 0.25)`` of
    the memory they are not started either (reason ``too_large``).

Examples
--------
>>> from lmispr.certify import certify_spr, certify_pr
>>> cert = certify_spr(([[-1.0]], [[1.0]], [[2.0]]))
>>> cert.verdict, cert.is_spr, cert.verify()
(<Verdict.CERTIFIED: 'certified'>, True, True)
>>> nonminimal = ([[0.0, 1.0], [-2.0, -3.0]], [[0.0], [1.0]], [[1.0, 1.0]])  # (s + 1)/((s + 1)(s + 2))
>>> certify_spr(nonminimal).verdict.value
'certified'
>>> hidden = ([[1.0, 0.0], [0.0, -1.0]], [[0.0], [1.0]], [[1.0, 1.0]])        # 1/(s + 1), hidden mode at +1
>>> c = certify_spr(hidden)
>>> c.verdict.value, c.reason, c.evidence["hidden"], c.evidence["minimal_verdict"]
('refuted', 'not_hurwitz', 'uncontrollable', 'certified')
>>> c.evidence["hidden_mode"].split(":")[0]
'eigenvalue 1 of A is uncontrollable (a hidden mode)'
>>> m = certify_spr(hidden, minimal=True)                                   # the transfer matrix 1/(s + 1)
>>> m.verdict.value, m.system.nstates, m.evidence["minimal"]["removed"], m.verify()
('certified', 1, 1, True)
"""

from __future__ import annotations

import time
from typing import Any, Mapping

import numpy as np

from ..systems import StateSpaceData, as_real_number, as_statespace_data
from .certificate import DEFAULT_TOLERANCES, Certificate, _merge_tolerances
from .continuous.energy import physical_energy_certificate
from .continuous.given import refine_in_given
from .continuous.lmi import LMI_MEMORY_FRACTION, check_solver, dense_resource_estimate, memory_budget
from .continuous.routes import Outcome, exact_route, lmi_route, sweep_route
from .discrete.routes import discrete_precheck, from_continuous
from .numerics.realization import minimal_realization
from .numerics.threads import limit_blas_threads
from .numerics.verdict import SOLVER_STATUS_MAP, Verdict, map_solver_status

__all__ = [
    "Verdict",
    "Certificate",
    "certify_spr",
    "certify_pr",
    "SOLVER_STATUS_MAP",
    "map_solver_status",
    "DEFAULT_TOLERANCES",
    "METHODS",
]


#: The available methods.
METHODS = ("auto", "hamiltonian", "lmi", "sweep")


def _check_limits(time_limit: Any, lmi_max_states: Any) -> None:
    if time_limit is not None:
        as_real_number(time_limit, "time_limit", positive=True)
    if lmi_max_states is not None:
        as_real_number(lmi_max_states, "lmi_max_states", nonnegative=True, integer=True)


def _certify_discrete(data: StateSpaceData, strict: bool, method: str, solver: Any, solver_options: Any,
                      time_limit: float | None, lmi_max_states: int | None, tols: dict[str, float],
                      t0: float) -> Certificate:
    """Discrete time: closed-form steps, then the continuous certifier on the Cayley image
    (:mod:`lmispr.certify.discrete.routes`), whose verdict is re-checked on the discrete data."""
    step, image = discrete_precheck(data, strict, tols)
    if step is None:
        c = _certify(image.continuous, strict, method, solver, solver_options, time_limit, lmi_max_states, tols)
        step = from_continuous(data, image, strict, tols, verdict=c.verdict.value, P=c.P, evidence=c.evidence,
                               solver=c.solver, margins=c.margins)
    c = Certificate(verdict=Verdict(step.verdict), strict=strict, method=method, system=data, P=step.P,
                    margins=dict(step.margins or {}), evidence=dict(step.evidence or {}),
                    solver=dict(step.solver or {}), tolerances=dict(tols), seconds=time.perf_counter() - t0)
    _name_hidden_mode(c, strict, method, solver, solver_options, time_limit, lmi_max_states, tols)
    object.__setattr__(c, "seconds", time.perf_counter() - t0)
    return c


def _minimal_part(data: StateSpaceData) -> tuple[StateSpaceData, dict[str, Any]]:
    """The minimal realization of ``data`` (same ``dt``) and what was removed."""
    mini = minimal_realization(StateSpaceData(data.A, data.B, data.C, data.D))     # the Kalman decomposition
    mini = StateSpaceData(mini.A, mini.B, mini.C, mini.D, data.dt)                  # does not depend on dt
    removed = int(data.nstates - mini.nstates)
    lam_g = np.linalg.eigvals(data.A) if data.nstates else np.zeros(0, dtype=complex)
    lam_m = list(np.linalg.eigvals(mini.A)) if mini.nstates else []
    hidden = []
    for z in sorted(lam_g, key=lambda v: (v.real, v.imag)):     # the eigenvalues not matched by the minimal part
        if lam_m:
            j = int(np.argmin([abs(z - w) for w in lam_m]))
            if abs(z - lam_m[j]) <= 1e-6 * max(1.0, abs(z)):
                lam_m.pop(j)
                continue
        hidden.append(complex(z))
    return mini, {"given_nstates": int(data.nstates), "nstates": int(mini.nstates), "removed": removed,
                  "removed_eigenvalues": [complex(z) for z in hidden][:20]}


def _name_hidden_mode(c: "Certificate", strict: bool, method: str, solver: Any, solver_options: Any,
                      time_limit: float | None, lmi_max_states: int | None, tols: Mapping[str, Any]) -> None:
    """A refutation by a hidden mode: name the eigenvalue and add the minimal realization's verdict (in place)."""
    ev = c.evidence
    kind = ev.get("hidden")
    if c.verdict is not Verdict.REFUTED or not kind or "eigenvalue_real" not in ev:
        return
    lam = complex(ev["eigenvalue_real"], ev.get("eigenvalue_imag", 0.0))
    mini, info = _minimal_part(c.system)
    text = f"{lam.real:.6g}" + (f" {'+' if lam.imag >= 0 else '-'} {abs(lam.imag):.6g}j" if lam.imag else "")
    ev["hidden_eigenvalue"] = lam
    ev["minimal_nstates"] = info["nstates"]
    if info["removed"] == 0:
        ev["hidden_mode"] = (f"eigenvalue {text} of A is {kind} by the PBH test, but no state could be removed "
                             f"(minimal realization of the same order)")
        return
    m = _certify(mini, strict, method, solver, solver_options, time_limit, lmi_max_states, tols)
    ev["minimal_verdict"] = m.verdict.value
    ev["minimal_reason"] = m.reason
    what = "SPR" if strict else "PR"
    ev["hidden_mode"] = (f"eigenvalue {text} of A is {kind} (a hidden mode): this realization is refuted "
                         f"({c.reason}); its minimal realization (order {info['nstates']}, the transfer matrix) "
                         f"is {m.verdict.value} {what}" + (f" ({m.reason})" if m.verdict is not Verdict.CERTIFIED
                                                           else "; certify it with minimal=True"))


def _refine_given(data: StateSpaceData, out: Outcome, strict: bool, tols: Mapping[str, float]) -> None:
    """Replace a checked certificate by one that also passes a plain check in the given coordinates, if found
    (:mod:`lmispr.certify.continuous.given`); the record goes to ``evidence["given_refinement"]``."""
    null_dim = out.evidence.get("null_dim")              # set by every check of a working-realization certificate
    try:
        P, Pw, rec, chk = refine_in_given(data, out.working, out.T, out.P, out.P_working, strict,
                                          None if null_dim is None else int(null_dim), tols,
                                          keep_transfer=bool(out.evidence.get("certificate_transfers", False)),
                                          transfer={k: out.evidence[k] for k in ("transfer_margin",
                                                                                 "transfer_perturbation")
                                                    if k in out.evidence},
                                          prove_transfer=lambda P: (P is out.P
                                                                    and _rigorous_transfer(data, out, strict, tols)))
    except (ArithmeticError, ValueError, np.linalg.LinAlgError, MemoryError) as exc:
        # the refinement only improves a certificate already checked: it never costs the verdict
        out.evidence["given_refinement"] = {"attempted": True, "accepted": False,
                                            "error": f"{type(exc).__name__}: {exc}"[:300]}
        return
    out.evidence["given_refinement"] = rec
    if chk is not None:
        out.P, out.P_working = P, Pw
        out.margins.update(chk["margins"])
        out.evidence.update({k: v for k, v in chk["info"].items() if k != "failures"})


def _rigorous_transfer(data: StateSpaceData, out: Outcome, strict: bool, tols: Mapping[str, float]) -> bool:
    """``certificate_transfers`` by a proof when the first-order bound does not decide it.

    A certificate built in a working realization *transfers* when it proves SPR (PR) of the given data, not
    only of a system within the similarity's rounding of them. The first-order bound of
    :func:`lmispr.certify.checks.kyp.check_certificate` decides that cheaply; when it does not, the reported
    ``P`` is checked on the given floats in ball arithmetic (:func:`lmispr.certify.checks.rigorous.rigorous_kyp_check`,
    up to ``rigorous_transfer_max_states`` states, when python-flint is installed). A proof sets
    ``certificate_transfers`` True with ``transfer_basis`` ``"rigorous"``; the outcome is recorded in
    ``evidence["rigorous_transfer"]`` either way. It never changes the verdict or ``P``. Returns True when
    this call proved it (also called by the given-coordinate refinement, before its SDP).
    """
    ev = out.evidence
    if out.working is None or "certificate_transfers" not in ev:
        return False
    if ev["certificate_transfers"]:
        ev.setdefault("transfer_basis", "first_order")
        return False
    n = data.nstates
    limit = int(tols.get("rigorous_transfer_max_states", 0))
    if n > limit:
        ev["rigorous_transfer"] = {"attempted": False,
                                   "why": f"n = {n} > rigorous_transfer_max_states = {limit}"}
        return False
    try:
        from .checks.rigorous import require_flint, rigorous_kyp_check

        require_flint()
    except ImportError:
        ev["rigorous_transfer"] = {"attempted": False, "why": "python-flint is not installed (lmispr[rigorous])"}
        return False
    t = time.perf_counter()
    try:
        chk = rigorous_kyp_check(data.A, data.B, data.C, data.D, out.P, strict=strict)
    except (ArithmeticError, ValueError, MemoryError) as exc:
        ev["rigorous_transfer"] = {"attempted": True, "proved": None, "reason": f"{type(exc).__name__}: {exc}"[:300],
                                   "seconds": time.perf_counter() - t}
        return False
    ev["rigorous_transfer"] = {"attempted": True, "proved": chk.proved, "reason": chk.reason,
                               "seconds": time.perf_counter() - t}
    if chk.proved is True:
        ev["certificate_transfers"] = True
        ev["transfer_basis"] = "rigorous"
        return True
    return False


def _certify(sys: Any, strict: bool, method: str, solver: Any, solver_options: Any,
             time_limit: float | None, lmi_max_states: int | None, tolerances: Mapping[str, Any],
             dt: Any = None, minimal: bool = False) -> Certificate:
    t0 = time.perf_counter()
    from .structure import is_second_order_model

    if is_second_order_model(sys):      # a sparse second-order model: the energy certificate (lmispr.certify.structure)
        from .structure import certify_second_order

        return certify_second_order(sys, strict, method, tolerances=tolerances, solver=solver,
                                    solver_options=solver_options, time_limit=time_limit,
                                    lmi_max_states=lmi_max_states, dense_certify=_certify)
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, found {method!r}")
    if not isinstance(minimal, (bool, np.bool_)):
        raise TypeError(f"minimal must be True or False, found {type(minimal).__name__}")
    tols = _merge_tolerances(tolerances)
    _check_limits(time_limit, lmi_max_states)
    if solver_options is not None and not isinstance(solver_options, Mapping):
        raise TypeError(f"solver_options must be a dict of solver keywords, found {type(solver_options).__name__}")
    if solver is not None:
        check_solver(solver)
    data = as_statespace_data(sys, "sys", square=True, dt=dt, allow_discrete=True)
    if minimal:
        mini, info = _minimal_part(data)
        c = _certify(mini, strict, method, solver, solver_options, time_limit, lmi_max_states, tols)
        c.evidence["minimal"] = info
        object.__setattr__(c, "seconds", time.perf_counter() - t0)
        return c
    if data.is_discrete:
        return _certify_discrete(data, strict, method, solver, solver_options, time_limit, lmi_max_states, tols, t0)
    est = dense_resource_estimate(data.nstates, data.ninputs)
    budget = memory_budget(max(tols["lmi_memory_fraction"], LMI_MEMORY_FRACTION))
    if est["bytes"] > budget:
        out = Outcome(Verdict.INCONCLUSIVE, evidence={"reason": "too_large", "memory_estimate": est["bytes"],
                                                      "memory_budget": budget, "time_estimate": est["seconds"],
                                                      "decide_with": "a reduced model (the dense routes need "
                                                                     "O(n^2) memory and O(n^3) time)"},
                      solver={"name": None, "status": "too_large"})
    elif method == "sweep":
        out = sweep_route(data, strict, tols)
    elif method == "lmi":
        out = lmi_route(data, strict, tols, solver, solver_options, time_limit, {})
    else:                        # "auto" and "hamiltonian": the exact test decides
        energy = None
        if method == "auto" and not strict:
            # a mechanical model in physical coordinates: its stored energy, checked (lmispr.certify.continuous.energy);
            # a few n^3 products, tried first: the exact route's reductions cost seconds when it fails there
            energy = physical_energy_certificate(data, tols)
        if energy is not None:
            out, an, ev = energy, None, {}
        else:
            out, an, ev = exact_route(data, strict, tols)
        if out is None and method == "hamiltonian":
            out = Outcome(Verdict.INCONCLUSIVE, evidence=ev, solver={"name": "riccati", "status": "failed"})
        if out is None and lmi_max_states is not None and data.nstates > lmi_max_states:
            ev["lmi"] = f"skipped: n = {data.nstates} > lmi_max_states = {lmi_max_states}"
            out = Outcome(Verdict.INCONCLUSIVE, evidence=ev, solver={"name": None, "status": "lmi skipped"})
        elif out is None:        # auto: the LMI is the last resort, within auto_lmi_seconds per solver
            base = {k: ev[k] for k in ("exact_test", "riccati", "riccati_check_failures") if k in ev}
            cap = float(tols["auto_lmi_seconds"])
            lim = cap if time_limit is None else min(float(time_limit), cap)
            base["lmi_time_limit"] = lim
            out = lmi_route(data, strict, tols, solver, solver_options, lim, base,
                            an if an.holds is not False else None)
    if out.verdict is Verdict.CERTIFIED and out.P is not None:
        P_first = out.P
        _refine_given(data, out, strict, tols)       # may prove the transfer of P_first on the way
        if out.P is not P_first:                     # a refined P: the record of the first one goes
            for k in ("rigorous_transfer", "transfer_basis"):
                out.evidence.pop(k, None)
        if "rigorous_transfer" not in out.evidence:
            _rigorous_transfer(data, out, strict, tols)
    c = Certificate(verdict=out.verdict, strict=strict, method=method, system=data, P=out.P,
                    margins=dict(out.margins), evidence=dict(out.evidence), solver=dict(out.solver),
                    tolerances=dict(tols), seconds=time.perf_counter() - t0, working=out.working, T=out.T,
                    P_working=out.P_working)
    _name_hidden_mode(c, strict, method, solver, solver_options, time_limit, lmi_max_states, tols)
    object.__setattr__(c, "seconds", time.perf_counter() - t0)
    return c


@limit_blas_threads
def certify_spr(sys: Any, method: str = "auto", *, dt: Any = None, solver: Any = None,
                solver_options: Mapping[str, Any] | None = None, time_limit: float | None = 600.0,
                lmi_max_states: int | None = 200, minimal: bool = False,
                **tolerances: float) -> Certificate:
    """Certify or refute strict positive realness, with a checkable witness.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction or tuple
        ``(A, B, C)`` (meaning ``D = 0``) or ``(A, B, C, D)``; square
        (SISO or MIMO); continuous time, or discrete time (a python-control
        object with ``dt > 0``, or matrices with ``dt=``; see
        :mod:`lmispr.certify.discrete.routes`).
    method : {"auto", "hamiltonian", "lmi", "sweep"}
        ``"auto"`` (default): on the working realization of
        :mod:`lmispr.certify.numerics.working`, the exact imaginary-axis test of
        :mod:`lmispr.certify.continuous.exact` decides; a KYP matrix is then built from a
        Riccati equation and checked, falling back to the LMI (the last
        resort) if that fails.
        ``"hamiltonian"``: the same without the LMI fallback.
        ``"lmi"``: closed-form necessary conditions, then the KYP LMI of
        :func:`lmispr.certify.continuous.lmi.solve_kyp_lmi` (margin maximised), the check, and a
        frequency sweep for evidence when no certificate is found.
        ``"sweep"``: necessary conditions and a frequency sweep; it can only
        refute. In discrete time each method runs on the Cayley image and
        its verdict is re-checked on the discrete data.
    dt : float or True, optional
        The sample period when ``sys`` is given as matrices of a
        discrete-time system (True: discrete, period unspecified). It must
        agree with the ``dt`` of a python-control object.
    solver : str or sequence of str, optional
        cvxpy solver(s) for the LMI: default ``("CLARABEL", "SCS")``. Names
        are checked against ``cvxpy.installed_solvers()``.
    solver_options : dict, optional
        Extra solver keywords (see :func:`lmispr.certify.continuous.lmi.solve_kyp_lmi`).
    time_limit : float or None
        Seconds per LMI solver (default 600); a time-out is INCONCLUSIVE.
        With ``method="auto"`` the LMI is the fallback after the exact
        route, and it gets at most the tolerance ``auto_lmi_seconds``
        (default 20) per solver: a system for which no Riccati certificate
        verified rarely yields a checkable LMI certificate at the sizes
        where the SDP is slow (over 100 states), and a user's call must not
        hang for ten minutes (``evidence["lmi_time_limit"]``). Use
        ``method="lmi"`` for a longer solve.
    lmi_max_states : int or None
        ``"auto"`` only: the largest state dimension for which the LMI
        fallback is tried (default 200; None for no limit). Beyond it a
        system for which no Riccati certificate verified is INCONCLUSIVE.
    minimal : bool
        False (default): the verdict is about the realization as given, so
        a hidden mode on or beyond the imaginary axis refutes (it matters
        for internal stability); the evidence then names the eigenvalue
        (``hidden_mode``, ``hidden_eigenvalue``, ``hidden``) and carries the
        verdict of the minimal realization (``minimal_verdict``,
        ``minimal_reason``, ``minimal_nstates``). True: the transfer matrix
        is certified, on a minimal realization
        (:func:`lmispr.certify.numerics.realization.minimal_realization`, orthogonal
        Kalman decomposition); the certificate's ``system`` is that
        realization and ``evidence["minimal"]`` says what was removed.
    **tolerances
        ``tol``, ``hurwitz_tol``, ``axis_tol``, ``feedthrough_tol``,
        ``rtol``, ``eq_rtol``, ``pr_rtol``, ``lmi_tol`` (see the module
        docstring).

    Returns
    -------
    Certificate

    Raises
    ------
    TypeError, ValueError
        Bad input (NaN or Inf entries, non-square, inconsistent shapes,
        improper transfer functions, unknown method, solver or tolerance, a
        ``dt`` that contradicts the system's).

    Examples
    --------
    >>> import control
    >>> from lmispr.certify import certify_spr
    >>> certify_spr(control.tf([1, 1], [1, 2, 5])).verdict.value
    'certified'
    >>> c = certify_spr(control.tf([1, 3], [1, 2, 5]))        # Re g(jw) < 0 for w > sqrt(15)
    >>> c.verdict.value, bool(c.evidence["omega"] > 15 ** 0.5), c.verify()
    ('refuted', True, True)
    >>> c = certify_spr(control.tf([1, 0], [1, 0.2, 1]))      # a zero on the imaginary axis
    >>> c.verdict.value, c.reason, c.evidence["omega"]
    ('refuted', 'zero_not_in_open_lhp', 0.0)
    >>> certify_spr(control.tf([1], [1, -2])).reason
    'not_hurwitz'

    Discrete time: SPR needs ``G(e^{j theta}) + G^H > 0`` on the whole unit
    circle, so a strictly proper system never is:

    >>> c = certify_spr(control.tf([1, 0.2], [1, -0.5], 0.01))       # (z + 0.2)/(z - 0.5)
    >>> c.verdict.value, c.verify(), c.P.shape
    ('certified', True, (1, 1))
    >>> c = certify_spr(([[0.5]], [[1.0]], [[1.0]]), dt=0.01)        # 1/(z - 0.5)
    >>> c.verdict.value, c.reason, c.verify()
    ('refuted', 'strictly_proper', True)
    """
    return _certify(sys, True, method, solver, solver_options, time_limit, lmi_max_states, tolerances, dt,
                    minimal)


@limit_blas_threads
def certify_pr(sys: Any, method: str = "auto", *, dt: Any = None, solver: Any = None,
               solver_options: Mapping[str, Any] | None = None, time_limit: float | None = 600.0,
               lmi_max_states: int | None = 200, minimal: bool = False,
               **tolerances: float) -> Certificate:
    """Certify or refute (non-strict) positive realness, with a checkable witness.

    CERTIFIED means a ``P > 0`` with the non-strict KYP inequality was found
    and checked: the realization is passive with storage ``x' P x`` (see the
    module docstring for marginally stable realizations). Arguments as in
    :func:`certify_spr`.

    Examples
    --------
    >>> import control
    >>> from lmispr.certify import certify_pr
    >>> certify_pr(control.tf([1, 0], [1, 0.2, 1])).verdict.value
    'certified'
    >>> c = certify_pr(([[0.0]], [[1.0]], [[1.0]]))           # 1/s: lossless, an invariant-subspace certificate
    >>> c.verdict.value, c.solver["name"]
    ('certified', 'invariant')
    >>> certify_pr(control.tf([1, -1], [1, 1])).verdict.value
    'refuted'
    >>> certify_pr(control.tf([1, 1], [1, 0], 0.1)).verdict.value       # (z + 1)/z: lossless at z = -1
    'certified'
    """
    return _certify(sys, False, method, solver, solver_options, time_limit, lmi_max_states, tolerances, dt,
                    minimal)
