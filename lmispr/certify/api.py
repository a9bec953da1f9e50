"""Certification of strict and non-strict positive realness, with checkable witnesses.

:func:`certify_spr` answers whether an LTI system is strictly positive real
(SPR) and :func:`certify_pr` whether it is positive real (PR); both return a
:class:`Certificate` with a three-way :class:`Verdict`:

* ``CERTIFIED``: a KYP matrix ``P`` for the realization passed in is
  attached, and it passed the independent numpy check
  (:meth:`Certificate.verify`, :func:`lmispr.certify.check.check_kyp_certificate`).
  No CERTIFIED verdict is issued without such a ``P``.
* ``REFUTED``: ``evidence`` holds a witness that :meth:`Certificate.verify`
  re-checks: an eigenvalue of ``A`` that is not in the open left half-plane
  (with whether it is a hidden, uncontrollable or unobservable mode), a
  frequency ``omega`` where ``G(j omega) + G(j omega)^H`` is not positive
  definite, ``D + D'`` not positive semidefinite, ``CB`` not symmetric
  positive definite, or a failed high-frequency condition.
* ``INCONCLUSIVE``: neither (for example an inaccurate solver status, a
  solver error or time-out, or a certificate that failed the check).

**Semantics** (Forbes and Damaren, Definitions 1 and 2; Tao and Ioannou).
``G`` is SPR when ``A`` is Hurwitz, ``G(jw) + G(jw)^H > 0`` for all real
``w`` including ``w = 0``, and, for singular ``D + D'`` (in particular
``D = 0``), the limit conditions hold: ``CB = (CB)' > 0`` and
``-(CAB + (CAB)') > 0`` for ``D = 0`` (see :mod:`lmispr.certify.reduction` for
the general feedthrough). Consequently a weak SPR system (the limit
``w^2 (G + G^H)`` singular) and a system with a zero on the imaginary axis
are REFUTED by :func:`certify_spr` (and certified by :func:`certify_pr`).

*The realization is certified as given.* ``A`` must be Hurwitz, so a hidden
unstable or marginally stable mode is always REFUTED, even when the transfer
matrix is SPR. A non-minimal realization whose hidden modes are stable is
certified directly: a KYP matrix exists for every asymptotically stable
realization of an SPR transfer matrix (the reduction in
:mod:`lmispr.certify.reduction` needs no minimality), and ``P`` is always the
KYP matrix of the realization in ``cert.system``; no minimal part is taken.

``certify_pr`` certifies the existence of ``P > 0`` with the non-strict KYP
inequality, i.e. a passive realization with storage ``x' P x``. For a
Hurwitz ``A`` this is ``G(jw) + G(jw)^H >= 0`` for all ``w`` (decided by the
exact test); marginally stable realizations (eigenvalues on the imaginary
axis, such as ``1/s``) are decided by the LMI alone; an eigenvalue in the
open right half-plane is REFUTED.

**Tolerances** (keywords of both functions; all relative, applied to a
realization balanced and normalised by exact powers of two):

``tol`` (1e-9)
    Strictness: ``rho(w) = lambda_min(G + G^H) / (2 ||G||) <= tol`` counts as
    a violation for SPR, ``rho < -tol`` for PR; normalised eigenvalues of
    ``CB`` and of the high-frequency matrix must exceed it.
``hurwitz_tol`` (1e-9)
    ``A`` is Hurwitz when ``max Re lambda(A) < -hurwitz_tol ||A||``.
``axis_tol`` (1e-5)
    Hamiltonian eigenvalues this close to the imaginary axis are examined.
``feedthrough_tol`` (1e-12)
    Eigenvalues of ``D + D'`` below it are treated as zero.
``rtol`` (0), ``eq_rtol`` (1e-9), ``pr_rtol`` (1e-7)
    The independent check of ``P``: an extra relative definiteness margin
    (by default none: definiteness must hold beyond a bound on the rounding
    error of the check, or exactly, in rational arithmetic, for small
    ill-conditioned cases), the residual of ``P B = C'`` on the null space of
    ``D + D'``, and the non-strict slack (see
    :func:`lmispr.certify.check.check_kyp_certificate`).
``lmi_tol`` (0)
    The LMI's margin ``t*`` must exceed it before its ``P`` is checked (the
    check, not ``t*``, decides).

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
>>> c.verdict.value, c.reason, c.evidence["hidden"]
('refuted', 'not_hurwitz', 'uncontrollable')
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..systems import StateSpaceData, as_real_number, as_statespace_data
from .analysis import DEFAULTS as _EXACT_DEFAULTS
from .analysis import AxisTest, merge_tolerances
from .check import check_kyp_certificate, check_refutation
from .conditions import necessary_conditions
from .lmi import check_solver, solve_kyp_lmi
from .reduction import feedthrough_split, symmetric_correction
from .riccati import pr_riccati, spr_riccati
from .sweep import sweep_test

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


#: The default tolerances (see the module docstring).
DEFAULT_TOLERANCES: Mapping[str, float] = {
    **_EXACT_DEFAULTS,
    "rtol": 0.0,
    "eq_rtol": 1e-9,
    "pr_rtol": 1e-7,
    "lmi_tol": 0.0,
}


#: The available methods.
METHODS = ("auto", "hamiltonian", "lmi", "sweep")


_HAM_KEYS = tuple(_EXACT_DEFAULTS)


def _merge_tolerances(overrides: Mapping[str, Any]) -> dict[str, float]:
    return merge_tolerances(DEFAULT_TOLERANCES, overrides)


def _check_limits(time_limit: Any, lmi_max_states: Any) -> None:
    if time_limit is not None:
        as_real_number(time_limit, "time_limit", positive=True)
    if lmi_max_states is not None:
        as_real_number(lmi_max_states, "lmi_max_states", nonnegative=True, integer=True)


def _to_json(x: Any) -> Any:
    if isinstance(x, Verdict):
        return x.value
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        xf = float(x)
        return xf if math.isfinite(xf) else ("nan" if math.isnan(xf) else ("inf" if xf > 0 else "-inf"))
    if isinstance(x, (complex, np.complexfloating)):
        return {"real": _to_json(x.real), "imag": _to_json(x.imag)}
    if isinstance(x, np.ndarray):
        return [_to_json(v) for v in x.tolist()] if x.ndim else _to_json(x.item())
    if isinstance(x, Mapping):
        return {str(k): _to_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_to_json(v) for v in x]
    if x is None or isinstance(x, str):
        return x
    return str(x)


def _from_json(x: Any) -> Any:
    if isinstance(x, str) and x in ("inf", "-inf", "nan"):
        return float(x)
    if isinstance(x, Mapping):
        if set(x) == {"real", "imag"}:
            return complex(_from_json(x["real"]), _from_json(x["imag"]))
        return {k: _from_json(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_from_json(v) for v in x]
    return x


@dataclass(frozen=True, eq=False)
class Certificate:
    """The result of :func:`certify_spr` or :func:`certify_pr`.

    Attributes
    ----------
    verdict : Verdict
        CERTIFIED, REFUTED or INCONCLUSIVE.
    strict : bool
        True for :func:`certify_spr` (SPR), False for :func:`certify_pr` (PR).
    method : str
        The method requested (``"auto"``, ``"hamiltonian"``, ``"lmi"``,
        ``"sweep"``); ``solver["name"]`` says what produced ``P``.
    system : StateSpaceData
        The realization that was certified (the one passed in, or the one
        ``control.tf2ss`` gave for a transfer function).
    P : numpy.ndarray or None
        The KYP matrix of ``system`` when CERTIFIED, else None. For
        ``D = 0`` it satisfies ``P > 0``, ``PA + A'P < 0`` and ``PB = C'``;
        see :mod:`lmispr.certify.reduction` for the general feedthrough.
    margins : dict
        From :func:`lmispr.certify.check.check_kyp_certificate`: ``P_min_eig_rel``
        (``lambda_min(P) / ||P||``), ``lyapunov_min_eig_rel``
        (``lambda_min(-(PA + A'P)) / (||P|| ||A||)``), ``PB_residual_rel``
        (``||PB - C'|| / ||C||`` on the null space of ``D + D'``),
        ``kyp_block_min_eig_rel`` (``D != 0``: the full KYP matrix), the
        Jacobi-scaled ``*_scaled`` margins that decide, and
        ``hurwitz_margin`` (``-max Re lambda(A) / ||A||``, balanced).
    evidence : dict
        ``reason`` and the witness or the diagnostics (frequencies in the
        units of ``system``): for example ``{"reason":
        "hermitian_part_not_positive_definite", "omega": w, "lambda_min":
        l, "rho": r}``; ``null_dim`` is the dimension of the null space of
        ``D + D'`` used by the certificate.
    solver : dict
        ``name`` (``"riccati"``, ``"CLARABEL"``, ``"SCS"``, ... or None),
        ``status`` and ``seconds`` (and the LMI margin ``t``).
    tolerances : dict
        The tolerances used (see the module docstring).
    seconds : float
        Total wall-clock time.
    """

    verdict: Verdict
    strict: bool
    method: str
    system: StateSpaceData
    P: np.ndarray | None = None
    margins: dict[str, float] = field(default_factory=dict)
    evidence: dict[str, Any] = field(default_factory=dict)
    solver: dict[str, Any] = field(default_factory=dict)
    tolerances: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "verdict", Verdict(self.verdict))
        if self.P is not None:
            P = np.array(self.P, dtype=float)
            P.setflags(write=False)
            object.__setattr__(self, "P", P)

    @property
    def is_spr(self) -> bool:
        """True only when this is a CERTIFIED strict (SPR) certificate."""
        return self.verdict is Verdict.CERTIFIED and self.strict

    @property
    def is_pr(self) -> bool:
        """True when CERTIFIED (an SPR certificate also certifies PR)."""
        return self.verdict is Verdict.CERTIFIED

    @property
    def reason(self) -> str:
        """``evidence["reason"]``."""
        return str(self.evidence.get("reason", ""))

    def _tol(self, key: str, value: float | None) -> float:
        if value is not None:
            return as_real_number(value, key, nonnegative=True)
        return float(self.tolerances.get(key, DEFAULT_TOLERANCES[key]))

    def verify(self, rtol: float | None = None, *, eq_rtol: float | None = None,
               pr_rtol: float | None = None) -> bool:
        """Independent numpy re-check of the stored witness.

        CERTIFIED: :func:`lmispr.certify.check.check_kyp_certificate` on ``system`` and
        ``P`` (eigenvalues by ``numpy.linalg.eigvalsh``), with the stored
        tolerances unless overridden. REFUTED: the refutation witness is
        recomputed from ``system`` (the eigenvalue, the Hermitian part at
        ``omega`` by a dense solve, or the matrix condition). INCONCLUSIVE:
        False.

        Examples
        --------
        >>> from lmispr.certify import certify_spr
        >>> certify_spr(([[-1.0]], [[1.0]], [[-1.0]])).verify()
        True
        """
        s = self.system
        if self.verdict is Verdict.CERTIFIED:
            if self.P is None:
                return False
            chk = check_kyp_certificate(s.A, s.B, s.C, s.D, self.P, strict=self.strict,
                                        null_dim=int(self.evidence.get("null_dim", 0)),
                                        rtol=self._tol("rtol", rtol), eq_rtol=self._tol("eq_rtol", eq_rtol),
                                        pr_rtol=self._tol("pr_rtol", pr_rtol),
                                        feedthrough_tol=self._tol("feedthrough_tol", None))
            return bool(chk.ok)
        if self.verdict is Verdict.REFUTED:
            return check_refutation(self.system, self.evidence, self.strict,
                                    {k: self._tol(k, None) for k in _HAM_KEYS})
        return False

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dictionary (non-finite numbers as the strings "inf", "-inf", "nan").

        Examples
        --------
        >>> import json
        >>> from lmispr.certify import Certificate, certify_spr
        >>> c = certify_spr(([[-1.0]], [[1.0]], [[2.0]]))
        >>> c2 = Certificate.from_dict(json.loads(json.dumps(c.to_dict())))
        >>> c2.verdict.value, c2.verify(), float(c2.P[0, 0])
        ('certified', True, 2.0)
        """
        s = self.system
        return {
            "verdict": self.verdict.value,
            "strict": bool(self.strict),
            "method": self.method,
            "system": {"A": _to_json(s.A), "B": _to_json(s.B), "C": _to_json(s.C), "D": _to_json(s.D),
                       "n": int(s.nstates), "m": int(s.ninputs)},
            "P": None if self.P is None else _to_json(self.P),
            "margins": _to_json(self.margins),
            "evidence": _to_json(self.evidence),
            "solver": _to_json(self.solver),
            "tolerances": _to_json(self.tolerances),
            "seconds": float(self.seconds),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Certificate":
        """Inverse of :meth:`to_dict`."""
        sd = d["system"]
        n, m = int(sd.get("n", len(sd["A"]))), int(sd.get("m", len(sd["D"])))
        A = np.asarray(sd["A"], dtype=float).reshape(n, n)
        B = np.asarray(sd["B"], dtype=float).reshape(n, m)
        C = np.asarray(sd["C"], dtype=float).reshape(m, n)
        D = np.asarray(sd["D"], dtype=float).reshape(m, m)
        P = None if d.get("P") is None else np.asarray(d["P"], dtype=float).reshape(n, n)
        return cls(verdict=Verdict(d["verdict"]), strict=bool(d["strict"]), method=str(d["method"]),
                   system=StateSpaceData(A, B, C, D), P=P, margins=_from_json(dict(d.get("margins", {}))),
                   evidence=_from_json(dict(d.get("evidence", {}))), solver=_from_json(dict(d.get("solver", {}))),
                   tolerances=_from_json(dict(d.get("tolerances", {}))), seconds=float(d.get("seconds", 0.0)))

    def __repr__(self) -> str:
        extra = ""
        if self.verdict is Verdict.REFUTED and "omega" in self.evidence:
            extra = f", omega={self.evidence['omega']:.6g}"
        return (f"Certificate(verdict={self.verdict.value!r}, strict={self.strict}, method={self.method!r}, "
                f"n={self.system.nstates}, m={self.system.ninputs}, reason={self.reason!r}{extra}, "
                f"solver={self.solver.get('name')!r}, seconds={self.seconds:.3g})")


def _make(verdict: Verdict, strict: bool, method: str, data: StateSpaceData, t0: float, *,
          P: np.ndarray | None = None, margins: Mapping[str, float] | None = None,
          evidence: Mapping[str, Any] | None = None, solver: Mapping[str, Any] | None = None,
          tols: Mapping[str, float]) -> Certificate:
    return Certificate(verdict=verdict, strict=strict, method=method, system=data, P=P,
                       margins=dict(margins or {}), evidence=dict(evidence or {}), solver=dict(solver or {}),
                       tolerances=dict(tols), seconds=time.perf_counter() - t0)


def _check(data: StateSpaceData, P: np.ndarray, strict: bool, null_dim: int, tols: Mapping[str, float]):
    return check_kyp_certificate(data.A, data.B, data.C, data.D, P, strict=strict, null_dim=null_dim,
                                 rtol=tols["rtol"], eq_rtol=tols["eq_rtol"], pr_rtol=tols["pr_rtol"],
                                 feedthrough_tol=tols["feedthrough_tol"])


def _ev_from_test(res: AxisTest) -> dict[str, Any]:
    ev = dict(res.evidence)
    ev["reason"] = res.reason
    an = res._analysis
    if an is not None:
        ev["null_dim"] = int(an.null_dim)
    return ev


def _lmi(data: StateSpaceData, strict: bool, tols: Mapping[str, float], solver: Any,
         solver_options: Any, time_limit: float | None, evidence: dict[str, Any]
         ) -> tuple[Verdict, np.ndarray | None, dict, dict, dict]:
    """The KYP-LMI route: necessary conditions, the SDP, the check, then a sweep for evidence.

    Returns ``(verdict, P, margins, evidence, solver_info)``.
    """
    ht = {k: tols[k] for k in _HAM_KEYS}
    nec = necessary_conditions(data, strict=strict, **ht)
    ev = dict(evidence)
    ev.update(_ev_from_test(nec))
    if nec.holds is False:
        return Verdict.REFUTED, None, {}, _ev_from_test(nec), {"name": None, "status": "not run"}
    null_dim = int(nec._analysis.null_dim)
    ev["null_dim"] = null_dim
    if data.nstates == 0:
        P = np.zeros((0, 0))
        chk = _check(data, P, strict, null_dim, tols)
        if chk.ok:
            ev["reason"] = "spr" if strict else "pr"
            return Verdict.CERTIFIED, P, dict(chk.margins), ev, {"name": "static", "status": "verified"}
        return Verdict.INCONCLUSIVE, None, dict(chk.margins), ev, {"name": "static", "status": "failed"}
    an = nec._analysis
    sd, sc = an.scaled, an.scaling
    D = None if not np.any(sd.D != 0) and null_dim == data.ninputs else sd.D
    res = solve_kyp_lmi(sd.A, sd.B, sd.C, D, strict=strict, null_dim=null_dim, solver=solver,
                        solver_options=solver_options, time_limit=time_limit)
    info = {"name": res.solver, "status": res.status, "seconds": res.seconds, "t": res.t,
            "attempts": [dict(a) for a in res.attempts]}
    mapped = map_solver_status(res.status)
    ev["lmi_t"] = res.t
    margins: dict[str, float] = {}
    if mapped is None and res.P is not None and res.t > tols["lmi_tol"]:
        P = sc.P_to_original(res.P)
        if null_dim:
            W2 = feedthrough_split(data.D, null_dim).W2
            P = symmetric_correction(P, data.B, data.C, W2)
        chk = _check(data, P, strict, null_dim, tols)
        margins = dict(chk.margins)
        if chk.ok:
            ev["reason"] = "spr" if strict else "pr"
            return Verdict.CERTIFIED, P, margins, ev, info
        ev["lmi_check_failures"] = list(chk.failures)
    # no certificate: look for a checkable witness with a dense frequency sweep
    sw = sweep_test(data, strict=strict, **ht)
    if sw.holds is False:
        wev = _ev_from_test(sw)
        wev["lmi_t"] = res.t
        wev["lmi_status"] = res.status
        return Verdict.REFUTED, None, margins, wev, info
    ev["reason"] = ("lmi_" + res.status) if mapped is not None else (
        "lmi_margin_not_positive" if not res.t > tols["lmi_tol"] else "lmi_certificate_failed_check")
    ev["sweep_min_rho"] = sw.evidence.get("min_rho")
    return Verdict.INCONCLUSIVE, None, margins, ev, info


def _certify(sys: Any, strict: bool, method: str, solver: Any, solver_options: Any,
             time_limit: float | None, lmi_max_states: int | None, tolerances: Mapping[str, Any]) -> Certificate:
    t0 = time.perf_counter()
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, found {method!r}")
    tols = _merge_tolerances(tolerances)
    _check_limits(time_limit, lmi_max_states)
    if solver_options is not None and not isinstance(solver_options, Mapping):
        raise TypeError(f"solver_options must be a dict of solver keywords, found {type(solver_options).__name__}")
    if solver is not None:
        check_solver(solver)
    data = as_statespace_data(sys, "sys", square=True)
    ht = {k: tols[k] for k in _HAM_KEYS}
    if method == "sweep":
        sw = sweep_test(data, strict=strict, **ht)
        ev = _ev_from_test(sw)
        verdict = Verdict.REFUTED if sw.holds is False else Verdict.INCONCLUSIVE
        if sw.holds is True:        # a static gain: the necessary conditions decide, but the sweep
            ev["reason"] = "sweep_never_certifies"   # never certifies
        return _make(verdict, strict, method, data, t0, evidence=ev, solver={"name": None, "status": "sweep"},
                     tols=tols)
    if method == "lmi":
        v, P, mg, ev, info = _lmi(data, strict, tols, solver, solver_options, time_limit, {})
        return _make(v, strict, method, data, t0, P=P, margins=mg, evidence=ev, solver=info, tols=tols)
    # "auto" and "hamiltonian": the exact test decides
    ts = time.perf_counter()
    res, P = (spr_riccati if strict else pr_riccati)(data, **ht)
    ev = _ev_from_test(res)
    exact = {"holds": res.holds, "reason": res.reason, "seconds": time.perf_counter() - ts}
    if res.holds is False:
        return _make(Verdict.REFUTED, strict, method, data, t0, evidence=ev,
                     solver={"name": None, "status": "exact test", "seconds": exact["seconds"]}, tols=tols)
    null_dim = int(ev.get("null_dim", 0))
    fail_msg: list[str] = []
    if res.holds is True and P is not None:
        chk = _check(data, P, strict, null_dim, tols)
        info = {"name": "static" if data.nstates == 0 else "riccati", "status": "verified" if chk.ok else "failed",
                "seconds": time.perf_counter() - ts}
        if chk.ok:
            mg = dict(chk.margins)
            mg["hurwitz_margin"] = float(ev.get("hurwitz_margin", float("nan")))
            return _make(Verdict.CERTIFIED, strict, method, data, t0, P=P, margins=mg, evidence=ev,
                         solver=info, tols=tols)
        fail_msg = list(chk.failures)
    if method == "hamiltonian":
        ev["reason"] = "no_verified_certificate" if res.holds else res.reason
        ev["riccati_check_failures"] = fail_msg
        return _make(Verdict.INCONCLUSIVE, strict, method, data, t0, evidence=ev,
                     solver={"name": "riccati", "status": "failed"}, tols=tols)
    # auto: fall back to the LMI
    base = {"exact_test": exact}
    if fail_msg:
        base["riccati_check_failures"] = fail_msg
    if lmi_max_states is not None and data.nstates > lmi_max_states:
        ev.update(base)
        ev["reason"] = "no_verified_certificate" if res.holds else res.reason
        ev["lmi"] = f"skipped: n = {data.nstates} > lmi_max_states = {lmi_max_states}"
        return _make(Verdict.INCONCLUSIVE, strict, method, data, t0, evidence=ev,
                     solver={"name": None, "status": "lmi skipped"}, tols=tols)
    v, P2, mg, ev2, info = _lmi(data, strict, tols, solver, solver_options, time_limit, base)
    if res.holds is True and v is Verdict.REFUTED:
        # the exact test and the sweep disagree: a witness exists, so report it, but say so
        ev2["exact_test"] = exact
    if v is Verdict.CERTIFIED:
        mg["hurwitz_margin"] = float(ev.get("hurwitz_margin", float("nan")))
        ev2.setdefault("exact_test", exact)
    return _make(v, strict, method, data, t0, P=P2, margins=mg, evidence=ev2, solver=info, tols=tols)


def certify_spr(sys: Any, method: str = "auto", *, solver: Any = None,
                solver_options: Mapping[str, Any] | None = None, time_limit: float | None = 600.0,
                lmi_max_states: int | None = 200, **tolerances: float) -> Certificate:
    """Certify or refute strict positive realness, with a checkable witness.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction or tuple
        ``(A, B, C)`` (meaning ``D = 0``) or ``(A, B, C, D)``; square
        (SISO or MIMO), continuous time.
    method : {"auto", "hamiltonian", "lmi", "sweep"}
        ``"auto"`` (default): the exact imaginary-axis test of
        :mod:`lmispr.certify.exact` decides; a KYP matrix is then built from a
        Riccati equation and checked, falling back to the LMI if that fails.
        ``"hamiltonian"``: the same without the LMI fallback.
        ``"lmi"``: closed-form necessary conditions, then the KYP LMI of
        :func:`lmispr.certify.lmi.solve_kyp_lmi` (margin maximised), the check, and a
        frequency sweep for evidence when no certificate is found.
        ``"sweep"``: necessary conditions and a frequency sweep; it can only
        refute.
    solver : str or sequence of str, optional
        cvxpy solver(s) for the LMI: default ``("CLARABEL", "SCS")``. Names
        are checked against ``cvxpy.installed_solvers()``.
    solver_options : dict, optional
        Extra solver keywords (see :func:`lmispr.certify.lmi.solve_kyp_lmi`).
    time_limit : float or None
        Seconds per LMI solver (default 600); a time-out is INCONCLUSIVE.
    lmi_max_states : int or None
        ``"auto"`` only: the largest state dimension for which the LMI
        fallback is tried (default 200; None for no limit). Beyond it a
        system for which no Riccati certificate verified is INCONCLUSIVE.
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
        improper transfer functions, unknown method, solver or tolerance).
    NotImplementedError
        Discrete-time systems.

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
    ('refuted', 'hermitian_part_not_positive_definite', 0.0)
    >>> certify_spr(control.tf([1], [1, -2])).reason
    'not_hurwitz'
    """
    return _certify(sys, True, method, solver, solver_options, time_limit, lmi_max_states, tolerances)


def certify_pr(sys: Any, method: str = "auto", *, solver: Any = None,
               solver_options: Mapping[str, Any] | None = None, time_limit: float | None = 600.0,
               lmi_max_states: int | None = 200, **tolerances: float) -> Certificate:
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
    >>> c = certify_pr(([[0.0]], [[1.0]], [[1.0]]))           # 1/s: lossless, decided by the LMI
    >>> c.verdict.value, c.solver["name"]
    ('certified', 'CLARABEL')
    >>> certify_pr(control.tf([1, -1], [1, 1])).verdict.value
    'refuted'
    """
    return _certify(sys, False, method, solver, solver_options, time_limit, lmi_max_states, tolerances)
