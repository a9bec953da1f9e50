"""The :class:`Certificate` that every certify route returns, and the default tolerances.

A certificate carries its verdict, its witness (the KYP matrix ``P`` or a
refutation in ``evidence``) and the realization it speaks about, and
:meth:`Certificate.verify` re-checks it with the independent checks of
:mod:`lmispr.certify.checks` (in ball arithmetic with ``rigorous=True``).
It sits above the routes (:mod:`lmispr.certify.continuous`,
:mod:`lmispr.certify.discrete`) only because the default tolerances include
the LMI route's memory fraction, and below everything that builds
certificates for users (:mod:`lmispr.certify.structure`,
:mod:`lmispr.certify.api`). :func:`lmispr.certify_spr` and
:func:`lmispr.certify_pr` are in :mod:`lmispr.certify.api`, which re-exports
these names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..systems import StateSpaceData, as_real_number
from .checks.discrete_kyp import check_discrete_kyp_certificate, check_discrete_refutation
from .checks.kyp import RIGOROUS_CHECK_MAX_STATES, check_certificate, check_refutation
from .checks.rigorous import RIGOROUS_TRANSFER_MAX_STATES
from .continuous.given import GIVEN_REFINE_MAX_STATES, GIVEN_REFINE_SECONDS
from .continuous.lmi import AUTO_LMI_SECONDS, LMI_MEMORY_FRACTION
from .numerics.analysis import DEFAULTS as _EXACT_DEFAULTS
from .numerics.analysis import merge_tolerances
from .numerics.threads import limit_blas_threads
from .numerics.verdict import Verdict

__all__ = ["Certificate", "DEFAULT_TOLERANCES"]


#: The default tolerances (see the module docstring).
DEFAULT_TOLERANCES: Mapping[str, float] = {
    **_EXACT_DEFAULTS,
    "rtol": 0.0,
    "eq_rtol": 0.0,
    "pr_rtol": 1e-7,
    "lmi_tol": 0.0,
    "lmi_memory_fraction": LMI_MEMORY_FRACTION,
    "given_refine_max_states": GIVEN_REFINE_MAX_STATES,
    "given_refine_seconds": GIVEN_REFINE_SECONDS,
    "rigorous_transfer_max_states": RIGOROUS_TRANSFER_MAX_STATES,
    "rigorous_check_max_states": RIGOROUS_CHECK_MAX_STATES,
    "auto_lmi_seconds": AUTO_LMI_SECONDS,
}


_HAM_KEYS = tuple(_EXACT_DEFAULTS)


def _merge_tolerances(overrides: Mapping[str, Any]) -> dict[str, float]:
    return merge_tolerances(DEFAULT_TOLERANCES, overrides)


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


#: ``from_dict`` dispatch to subclasses by a marker key of the ``system`` dict (see ``register_dict_kind``).
_DICT_KINDS: dict[str, type] = {}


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
        The KYP matrix of ``system`` when CERTIFIED, else None:
        ``T^-T P_working T^-1`` when there is a working realization. For
        ``D = 0`` it satisfies ``P > 0``, ``PA + A'P < 0`` and ``PB = C'``
        (in exact arithmetic; in floating point when
        ``evidence["P_checked_in_given"]``, see the module docstring); see
        :mod:`lmispr.certify.numerics.reduction` for the general feedthrough.
    margins : dict
        From :func:`lmispr.certify.checks.kyp.check_kyp_certificate` on the
        realization where the certificate was checked (``working`` if any):
        ``P_min_eig_rel`` (``lambda_min(P) / ||P||``),
        ``lyapunov_min_eig_rel`` (``lambda_min(-(PA + A'P)) / (||P|| ||A||)``),
        ``PB_residual_rel`` (``||PB - C'|| / ||C||`` on the null space of
        ``D + D'``), ``kyp_block_min_eig_rel`` (``D != 0``: the full KYP
        matrix), the Jacobi-scaled ``*_scaled`` margins that decide, and
        ``hurwitz_margin`` (``min -Re lambda / |lambda|`` over the
        eigenvalues of ``A``, a coordinate-free damping ratio).
    evidence : dict
        ``reason`` and the witness or the diagnostics (frequencies in the
        units of ``system``): for example ``{"reason":
        "hermitian_part_not_positive_definite", "omega": w, "lambda_min":
        l, "rho": r}``, with the decided value, its threshold and its error
        bound (``*_error_bound``); ``null_dim`` is the dimension of the null
        space of ``D + D'`` used by the certificate; ``working_realization``
        (``"modal"`` or ``"given"``), ``similarity_condition``,
        ``similarity_residuals``, ``P_checked_in_given``,
        ``certificate_transfers`` (with ``transfer_basis``, ``"first_order"``
        or ``"rigorous"``, and ``rigorous_transfer``) describe the working
        realization.
    solver : dict
        ``name`` (``"riccati"``, ``"invariant"`` for the lossless-split PR
        certificate, ``"CLARABEL"``, ``"SCS"``, ... or None), ``status`` and
        ``seconds`` (and the LMI margin ``t``).
    tolerances : dict
        The tolerances used (see the module docstring).
    seconds : float
        Total wall-clock time.
    working : StateSpaceData or None
        The working realization ``(T^-1 A T, T^-1 B, C T, D)`` in which the
        certificate was built and checked (:mod:`lmispr.certify.numerics.working`);
        None when that is ``system`` itself.
    T : numpy.ndarray or None
        The similarity ``x = T x_w`` (None with ``working``).
    P_working : numpy.ndarray or None
        The KYP matrix of ``working``; ``P = T^-T P_working T^-1``.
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
    working: StateSpaceData | None = None
    T: np.ndarray | None = None
    P_working: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "verdict", Verdict(self.verdict))
        for key in ("P", "T", "P_working"):
            X = getattr(self, key)
            if X is not None:
                X = np.array(X, dtype=float)
                X.setflags(write=False)
                object.__setattr__(self, key, X)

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

    @limit_blas_threads
    def verify(self, rtol: float | None = None, *, eq_rtol: float | None = None,
               pr_rtol: float | None = None, rigorous: bool = False) -> bool | None:
        """Independent numpy re-check of the stored witness (``rigorous=True``: a proof in ball arithmetic).

        CERTIFIED: :func:`lmispr.certify.checks.kyp.check_certificate`: the KYP
        check of ``P`` on ``system`` (eigenvalues by ``numpy.linalg.eigvalsh``)
        or, with a working realization, the similarity residuals, the KYP
        check of ``P_working`` on ``working``, and ``P`` on ``system`` (or
        its consistency with ``T^-T P_working T^-1`` where the given
        coordinates are too ill-conditioned for that check), with the stored
        tolerances unless overridden. REFUTED: the refutation witness is
        recomputed from ``system`` against its rounding-error bound (the
        eigenvalue, the Hermitian part at ``omega`` by dense solves, or the
        matrix condition). INCONCLUSIVE: False.

        ``rigorous=True`` (needs the extra ``lmispr[rigorous]``, python-flint)
        returns True (proved for the stored floating-point data), False
        (disproved) or None (undecided) from
        :func:`lmispr.certify.checks.rigorous.rigorous_verify`: for CERTIFIED, the
        KYP inequality of ``P`` on ``system`` in ball arithmetic (for
        ``D = 0`` with an exact certificate enclosed near ``P``); for
        REFUTED, a frequency witness re-evaluated in complex ball
        arithmetic (other witnesses: None); INCONCLUSIVE: None.

        Examples
        --------
        >>> from lmispr.certify import certify_spr
        >>> certify_spr(([[-1.0]], [[1.0]], [[-1.0]])).verify()
        True
        >>> certify_spr(([[-1.0]], [[1.0]], [[2.0]])).verify(rigorous=True)
        True
        """
        if rigorous:
            from .checks.rigorous import rigorous_verify
            return rigorous_verify(self)
        if self.system.is_discrete:
            return self._verify_discrete(rtol, pr_rtol)
        if self.verdict is Verdict.CERTIFIED:
            if self.P is None or (self.working is not None and (self.T is None or self.P_working is None)):
                return False
            tols = {"rtol": self._tol("rtol", rtol), "eq_rtol": self._tol("eq_rtol", eq_rtol),
                    "pr_rtol": self._tol("pr_rtol", pr_rtol), "feedthrough_tol": self._tol("feedthrough_tol", None)}
            ok, _, _ = check_certificate(self.system, self.P, self.strict, int(self.evidence.get("null_dim", 0)), tols,
                                         working=self.working, T=self.T, P_working=self.P_working)
            return bool(ok)
        if self.verdict is Verdict.REFUTED:
            return check_refutation(self.system, self.evidence, self.strict,
                                    {k: self._tol(k, None) for k in _HAM_KEYS})
        return False

    def _verify_discrete(self, rtol: float | None, pr_rtol: float | None) -> bool:
        """:meth:`verify` for a discrete-time system (:mod:`lmispr.certify.checks.discrete_kyp`)."""
        s = self.system
        if self.verdict is Verdict.CERTIFIED:
            if self.P is None:
                return False
            return bool(check_discrete_kyp_certificate(s.A, s.B, s.C, s.D, self.P, strict=self.strict,
                                                       rtol=self._tol("rtol", rtol),
                                                       pr_rtol=self._tol("pr_rtol", pr_rtol)).ok)
        if self.verdict is Verdict.REFUTED:
            return check_discrete_refutation(s, self.evidence, self.strict, {k: self._tol(k, None) for k in _HAM_KEYS})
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
        def system(x: StateSpaceData) -> dict[str, Any]:
            return {"A": _to_json(x.A), "B": _to_json(x.B), "C": _to_json(x.C), "D": _to_json(x.D),
                    "n": int(x.nstates), "m": int(x.ninputs),
                    "dt": (True if x.dt is True else float(x.dt)) if x.is_discrete else None}

        def matrix(X: np.ndarray | None) -> Any:
            return None if X is None else _to_json(X)

        return {
            "verdict": self.verdict.value,
            "strict": bool(self.strict),
            "method": self.method,
            "system": system(self.system),
            "P": matrix(self.P),
            "margins": _to_json(self.margins),
            "evidence": _to_json(self.evidence),
            "solver": _to_json(self.solver),
            "tolerances": _to_json(self.tolerances),
            "seconds": float(self.seconds),
            "working": None if self.working is None else system(self.working),
            "T": matrix(self.T),
            "P_working": matrix(self.P_working),
        }

    @classmethod
    def register_dict_kind(cls, marker: str, subclass: type) -> None:
        """Let :meth:`from_dict` return ``subclass.from_dict(d)`` when ``d["system"][marker]`` is true.

        A subclass defined in a higher layer (the second-order
        :class:`~lmispr.certify.structure.energy.StructureCertificate`) registers
        itself, so this module never imports upward."""
        _DICT_KINDS[marker] = subclass

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Certificate":
        """Inverse of :meth:`to_dict` (a second-order certificate's dict gives a ``StructureCertificate``)."""
        if cls is Certificate and isinstance(d.get("system"), Mapping):
            for marker, sub in _DICT_KINDS.items():     # subclasses registered by the layers above
                if d["system"].get(marker):
                    return sub.from_dict(d)

        def system(sd: Mapping[str, Any]) -> StateSpaceData:
            n, m = int(sd.get("n", len(sd["A"]))), int(sd.get("m", len(sd["D"])))
            return StateSpaceData(np.asarray(sd["A"], dtype=float).reshape(n, n),
                                  np.asarray(sd["B"], dtype=float).reshape(n, m),
                                  np.asarray(sd["C"], dtype=float).reshape(m, n),
                                  np.asarray(sd["D"], dtype=float).reshape(m, m), sd.get("dt"))

        s = system(d["system"])
        n = s.nstates

        def matrix(key: str) -> np.ndarray | None:
            return None if d.get(key) is None else np.asarray(d[key], dtype=float).reshape(n, n)

        return cls(verdict=Verdict(d["verdict"]), strict=bool(d["strict"]), method=str(d["method"]),
                   system=s, P=matrix("P"), margins=_from_json(dict(d.get("margins", {}))),
                   evidence=_from_json(dict(d.get("evidence", {}))), solver=_from_json(dict(d.get("solver", {}))),
                   tolerances=_from_json(dict(d.get("tolerances", {}))), seconds=float(d.get("seconds", 0.0)),
                   working=None if d.get("working") is None else system(d["working"]), T=matrix("T"),
                   P_working=matrix("P_working"))

    def __repr__(self) -> str:
        extra = ""
        if self.verdict is Verdict.REFUTED and "omega" in self.evidence:
            extra = f", omega={self.evidence['omega']:.6g}"
        if self.system.is_discrete:
            extra += f", dt={self.system.dt}"
        return (f"Certificate(verdict={self.verdict.value!r}, strict={self.strict}, method={self.method!r}, "
                f"n={self.system.nstates}, m={self.system.ninputs}, reason={self.reason!r}{extra}, "
                f"solver={self.solver.get('name')!r}, seconds={self.seconds:.3g})")
