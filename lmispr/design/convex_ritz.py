"""Fixed-pole Ritz SPR designs as convex programs, with exact SPR by the KYP LMI.

The Ritz controller (paper, Sections 5.2 and 6.2) is ``G(s) = sum_n H_n phi_n(s)``
with ``phi_n(s) = (s - a)^{n-1} / (s + a)^n`` and ``m x m`` coefficients ``H_n``
(``h_n`` scalars in the SISO case). Its realization has ``Ac = kron(Ac1(a), I_m)``
and ``Bc = kron(1_N, I_m)``, fixed by the pole, and ``Cc = [H_1 ... H_N]``
(:func:`lmispr.parameterizations.ritz.ritz_realization`). The MIMO form has full
matrix coefficients, which is richer than the paper's ``g(s) Z``.

The SPR set is an LMI, with no frequency grid
---------------------------------------------
``(Ac, Bc)`` is controllable and ``Ac`` is Hurwitz, so by the KYP lemma ``G`` is
SPR exactly when some ``P`` satisfies ``P Ac + Ac' P < 0`` and ``P Bc = Cc'``.
The coefficients are therefore a *linear image* of an LMI cone,
``Cc = Bc' P``. This module keeps ``P`` as the decision variable and defines
``Cc`` from it, so that ``P Bc = Cc'`` holds to rounding and the first Markov
parameter ``Cc Bc = Bc' P Bc`` is symmetric by construction. The substitution
``s = a sigma`` shows that the set is the same cone for every pole. It is
posed on the frequency-normalised realization ``A1 = Ac / a = -(I + 2L)``
(``L`` the strictly lower triangular ones), which is input-normal (its
controllability Gramian is ``I / 2``, because the Ritz functions are
orthogonal in H2). The coefficients are scaled by ``a`` and by a gain scale,
so that the unknowns are of order one. The strictness margin is relative and
hereditary (:class:`RitzSPRSet`)::

    C = B' P + margin trace(P) C0,   P >= 0,   sym(P A1 + A1' P) <= 0

Here ``C0 = [I, 0, ..., 0]`` is the term ``I / (s + a)``. Every member is
``G_pr + margin trace(P) I / (s + a)``, with ``G_pr`` positive real, so it is
SPR, with the strict KYP matrix ``P + margin trace(P) P0`` (``P0`` certifies
``C0``). The certificate's strictness relative to its own size is therefore
at least about ``margin t0`` (``t0`` is 0.033 at ``N = 8``), which is what an
independent check needs. The set is a cone, so the variables can be rescaled
at every step, and it is inherited when the order grows by appending
``H_{N+1} = 0``.
Each solution's strict certificate is re-checked with
:func:`numpy.linalg.eigvalsh`, and the exported ``(Ac, Bc, Cc, P)`` with
:func:`lmispr.kyp.check_kyp_certificate`. An inaccurate status or a failed
re-check counts as infeasible; Clarabel is the default solver and SCS the
fallback.

Two design programs
-------------------
``convex-ritz-approx`` (:func:`design_convex_ritz_approx`)
    The SPR approximation of the unconstrained H2-optimal controller
    ``K_ref``, in the spirit of Damaren, Marquez and Buckley (1996): minimise
    ``||W_o (K_ref - G) W_i||_2^2`` over the LMI, a convex QP in the
    coefficients. By default the weights ``W_o = P12 (I + K_ref P22)^-1`` and
    ``W_i = (I + P22 K_ref)^-1 P21`` are the closed-loop maps around
    ``K_ref``. The objective is then the second-order term of
    ``J2^2(K_ref + dK) - J2^2(K_ref)`` (exact to that order for a stable
    plant, by the Youla parameterisation). ``weight="none"`` gives the plain
    H2 distance. The objective is evaluated exactly with Gramians (one small
    Lyapunov equation and one Sylvester equation per pole) when ``K_ref`` is
    stable, and by quadrature on a dense frequency grid otherwise. The pole
    ``a`` is chosen by a golden-section search over ``log a`` on the *true*
    closed-loop ``J2``, seeded by a coarse grid that contains the paper's
    Table 2 and Table 4 poles.

``convex-ritz-scp`` (:func:`design_convex_ritz_scp`)
    Sequential convex programming on the true ``J2``. Each step minimises the
    exact gradient of ``J2^2`` (:func:`lmispr.h2_norm_and_gradient`) plus a
    proximal term in a trust region, subject to the SPR LMI and, for plants
    with ``Cp``, the LMI ``Kp >= margin I``. The pole is in the linearisation
    (through ``log a``). A step is accepted only if the true ``J2`` decreases,
    and the iteration stops at a KKT point, where the criticality measure
    falls below ``kkt_tol``. The order is swept ``N = 1 .. N_max`` with warm
    starts.

Notes
-----
The default reference of the approximation is
``lmispr.design.lqg.design_h2_optimal(plant)`` (the unconstrained H2 optimum,
over ``Kp`` where the plant has ``Cp``); pass ``reference=`` to use another.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np
import scipy.linalg as sla

from ..h2 import h2_norm, h2_norm_and_gradient
from ..certify.check import check_kyp_certificate
from ..certify.lmi import check_solver, pr_kyp_constraints, spr_kyp_constraints
from ..parameterizations.ritz import ritz_realization
from ..plant import GeneralizedPlant, as_kp
from ..systems import StateSpaceData, as_controller
from .result import DesignResult, NotApplicable, make_result, require_square_plant

__all__ = [
    "PAPER_POLES",
    "RitzSPRSet",
    "design_convex_ritz_approx",
    "design_convex_ritz_scp",
    "pole_grid",
    "ritz_controller",
]

#: The poles ``a`` of the paper's Table 2 (single link, n = 1..5) and Table 4
#: (two-link arm, n = 1..5); every pole grid of this module contains them.
PAPER_POLES: tuple[float, ...] = (67.5816, 51.5546, 57.5076, 33.1138, 42.2523,
                                  104.4510, 105.7637, 105.4809, 105.4107, 105.4056)

#: Default strictness margin of the LMIs, in the normalised units above.
DEFAULT_MARGIN = 1e-5

#: Solver settings; other SDP solvers accepted by lmispr.kyp.check_solver run with their defaults.
_SOLVER_OPTIONS: dict[str, dict[str, Any]] = {
    "CLARABEL": {},
    "SCS": {"eps_abs": 1e-8, "eps_rel": 1e-8, "max_iters": 20_000},
}


# ---------------------------------------------------------------------------
# validation helpers
# ---------------------------------------------------------------------------
def _check_order(N: Any, name: str = "N") -> int:
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or not 1 <= N <= 30:
        raise ValueError(f"{name} must be an integer between 1 and 30, found {N!r}")
    return int(N)


def _check_positive(x: Any, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a real number, found {type(x).__name__}") from exc
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be positive and finite, found {x!r}")
    return v


def _check_solvers(solver: str, fallback: str | None) -> tuple[str, ...]:
    """The solver chain ``(solver, fallback)``, checked by :func:`lmispr.kyp.check_solver`."""
    chain = check_solver([solver] if fallback is None else [solver, fallback])
    return tuple(dict.fromkeys(chain))


def _check_options(options: Mapping[str, Any], allowed: Mapping[str, Any], method: str) -> dict[str, Any]:
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise TypeError(f"{method} got unknown options {unknown}; valid options are {sorted(allowed)}")
    out = dict(allowed)
    out.update(options)
    return out


def pole_grid(plant: GeneralizedPlant, n: int = 12, extra: Sequence[float] = PAPER_POLES) -> np.ndarray:
    """A coarse grid of candidate Ritz poles for ``plant``.

    The grid is ``n`` log-spaced values from a tenth of the smallest to ten
    times the largest nonzero natural frequency of the plant, merged with
    ``extra`` (by default :data:`PAPER_POLES`, the poles of the paper's
    Tables 2 and 4).

    Examples
    --------
    >>> import lmispr
    >>> g = pole_grid(lmispr.plants.pinned_beam(example=1), n=4)
    >>> bool(67.5816 in g), g.size
    (True, 14)
    """
    lam = np.abs(np.linalg.eigvals(plant.A))
    lam = lam[lam > 1e-9 * max(1.0, float(lam.max(initial=0.0)))]
    lo, hi = (0.1 * lam.min(), 10.0 * lam.max()) if lam.size else (0.1, 100.0)
    grid = np.geomspace(lo, hi, n) if n > 1 else np.array([np.sqrt(lo * hi)])
    return np.unique(np.concatenate([grid, np.asarray(extra, dtype=float)]))


def _default_pole_grid(plant: GeneralizedPlant, quick: bool) -> np.ndarray:
    # quick: six log-spaced poles and the paper's first SISO and MIMO poles
    return pole_grid(plant, n=6, extra=(PAPER_POLES[0], PAPER_POLES[5])) if quick else pole_grid(plant)


def _pole_bounds(plant: GeneralizedPlant) -> tuple[float, float]:
    g = pole_grid(plant, n=2, extra=())
    return float(g.min() * 1e-2), float(g.max() * 1e2)


# ---------------------------------------------------------------------------
# the exact SPR set of the Ritz coefficients
# ---------------------------------------------------------------------------
@lru_cache(maxsize=64)
def _unit_ritz(N: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """``(A1, B)``: the Ritz realization at ``a = 1`` (read-only, cached); ``Ac = a A1``."""
    A1, B = ritz_realization(1.0, N, m)
    A1.setflags(write=False)
    B.setflags(write=False)
    return A1, B


def ritz_controller(a: float, Cc: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The realization ``(Ac, Bc, Cc)`` of the Ritz controller with pole ``a``.

    Parameters
    ----------
    a : float
        The pole, ``a > 0``.
    Cc : array_like
        ``[h_1 ... h_N]`` (SISO, a row or a 1-D array) or ``[H_1 ... H_N]``
        (``m x N m``).

    Examples
    --------
    >>> Ac, Bc, Cc = ritz_controller(2.0, [3.0, 1.0])
    >>> Ac.shape, Bc.ravel().tolist(), Cc.tolist()
    ((2, 2), [1.0, 1.0], [[3.0, 1.0]])
    """
    C = np.atleast_2d(np.asarray(Cc, dtype=float))
    m = C.shape[0]
    if C.shape[1] % m or C.shape[1] == 0:
        raise ValueError(f"Cc must be m x (N m) with N >= 1, found shape {C.shape}")
    a = _check_positive(a, "a")
    A1, B = _unit_ritz(C.shape[1] // m, m)
    return a * A1, B.copy(), C


@dataclass(frozen=True)
class LMICheck:
    """The numpy re-check of a strict KYP certificate (normalised units).

    Attributes
    ----------
    ok : bool
        Both strict inequalities hold: ``min_eig_P > 0`` and
        ``max_eig_kyp < 0``, each by more than ``tol``.
    min_eig_P : float
        Smallest eigenvalue of the certificate ``P``.
    max_eig_kyp : float
        Largest eigenvalue of ``sym(P A1 + A1' P)``.
    tol : float
        The threshold used.
    """

    ok: bool
    min_eig_P: float
    max_eig_kyp: float
    tol: float

    def to_dict(self) -> dict[str, Any]:
        """Plain floats and a bool."""
        return {"verified": bool(self.ok), "min_eig_P": float(self.min_eig_P),
                "max_eig_kyp": float(self.max_eig_kyp), "tol": float(self.tol)}


@lru_cache(maxsize=None)
def _first_term_certificate(N: int) -> tuple[np.ndarray, float]:
    """A strict KYP matrix ``P0`` of ``1 / (s + 1)`` in the order-``N`` normalised realization.

    ``P0`` maximises ``t`` subject to ``sym(P0 A1 + A1' P0) <= -t I``,
    ``P0 >= t I`` and ``B' P0 = e_1'``; it exists for every ``N`` (``t``
    falls from 1 at ``N = 1`` to about 0.03 at ``N = 8``). The equality is
    then restored to rounding by a symmetric rank-two correction. Returns
    ``(P0, t)`` with ``t`` re-computed by ``eigvalsh``.
    """
    import cvxpy as cp

    A1, B = ritz_realization(1.0, N)
    e1 = np.zeros((1, N))
    e1[0, 0] = 1.0
    if N == 1:
        P0 = np.eye(1)
    else:
        P = cp.Variable((N, N), symmetric=True)
        t = cp.Variable()
        prob = cp.Problem(cp.Maximize(t), spr_kyp_constraints(P, A1, B, e1, margin=t) + [t <= 1.0])
        res = _solve(prob, check_solver(None))
        if not res.ok or P.value is None:  # pragma: no cover - small and well posed
            raise RuntimeError(f"could not compute the first-term KYP certificate for N = {N}: {res.status}")
        P0 = 0.5 * (P.value + P.value.T)
        r = e1 - B.T @ P0                  # B' P0 = e1 + O(1e-9); make it exact
        P0 = P0 + (B @ r + r.T @ B.T) / N - (r @ B).item() * (B @ B.T) / N ** 2
    S0 = P0 @ A1 + A1.T @ P0
    t0 = min(float(np.linalg.eigvalsh(P0)[0]), -float(np.linalg.eigvalsh(0.5 * (S0 + S0.T))[-1]))
    if not t0 > 0:  # pragma: no cover
        raise RuntimeError(f"the first-term KYP certificate for N = {N} is not strict")
    return P0, t0


class RitzSPRSet:
    """The SPR set of order-``N`` Ritz coefficients as an LMI, with a hereditary, scale-free margin.

    Work in the normalised realization ``A1 = -(I + 2L)`` (``kron`` with
    ``I_m``), ``B = kron(1_N, I_m)``, for which the coefficient matrices
    ``C = [H_1 ... H_N]`` of SPR controllers form, for every pole, the cone

        ``SPR_N = {B' P : P A1 + A1' P < 0}``      (the exact KYP lemma).

    The design programs use the closed convex cone

        ``D_N = {B' P + margin trace(P) C0 : P >= 0, sym(P A1 + A1' P) <= 0}``,

    with ``C0 = [I_m, 0, ..., 0]`` (the term ``I / (s + a)``). A member is
    ``G = G_pr + margin trace(P) I / (s + a)`` with ``G_pr`` positive real,
    hence SPR, with the strict KYP matrix ``Pc = P + margin trace(P) P0``
    (:meth:`certificate`), where ``P0`` is the strict certificate of ``C0``
    (strictness ``t0``, from 1 at ``N = 1`` to 0.033 at ``N = 8``). Since
    ``-sym(Pc A1 + A1' Pc) >= margin t0 trace(P) I`` and
    ``Pc >= margin t0 trace(P) I``, the certificate's strictness *relative to
    its own size* is at least about ``margin t0``, whatever the design: the
    margin is what makes the results certifiable with room to spare by an
    independent check (:func:`lmispr.certify.certify_spr`). ``D_N`` is a cone,
    so the design variables can be rescaled freely. It is inherited by the
    next order: ``[C, 0]`` is in ``D_{N+1}`` whenever ``C`` is in ``D_N``
    (take ``blkdiag(P, 0)``, which has the same trace). ``D_N`` increases to
    ``SPR_N`` as the margin goes to zero. The symmetric part of
    ``P A1 + A1' P`` is constrained explicitly.

    Parameters
    ----------
    N : int
        Number of Ritz terms.
    m : int
        Channels (1 for SISO).
    margin : float
        The relative margin (default :data:`DEFAULT_MARGIN`).

    Examples
    --------
    >>> S = RitzSPRSet(2)
    >>> S.contains([1.0, 0.2]), S.contains([1.0, 3.0])
    (True, False)
    >>> round(S.kyp_margin([1.0, 0.0]), 3)
    0.36
    """

    def __init__(self, N: int, m: int = 1, margin: float = DEFAULT_MARGIN) -> None:
        self.N = _check_order(N)
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1:
            raise ValueError(f"m must be an integer >= 1, found {m!r}")
        self.m = int(m)
        self.margin = _check_positive(margin, "margin")
        if self.margin >= 0.1:
            raise ValueError(f"margin must be below 0.1, found {margin!r}")
        self.A1, self.B = ritz_realization(1.0, self.N, self.m)
        self.size = self.N * self.m
        self.C0 = np.zeros((self.m, self.size))
        self.C0[:, :self.m] = np.eye(self.m)

    @property
    def P0(self) -> np.ndarray:
        """The strict KYP matrix of ``C0`` (``kron(P0_siso, I_m)``)."""
        return np.kron(_first_term_certificate(self.N)[0], np.eye(self.m))

    def constraints(self, P: Any) -> list:
        """The positive-real LMIs ``P >= 0``, ``-sym(P A1 + A1' P) >= 0`` on a symmetric cvxpy ``P``.

        Built by :func:`lmispr.kyp.pr_kyp_constraints` with ``C = B' P``; its
        equality ``P B = C'`` holds identically here and is left out.
        """
        import cvxpy as cp

        cons = pr_kyp_constraints(P, self.A1, self.B, self.B.T @ P)
        return [c for c in cons if not isinstance(c, cp.constraints.Equality)]

    def coefficients(self, P: Any) -> Any:
        """``C = B' P + margin trace(P) C0``: the coefficients ``[H_1 ... H_N]`` that ``P`` certifies."""
        if isinstance(P, np.ndarray):
            return self.B.T @ P + (self.margin * float(np.trace(P))) * self.C0
        import cvxpy as cp

        return self.B.T @ P + self.margin * cp.trace(P) * self.C0

    def certificate(self, P: np.ndarray) -> np.ndarray:
        """The strict KYP matrix ``P + margin trace(P) P0`` of ``coefficients(P)``."""
        P = 0.5 * (np.asarray(P, dtype=float) + np.asarray(P, dtype=float).T)
        return P + (self.margin * float(np.trace(P))) * self.P0

    def check(self, P: np.ndarray) -> LMICheck:
        """Re-check the strict certificate of ``P`` with ``eigvalsh``.

        The threshold is ``1e-2 margin t0 trace(P)``, with ``t0`` the
        strictness of ``P0``: far above the solver's residuals (about ``1e-9``
        relative) and below the strictness ``margin t0 trace(P)`` that an
        exact solution has.
        """
        P = 0.5 * (np.asarray(P, dtype=float) + np.asarray(P, dtype=float).T)
        Pc = self.certificate(P)
        S = Pc @ self.A1 + self.A1.T @ Pc
        S = 0.5 * (S + S.T)
        tol = 1e-2 * self.margin * max(float(np.trace(P)), 0.0) * _first_term_certificate(self.N)[1]
        lo = float(np.linalg.eigvalsh(Pc)[0])
        hi = float(np.linalg.eigvalsh(S)[-1])
        return LMICheck(bool(np.all(np.isfinite(Pc)) and tol > 0 and lo > tol and hi < -tol), lo, hi, tol)

    def kyp_margin(self, C: Any, *, solver: str = "CLARABEL", fallback: str | None = "SCS") -> float:
        """The strictness ``max t`` of the exact KYP LMI for ``C / ||C||`` (capped at 1).

        Solves ``max t`` subject to ``sym(P A1 + A1' P) <= -t I``,
        ``P >= t I``, ``P B = C' / ||C||`` (built by
        :func:`lmispr.kyp.spr_kyp_constraints`); the Ritz controller is SPR
        exactly when the optimum is positive. Returns ``-inf`` when the LMI is
        infeasible even for negative ``t`` (``C`` outside the affine range)
        and NaN when no solver returns an accurate answer.
        """
        import cvxpy as cp

        C = np.atleast_2d(np.asarray(C, dtype=float))
        if C.shape != (self.m, self.size):
            raise ValueError(f"C must have shape {(self.m, self.size)}, found {C.shape}")
        nrm = float(np.linalg.norm(C))
        if nrm == 0:
            return -math.inf
        P = cp.Variable((self.size, self.size), symmetric=True)
        t = cp.Variable()
        cons = spr_kyp_constraints(P, self.A1, self.B, C / nrm, margin=t)
        prob = cp.Problem(cp.Maximize(t), cons + [t <= 1.0])
        res = _solve(prob, _check_solvers(solver, fallback))
        if res.ok and t.value is not None:
            return float(t.value)
        if str(prob.status) == "infeasible":
            return -math.inf
        return math.nan

    def contains(self, C: Any, *, tol: float = 1e-7, **solver: Any) -> bool:
        """Whether the Ritz controller with coefficients ``C`` is SPR (any pole): ``kyp_margin(C) > tol``."""
        return bool(self.kyp_margin(C, **solver) > tol)


class _SolveResult(NamedTuple):
    ok: bool
    status: str
    solver: str


def _solve(problem: Any, solvers: Sequence[str]) -> _SolveResult:
    """Solve with the first solver that reports OPTIMAL; anything else is a failure."""
    import cvxpy as cp

    status, used = "not solved", ""
    for s in solvers:
        used = s
        try:
            with warnings.catch_warnings():   # an inaccurate status is handled here: it is a failure
                warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
                problem.solve(solver=s, **_SOLVER_OPTIONS.get(s, {}))
        except cp.error.SolverError as exc:
            status = f"solver error: {exc}"
            continue
        status = str(problem.status)
        if problem.status == cp.OPTIMAL:
            return _SolveResult(True, status, s)
    return _SolveResult(False, status, used)


def _design_certificate(cone: RitzSPRSet, P: np.ndarray, a: float, scale: float, Cc: np.ndarray,
                        solver: str, status: str) -> dict[str, Any]:
    """The design LMI's certificate mapped to the exported ``(Ac, Bc, Cc)`` and re-checked.

    With ``Cc = a scale C(P)`` (:meth:`RitzSPRSet.coefficients`) and
    ``Ac = a A1``, the matrix ``Pd = a scale certificate(P)`` satisfies
    ``Pd Bc = Cc'`` and ``Pd Ac + Ac' Pd = a^2 scale sym(Pc A1 + A1' Pc)``:
    it is a KYP matrix of the exported controller. It is checked with
    ``eigvalsh`` in the normalised units and by
    :func:`lmispr.kyp.check_kyp_certificate` on the exported realization.
    """
    chk = cone.check(P)
    Ac, Bc = ritz_realization(a, cone.N, cone.m)
    Pd = (a * scale) * cone.certificate(P)
    K = Pd @ Ac + Ac.T @ Pd
    resid = float(np.linalg.norm(Pd @ Bc - Cc.T) / max(np.linalg.norm(Cc), np.finfo(float).tiny))
    lam_P = float(np.linalg.eigvalsh(Pd)[0])
    lam_K = float(np.linalg.eigvalsh(0.5 * (K + K.T))[-1])
    kyp = check_kyp_certificate(Ac, Bc, Cc, np.zeros((cone.m, cone.m)), Pd, strict=True)
    out = chk.to_dict()
    out.update({"P": Pd.tolist(), "min_eig_P_exported": lam_P, "max_eig_PA_AP_exported": lam_K,
                "relative_residual_PB_minus_Cc": resid, "margin": cone.margin, "solver": solver,
                "status": status, "kyp_check": {"ok": bool(kyp.ok), **{k: float(v) for k, v in kyp.margins.items()},
                                                "failures": list(kyp.failures)},
                "verified": bool(chk.ok and kyp.ok and lam_P > 0 and lam_K < 0),
                "note": "P is a KYP matrix of the exported (Ac, Bc, Cc): P Ac + Ac'P < 0, P Bc = Cc'; "
                        "checked in the design units and by lmispr.kyp.check_kyp_certificate"})
    return out


# ---------------------------------------------------------------------------
# small state-space algebra for the approximation objective
# ---------------------------------------------------------------------------
class _SS(NamedTuple):
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def _static(D: np.ndarray) -> _SS:
    p, m = D.shape
    return _SS(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0)), D)


def _kron_eye_left(k: int, S: _SS) -> _SS:       # I_k (x) S
    I = np.eye(k)
    return _SS(*(np.kron(I, X) for X in S))


def _kron_eye_right(S: _SS, k: int) -> _SS:      # S (x) I_k
    I = np.eye(k)
    return _SS(*(np.kron(X, I) for X in S))


def _transpose(S: _SS) -> _SS:
    return _SS(S.A.T, S.C.T, S.B.T, S.D.T)


def _series(first: _SS, second: _SS) -> _SS:
    """``second * first``: the output of ``first`` drives ``second``."""
    n1, n2 = first.A.shape[0], second.A.shape[0]
    A = np.block([[first.A, np.zeros((n1, n2))], [second.B @ first.C, second.A]])
    B = np.vstack([first.B, second.B @ first.D])
    C = np.hstack([second.D @ first.C, second.C])
    return _SS(A, B, C, second.D @ first.D)


def _append_inputs(S1: _SS, S2: _SS) -> _SS:
    """``[S1, S2]``: two systems side by side, sharing the output."""
    n1, n2 = S1.A.shape[0], S2.A.shape[0]
    A = np.block([[S1.A, np.zeros((n1, n2))], [np.zeros((n2, n1)), S2.A]])
    B = np.block([[S1.B, np.zeros((n1, S2.B.shape[1]))], [np.zeros((n2, S1.B.shape[1])), S2.B]])
    return _SS(A, B, np.hstack([S1.C, S2.C]), np.hstack([S1.D, S2.D]))


def _freqresp(S: _SS, w: np.ndarray) -> np.ndarray:
    if S.A.shape[0] == 0:
        return np.broadcast_to(S.D.astype(complex), (w.size,) + S.D.shape).copy()
    return StateSpaceData(*(np.array(X, dtype=float) for X in S)).freqresp(w)


def _quadrature(poles: np.ndarray, n_grid: int) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies and weights for ``(1/pi) int_0^inf f(w) dw`` of a strictly proper ``|F|^2``.

    Log-spaced points from ``1e-3`` times the slowest to ``1e3`` times the
    fastest pole, refined around every lightly damped pole, with the
    trapezoidal rule and the two tails (``f`` constant below, ``f ~ 1/w^2``
    above).
    """
    mag = np.abs(poles)
    mag = mag[mag > 1e-12 * max(1.0, float(mag.max(initial=1.0)))]
    lo, hi = (1e-3 * mag.min(), 1e3 * mag.max()) if mag.size else (1e-3, 1e3)
    pts = [np.geomspace(lo, hi, n_grid)]
    for lam in poles:
        wn, sig = abs(lam.imag), abs(lam.real)
        if wn > 0 and sig < 0.5 * abs(lam):
            pts.append(wn + sig * np.linspace(-12.0, 12.0, 97))
    w = np.unique(np.concatenate(pts))
    w = w[(w >= lo) & (w <= hi)]
    wts = np.zeros_like(w)
    dw = np.diff(w)
    wts[:-1] += 0.5 * dw
    wts[1:] += 0.5 * dw
    wts[0] += w[0]
    wts[-1] += w[-1]
    return w, wts / np.pi


@dataclass
class _Reference:
    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Kp: np.ndarray | None
    J2: float
    method: str


def _as_reference(reference: Any, plant: GeneralizedPlant) -> _Reference:
    if reference is None:
        # imported here: lqg imports result, which convex_ritz also needs first
        from .lqg import design_h2_optimal

        try:
            reference = design_h2_optimal(plant, certify=False)
        except ValueError as exc:
            raise NotApplicable(f"the H2-optimal reference controller does not exist on {plant.name!r}: {exc}") from exc
    if isinstance(reference, tuple) and len(reference) == 2:
        ctrl, Kp = reference
    else:
        ctrl, Kp = reference, getattr(reference, "Kp", None)
    Ac, Bc, Cc = as_controller(ctrl, "reference")
    if Bc.shape[1] != plant.p or Cc.shape[0] != plant.m:
        raise ValueError(f"reference must map {plant.p} measurements to {plant.m} controls, "
                         f"found Bc with {Bc.shape[1]} columns and Cc with {Cc.shape[0]} rows")
    if Kp is None and plant.Cp is not None:
        raise ValueError(f"plant {plant.name!r} has Cp, so the reference needs its Kp")
    K = None if Kp is None or plant.Cp is None else as_kp(Kp, plant.m)
    J2 = h2_norm(plant, (Ac, Bc, Cc), K)
    if not np.isfinite(J2):
        raise ValueError("the reference controller does not stabilise the plant")
    return _Reference(Ac, Bc, Cc, K, J2, getattr(reference, "method", "given"))


class _ApproxObjective:
    """``||W_o (K_ref - G) W_i||^2 = theta' G theta - 2 c' theta + r0`` with ``theta = vec(Cc)``."""

    def __init__(self, plant: GeneralizedPlant, ref: _Reference, weight: str, evaluation: str, n_grid: int):
        P = plant if ref.Kp is None else plant.prewrap(ref.Kp)
        m, p = plant.m, plant.p
        self.m, self.p = m, p
        Ar, Br, Cr = ref.Ac, ref.Bc, ref.Cc
        if weight == "closed-loop":
            Acl = np.block([[P.A, -P.B2 @ Cr], [Br @ P.C2, Ar]])
            nr = Ar.shape[0]
            Wi = _SS(Acl, np.vstack([P.B1, Br @ P.D21]), np.hstack([P.C2, np.zeros((p, nr))]), P.D21)
            Wo = _SS(Acl, np.vstack([P.B2, np.zeros((nr, m))]), np.hstack([P.C1, -P.D12 @ Cr]), P.D12)
            # vec(Wo E Wi) = (Wi^T (x) Wo) vec(E) = (Wi^T (x) I)(I (x) Wo) vec(E)
            self.omega = _series(_kron_eye_left(p, Wo), _kron_eye_right(_transpose(Wi), P.nz))
            self._wi, self._wo = Wi, Wo
        elif weight == "none":
            self.omega = _static(np.eye(m * p))
            self._wi = self._wo = None
        else:
            raise ValueError(f"weight must be 'closed-loop' or 'none', found {weight!r}")
        nr = Ar.shape[0]
        self.vecK = _SS(np.kron(np.eye(p), Ar), Br.reshape(-1, 1, order="F"), np.kron(np.eye(p), Cr),
                        np.zeros((m * p, 1)))
        self.ref = ref
        self.weight = weight
        ref_stable = nr == 0 or float(np.max(np.linalg.eigvals(Ar).real)) < 0
        if evaluation == "auto":
            evaluation = "gramian" if ref_stable else "grid"
        elif evaluation == "gramian" and not ref_stable:
            raise ValueError("evaluation='gramian' needs a stable reference controller; use 'grid' or 'auto'")
        elif evaluation not in ("gramian", "grid"):
            raise ValueError(f"evaluation must be 'auto', 'gramian' or 'grid', found {evaluation!r}")
        if evaluation == "grid" and weight == "none":
            if nr and np.min(np.abs(np.linalg.eigvals(Ar).real)) < 1e-9 * max(1.0, np.abs(np.linalg.eigvals(Ar)).max()):
                raise NotApplicable("the reference controller has poles on the imaginary axis, so its L2 distance "
                                    "to any Ritz controller is infinite; use weight='closed-loop'")
        self.evaluation = evaluation
        self.n_grid = int(n_grid)
        if evaluation == "gramian":
            # Psi = Omega X: only the X-block of its observability Gramian enters B_Psi' Q B_Psi, and
            # Omega's own Gramian is the same for every pole, so it is computed once here.
            Om = self.omega
            if Om.A.shape[0]:
                if not float(np.max(np.linalg.eigvals(Om.A).real)) < 0:
                    raise ValueError("the closed loop of the reference controller is not stable")
                Qoo = sla.solve_continuous_lyapunov(Om.A.T, -Om.C.T @ Om.C)
                self._R = Om.B.T @ (0.5 * (Qoo + Qoo.T)) + Om.D.T @ Om.C
            self._DD = Om.D.T @ Om.D

    def _phi(self, a: float, N: int) -> _SS:
        Ac1, Bc1 = ritz_realization(a, N)
        mp = self.m * self.p
        I = np.eye(mp)
        return _SS(np.kron(Ac1.T, I), np.eye(N * mp), np.kron(Bc1.T, I), np.zeros((mp, N * mp)))

    def quadratic(self, a: float, N: int) -> tuple[np.ndarray, np.ndarray, float]:
        """``(G, c, r0)`` at pole ``a`` and order ``N``."""
        X = _append_inputs(self._phi(a, N), self.vecK)
        k = N * self.m * self.p
        if self.evaluation == "gramian":
            # Observability Gramian of Psi = [[A_X, 0], [B_Om C_X, A_Om]], C_Psi = [D_Om C_X, C_Om]:
            #   A_X' Y + Y A_Om = -C_X' (B_Om' Q_OmOm + D_Om' C_Om)                      (cross block)
            #   A_X' Z + Z A_X  = -(C_X' B_Om' Y' + Y B_Om C_X + C_X' D_Om' D_Om C_X)     (X block)
            # and M = B_X' Z B_X.
            Om = self.omega
            rhs = X.C.T @ self._DD @ X.C
            if Om.A.shape[0]:
                Y = sla.solve_sylvester(X.A.T, Om.A, -X.C.T @ self._R)
                YBC = Y @ Om.B @ X.C
                rhs = rhs + YBC + YBC.T
            Z = sla.solve_continuous_lyapunov(X.A.T, -rhs)
            M = X.B.T @ (0.5 * (Z + Z.T)) @ X.B
        else:
            poles = np.concatenate([np.linalg.eigvals(self.omega.A) if self.omega.A.size else np.zeros(0),
                                    np.linalg.eigvals(self.ref.Ac) if self.ref.Ac.size else np.zeros(0),
                                    [-a + 0j]])
            w, wts = _quadrature(poles, self.n_grid)
            Mw = self.response(w, a, N)
            M = np.einsum("k,kij,kil->jl", wts, Mw.conj(), Mw).real
        M = 0.5 * (M + M.T)
        return M[:k, :k], M[:k, k], float(M[k, k])

    def response(self, w: np.ndarray, a: float, N: int) -> np.ndarray:
        """``Omega(jw) [Phi(jw), vec K_ref(jw)]`` on the grid ``w`` (shape ``(len(w), nz nw, k + 1)``)."""
        X = _freqresp(_append_inputs(self._phi(a, N), self.vecK), w)
        if self._wi is None:
            return X
        Wi = _freqresp(self._wi, w)
        Wo = _freqresp(self._wo, w)
        Om = np.stack([np.kron(Wi[i].T, Wo[i]) for i in range(w.size)])
        return Om @ X

    def value(self, a: float, Cc: np.ndarray) -> float:
        """The objective at pole ``a`` and coefficients ``Cc`` (by the same evaluation)."""
        Cc = np.atleast_2d(Cc)
        N = Cc.shape[1] // self.m
        G, c, r0 = self.quadratic(a, N)
        th = Cc.reshape(-1, order="F")
        return float(th @ G @ th - 2 * c @ th + r0)


def _psd_factor(G: np.ndarray, rtol: float = 1e-12) -> np.ndarray:
    """``F`` with ``F'F = G`` (eigenvalues floored at ``rtol`` times the largest)."""
    lam, V = np.linalg.eigh(0.5 * (G + G.T))
    lam = np.clip(lam, rtol * max(lam.max(initial=0.0), np.finfo(float).tiny), None)
    return np.sqrt(lam)[:, None] * V.T


class _ApproxQP:
    """The approximation QP of one order, compiled once (DPP) and re-solved for each pole.

    With ``theta = a s vec(C(P))`` (:meth:`RitzSPRSet.coefficients`), the
    objective ``(theta' G theta - 2 c' theta) / r0`` becomes
    ``||F vec(C)||^2 - 2 c~' vec(C)`` with parameters ``F`` and ``c~``.
    """

    def __init__(self, N: int, m: int, margin: float, solvers: tuple[str, ...]):
        import cvxpy as cp

        self.cone = RitzSPRSet(N, m, margin)
        k = N * m * m
        self.P = cp.Variable((self.cone.size, self.cone.size), symmetric=True)
        self.theta = cp.vec(self.cone.coefficients(self.P), order="F")
        self.F = cp.Parameter((k, k))
        self.c = cp.Parameter(k)
        obj = cp.sum_squares(self.F @ self.theta) - 2 * self.c @ self.theta
        self.problem = cp.Problem(cp.Minimize(obj), self.cone.constraints(self.P))
        self.solvers = solvers

    def solve(self, G: np.ndarray, c: np.ndarray, r0: float, a: float, scale: float
              ) -> tuple[np.ndarray | None, _SolveResult]:
        s = a * scale
        norm = max(r0, np.finfo(float).tiny)
        self.F.value = _psd_factor(G * (s * s / norm))
        self.c.value = c * (s / norm)
        res = _solve(self.problem, self.solvers)
        if not res.ok or self.P.value is None:
            return None, res
        Pv = 0.5 * (self.P.value + self.P.value.T)
        if not self.cone.check(Pv).ok:
            return None, _SolveResult(False, f"{res.status} (failed the eigvalsh re-check)", res.solver)
        return Pv, res


def _golden(fun, lo: float, hi: float, tol: float, max_iter: int = 60) -> None:
    """Golden-section search of ``fun`` on ``[lo, hi]`` (``fun`` records its values)."""
    r = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - r * (hi - lo), lo + r * (hi - lo)
    f1, f2 = fun(x1), fun(x2)
    for _ in range(max_iter):
        if hi - lo < tol:
            break
        if f1 <= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - r * (hi - lo)
            f1 = fun(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + r * (hi - lo)
            f2 = fun(x2)


@dataclass
class _ApproxPoint:
    a: float
    J2: float
    Cc: np.ndarray | None = None
    P: np.ndarray | None = None
    scale: float = 1.0
    objective: float = math.nan
    solve: _SolveResult | None = None


class _Approximation:
    """The SPR approximation of ``K_ref`` with the pole search, for any order."""

    def __init__(self, plant: GeneralizedPlant, ref: _Reference, *, weight: str, evaluation: str, n_grid: int,
                 margin: float, solvers: tuple[str, ...]):
        self.plant, self.ref = plant, ref
        self.objective = _ApproxObjective(plant, ref, weight, evaluation, n_grid)
        self.margin, self.solvers = margin, solvers
        self._qp: dict[int, _ApproxQP] = {}

    def at(self, a: float, N: int) -> _ApproxPoint:
        """The QP's solution at pole ``a`` and its true ``J2`` (``inf`` if infeasible or unstable)."""
        if N not in self._qp:
            self._qp[N] = _ApproxQP(N, self.plant.m, self.margin, self.solvers)
        qp = self._qp[N]
        try:
            G, c, r0 = self.objective.quadratic(a, N)
        except ValueError:
            return _ApproxPoint(a, math.inf)
        # the reference's gain at w = a makes the unknowns of order one
        Kja = _freqresp(self.objective.vecK, np.array([a]))[0]
        scale = max(float(np.linalg.norm(Kja)) / math.sqrt(self.plant.m), 1e-12)
        Pv, res = qp.solve(G, c, r0, a, scale)
        if Pv is None:
            return _ApproxPoint(a, math.inf, solve=res)
        Cc = (a * scale) * qp.cone.coefficients(Pv)
        J2 = h2_norm(self.plant, ritz_controller(a, Cc), self.ref.Kp)
        th = Cc.reshape(-1, order="F")
        val = float(th @ G @ th - 2 * c @ th + r0) / max(r0, np.finfo(float).tiny)
        return _ApproxPoint(a, J2, Cc, Pv, scale, val, res)

    def search(self, N: int, grid: np.ndarray | None, a_tol: float, fixed_a: float | None = None
               ) -> tuple[_ApproxPoint | None, list[_ApproxPoint]]:
        """Grid over ``log a`` then golden section around the best grid pole, on the true ``J2``."""
        seen: dict[float, _ApproxPoint] = {}

        def f(la: float) -> float:
            a = float(math.exp(la))
            if a not in seen:
                seen[a] = self.at(a, N)
            return seen[a].J2

        if fixed_a is not None:
            f(math.log(fixed_a))
        else:
            lg = np.log(np.unique(grid))
            vals = np.array([f(x) for x in lg])
            if np.any(np.isfinite(vals)):
                i = int(np.argmin(vals))
                lo = lg[i - 1] if i > 0 else lg[0] - 1.0
                hi = lg[i + 1] if i < lg.size - 1 else lg[-1] + 1.0
                _golden(f, lo, hi, a_tol)
        pts = list(seen.values())
        finite = [p for p in pts if np.isfinite(p.J2)]
        return (min(finite, key=lambda p: p.J2) if finite else None), pts


def _approx_context(plant: GeneralizedPlant, opt: Mapping[str, Any], margin: float,
                    solvers: tuple[str, ...]) -> _Approximation:
    ref = _as_reference(opt["reference"], plant)
    return _Approximation(plant, ref, weight=opt["weight"], evaluation=opt["evaluation"], n_grid=opt["n_grid"],
                          margin=margin, solvers=solvers)


def _check_grid(grid: Any) -> np.ndarray:
    g = np.asarray(grid, dtype=float)
    if g.ndim != 1 or g.size == 0 or not np.all(np.isfinite(g) & (g > 0)):
        raise ValueError("a_grid must be a non-empty 1-D array of positive poles")
    return np.unique(g)


_APPROX_OPTIONS: dict[str, Any] = {
    "weight": "closed-loop", "reference": None, "evaluation": "auto", "n_grid": 3000, "a": None,
    "a_grid": None, "a_tol": 1e-3, "margin": DEFAULT_MARGIN, "solver": "CLARABEL", "fallback": "SCS",
    "certify": True,
}


def design_convex_ritz_approx(plant: GeneralizedPlant, *, N: int | None = None, quick: bool = False,
                              seed: int = 0, **options: Any) -> DesignResult:
    """Method ``convex-ritz-approx``: the optimal SPR Ritz approximation of the H2-optimal controller.

    For each candidate pole ``a`` the convex QP::

        minimise    ||W_o (K_ref - G) W_i||_2^2
        subject to  G = sum_n H_n phi_n  in the SPR set (the KYP LMI of RitzSPRSet)

    is solved with Clarabel (SCS as fallback); ``a`` is chosen by a
    golden-section search over ``log a`` on the true closed-loop ``J2``,
    seeded by the coarse grid :func:`pole_grid` (which contains the paper's
    Table 2 and 4 poles). ``Kp`` is the reference's.

    Parameters
    ----------
    plant : GeneralizedPlant
        A plant with as many measurements as controls.
    N : int, optional
        The number of Ritz terms (default 8; 3 when ``quick``).
    quick : bool
        Eight candidate poles and a ten times coarser golden section, for CI.
    seed : int
        Unused (the method is deterministic); accepted for the study.
    **options
        ``weight`` : {"closed-loop", "none"}
            The closed-loop maps around the reference (default),
            ``W_o = P12 (I + K_ref P22)^-1`` and ``W_i = (I + P22 K_ref)^-1 P21``,
            for which the objective is the second-order model of the increase
            of ``J2^2`` from the H2 optimum; or none (the plain H2 distance).
        ``reference`` : DesignResult or (controller, Kp), optional
            ``K_ref``; by default ``lmispr.design.lqg.design_h2_optimal(plant)``
            (optimised over ``Kp`` when the plant has ``Cp``).
        ``evaluation`` : {"auto", "gramian", "grid"}
            One Lyapunov equation (needs a stable ``K_ref``; "auto" uses it
            when possible) or quadrature on ``n_grid`` (default 3000)
            log-spaced frequencies refined around lightly damped poles.
        ``a`` : float, optional
            Fix the pole (no search).
        ``a_grid`` : array_like, optional
            The seed grid of poles (default :func:`pole_grid`).
        ``a_tol`` : float
            Golden-section tolerance on ``log a`` (default 1e-3).
        ``margin`` : float
            The SPR margin of :class:`RitzSPRSet` (default 1e-5).
        ``solver``, ``fallback`` : str
            cvxpy solvers (default "CLARABEL" then "SCS"); an inaccurate or
            failed status never counts as feasible.
        ``certify`` : bool
            Certify the result with ``certify_spr`` (default True).

    Returns
    -------
    DesignResult
        ``method="convex-ritz-approx"``, ``family="convex"``; ``info`` holds
        ``a``, ``h`` (SISO) or ``H``, ``objective`` (the weighted distance
        relative to ``||W_o K_ref W_i||^2``), ``a_search`` (pairs
        ``(a, J2)``), the reference and ``lmi_certificate``.

    Raises
    ------
    NotApplicable
        If the plant is not square, has no H2-optimal reference, or no pole
        gives a feasible, stabilising approximation.

    Examples
    --------
    >>> import lmispr
    >>> r = design_convex_ritz_approx(lmispr.plants.pinned_beam(example=1), N=2, quick=True, certify=False)
    >>> r.method, r.order, bool(r.J2 < 2.5), r.info["lmi_certificate"]["verified"]
    ('convex-ritz-approx', 2, True, True)
    """
    t0 = time.perf_counter()
    del seed
    method = "convex-ritz-approx"
    plant = require_square_plant(plant, method)
    opt = _check_options(options, _APPROX_OPTIONS, method)
    N = _check_order(3 if quick else 8) if N is None else _check_order(N)
    margin = _check_positive(opt["margin"], "margin")
    solvers = _check_solvers(opt["solver"], opt["fallback"])
    a_tol = _check_positive(opt["a_tol"], "a_tol") * (10.0 if quick else 1.0)
    fixed_a = None if opt["a"] is None else _check_positive(opt["a"], "a")
    grid = _default_pole_grid(plant, quick) if opt["a_grid"] is None else _check_grid(opt["a_grid"])
    ctx = _approx_context(plant, opt, margin, solvers)
    best, pts = ctx.search(N, grid, a_tol, fixed_a)
    if best is None:
        reasons = sorted({p.solve.status for p in pts if p.solve is not None and not p.solve.ok})
        raise NotApplicable(f"no pole gives a feasible, stabilising SPR approximation on {plant.name!r}"
                            + (f" (solver: {', '.join(reasons)})" if reasons else ""))
    cone = ctx._qp[N].cone
    info: dict[str, Any] = {
        "a": best.a, "N": N, "weight": ctx.objective.weight, "evaluation": ctx.objective.evaluation,
        "objective": best.objective, "reference_method": ctx.ref.method, "reference_J2": ctx.ref.J2,
        "Kp": None if ctx.ref.Kp is None else ctx.ref.Kp.tolist(),
        "a_search": sorted((float(p.a), float(p.J2)) for p in pts), "margin": margin, "solver": best.solve.solver,
        "lmi_certificate": _design_certificate(cone, best.P, best.a, best.scale, best.Cc, best.solve.solver,
                                               best.solve.status),
    }
    info.update(_coefficients_info(best.Cc, plant.m))
    history = [float(h) for h in np.minimum.accumulate([p.J2 for p in pts]) if np.isfinite(h)]
    return make_result(method, plant, ritz_controller(best.a, best.Cc), ctx.ref.Kp, family="convex",
                       history=history, started=t0, info=info, certify=opt["certify"],
                       message=f"SPR approximation of the {ctx.ref.method} controller, N = {N}, a = {best.a:.6g}")


def _coefficients_info(Cc: np.ndarray, m: int) -> dict[str, Any]:
    if m == 1:
        return {"h": Cc.ravel().tolist()}
    N = Cc.shape[1] // m
    return {"H": [Cc[:, n * m:(n + 1) * m].tolist() for n in range(N)]}


# ---------------------------------------------------------------------------
# sequential convex programming on the true J2
# ---------------------------------------------------------------------------
def _kp_basis(m: int) -> list[np.ndarray]:
    """Frobenius-orthonormal basis of the symmetric m x m matrices."""
    out = []
    for i in range(m):
        E = np.zeros((m, m))
        E[i, i] = 1.0
        out.append(E)
    for i in range(m):
        for j in range(i + 1, m):
            E = np.zeros((m, m))
            E[i, j] = E[j, i] = 1.0 / math.sqrt(2.0)
            out.append(E)
    return out


@dataclass
class _Layout:
    """The scaled design vector ``x = [vec(Cc) / (a s_g), log a, Kp coordinates / s_k]``."""

    N: int
    m: int
    has_kp: bool
    free_pole: bool
    s_g: float
    s_k: float
    a_fixed: float = 1.0
    basis: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self.basis = _kp_basis(self.m) if self.has_kp else []
        self.k = self.N * self.m * self.m
        self.dim = self.k + int(self.free_pole) + len(self.basis)

    def unpack(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray | None]:
        a = float(math.exp(x[self.k])) if self.free_pole else self.a_fixed
        Ct = x[:self.k].reshape(self.m, self.N * self.m, order="F")
        Kp = None
        if self.has_kp:
            kk = x[self.k + int(self.free_pole):]
            Kp = self.s_k * sum(c * E for c, E in zip(kk, self.basis))
        return a, (a * self.s_g) * Ct, Kp

    def pack(self, a: float, Cc: np.ndarray, Kp: np.ndarray | None) -> np.ndarray:
        a = a if self.free_pole else self.a_fixed
        parts = [np.atleast_2d(Cc).reshape(-1, order="F") / (a * self.s_g)]
        if self.free_pole:
            parts.append([math.log(a)])
        if self.has_kp:
            K = as_kp(Kp, self.m)
            parts.append([float(np.sum(E * K)) / self.s_k for E in self.basis])
        return np.concatenate([np.asarray(p, dtype=float) for p in parts])

    def copy(self) -> "_Layout":
        return _Layout(self.N, self.m, self.has_kp, self.free_pole, self.s_g, self.s_k, self.a_fixed)

    def rescale(self, x: np.ndarray, P: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        """Re-express ``x`` (and its certificate ``P``) with unit RMS coefficients and ``Kp``.

        The design cone is invariant under scaling, so this changes nothing
        but the conditioning of the next subproblem (the trust region
        becomes relative).
        """
        a, Cc, Kp = self.unpack(x)
        x = x.copy()
        c = self.s_g / max(float(np.linalg.norm(Cc)) / (a * math.sqrt(self.k)), 1e-300)
        self.s_g /= c
        x[:self.k] *= c
        if P is not None:
            P = c * P
        if self.has_kp:
            ck = self.s_k / max(float(np.linalg.norm(Kp)) / math.sqrt(self.m), 1e-300)
            self.s_k /= ck
            x[self.dim - len(self.basis):] *= ck
        return x, P

    def grown(self, x: np.ndarray) -> tuple["_Layout", np.ndarray]:
        """The next order's layout and ``x`` with ``H_{N+1} = 0`` (the same controller)."""
        lay = _Layout(self.N + 1, self.m, self.has_kp, self.free_pole, self.s_g, self.s_k, self.a_fixed)
        return lay, np.concatenate([x[:self.k], np.zeros(self.m * self.m), x[self.k:]])


class _Step:
    """The convex subproblem of one order, compiled once (DPP) and re-solved at every iteration.

    ``min g'(x - xc) + 0.5 ||L (x - xc)||^2`` subject to
    ``||x - xc||_2 <= Delta``, ``C in D_N`` (:class:`RitzSPRSet`),
    ``Kp >= margin I`` and the pole bounds.
    """

    def __init__(self, lay: _Layout, margin: float, solvers: tuple[str, ...], loga_bounds: tuple[float, float],
                 kp_max: float | None = None):
        import cvxpy as cp

        self.lay = lay
        self.kp_max = kp_max
        self.kmax = None
        self.cone = RitzSPRSet(lay.N, lay.m, margin)
        self.P = cp.Variable((self.cone.size, self.cone.size), symmetric=True)
        parts = [cp.vec(self.cone.coefficients(self.P), order="F")]
        cons = self.cone.constraints(self.P)
        if lay.free_pole:
            self.la = cp.Variable(1)
            parts.append(self.la)
            cons += [self.la >= loga_bounds[0], self.la <= loga_bounds[1]]
        if lay.has_kp:
            self.K = cp.Variable((lay.m, lay.m), symmetric=True)
            parts.append(cp.hstack([cp.sum(cp.multiply(E, self.K)) for E in lay.basis]))
            cons.append(self.K >> margin * np.eye(lay.m))
            if kp_max is not None:       # Kp <= kp_max I, in the current scaled units (a parameter)
                self.kmax = cp.Parameter(nonneg=True)
                cons.append(self.K << self.kmax * np.eye(lay.m))
        x = cp.hstack(parts) if len(parts) > 1 else parts[0]
        d = lay.dim
        self.g = cp.Parameter(d)
        self.L = cp.Parameter((d, d))
        self.Lxc = cp.Parameter(d)
        self.xc = cp.Parameter(d)
        self.delta = cp.Parameter(nonneg=True)
        cons.append(cp.norm(x - self.xc, 2) <= self.delta)
        self.x = x
        self.problem = cp.Problem(cp.Minimize(self.g @ x + 0.5 * cp.sum_squares(self.L @ x - self.Lxc)), cons)
        self.solvers = solvers
        self.last_P: np.ndarray | None = None
        self.last: _SolveResult = _SolveResult(False, "not solved", "")
        self.stats = {"solves": 0, "fallback": 0, "failed": 0}

    def solve(self, xc: np.ndarray, g: np.ndarray, L: np.ndarray, delta: float, s_k: float = 1.0
              ) -> tuple[np.ndarray | None, _SolveResult]:
        if self.kmax is not None:
            self.kmax.value = self.kp_max / s_k
        self.xc.value = xc
        self.g.value = g
        self.L.value = L
        self.Lxc.value = L @ xc
        self.delta.value = float(delta)
        res = _solve(self.problem, self.solvers)
        self.stats["solves"] += 1
        if res.ok and res.solver != self.solvers[0]:
            self.stats["fallback"] += 1
        if not res.ok or self.P.value is None:
            self.stats["failed"] += 1
            return None, res
        Pv = 0.5 * (self.P.value + self.P.value.T)
        if not self.cone.check(Pv).ok:
            self.stats["failed"] += 1
            return None, _SolveResult(False, f"{res.status} (failed the eigvalsh re-check)", res.solver)
        xv = np.array(self.x.value, dtype=float).ravel()
        # the coefficients are defined by P, so P_certificate Bc = Cc' holds to rounding
        xv[:self.lay.k] = self.cone.coefficients(Pv).reshape(-1, order="F")
        if self.lay.has_kp:
            Kv = 0.5 * (self.K.value + self.K.value.T)
            if not np.linalg.eigvalsh(Kv)[0] > 0.5 * self.cone.margin:
                return None, _SolveResult(False, f"{res.status} (Kp failed the eigvalsh re-check)", res.solver)
            xv[self.lay.dim - len(self.lay.basis):] = [float(np.sum(E * Kv)) for E in self.lay.basis]
        self.last_P, self.last = Pv, res
        return xv, res

    def project(self, x: np.ndarray, s_k: float = 1.0) -> tuple[np.ndarray | None, _SolveResult]:
        """The nearest feasible point to ``x`` (Euclidean, scaled coordinates)."""
        d = self.lay.dim
        return self.solve(x, np.zeros(d), np.eye(d), 1e6, s_k)

    def criticality(self, x: np.ndarray, g: np.ndarray, s_k: float = 1.0) -> float:
        """``max -g'd`` over feasible ``x + d`` with ``||d|| <= 1``: zero exactly at a KKT point."""
        saved = (self.last_P, self.last)
        xv, _ = self.solve(x, g, np.zeros((self.lay.dim, self.lay.dim)), 1.0, s_k)
        self.last_P, self.last = saved
        if xv is None:
            return math.nan
        return max(0.0, float(-g @ (xv - x)))


class _Objective:
    """``f = J2^2`` and its exact gradient in the scaled coordinates of a layout."""

    def __init__(self, plant: GeneralizedPlant, lay: _Layout):
        self.plant, self.lay = plant, lay

    def value(self, x: np.ndarray) -> float:
        a, Cc, Kp = self.lay.unpack(x)
        try:
            J2 = h2_norm(self.plant, ritz_controller(a, Cc), Kp)
        except ValueError:          # Kp not SPD at a probe
            return math.inf
        return J2 * J2

    def grad(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        lay = self.lay
        a, Cc, Kp = lay.unpack(x)
        try:
            Ac, Bc, Cc = ritz_controller(a, Cc)
            J2, gr = h2_norm_and_gradient(self.plant, (Ac, Bc, Cc), Kp)
        except ValueError:
            return math.inf, np.full(lay.dim, np.nan)
        if not np.isfinite(J2):
            return math.inf, np.full(lay.dim, np.nan)
        out = [(a * lay.s_g) * gr.Cc.reshape(-1, order="F")]
        if lay.free_pole:   # d/d log a at fixed scaled coefficients: Ac and Cc are both proportional to a
            out.append([float(np.sum(gr.Ac * Ac) + np.sum(gr.Cc * Cc))])
        if lay.has_kp:
            out.append([lay.s_k * float(np.sum(gr.Kp * E)) for E in lay.basis])
        return J2 * J2, np.concatenate([np.asarray(o, dtype=float) for o in out])

    def hessian(self, x: np.ndarray, step: float = 1e-5) -> np.ndarray | None:
        """Central differences of the exact gradient (None if a probe destabilises the loop).

        The coordinates are scaled to order one, so one absolute step suits
        all of them; the result is symmetrised. (Central differences matter:
        on the manipulators ``J2`` is ill-conditioned along ``Kp`` and forward
        differences gave markedly worse designs.)
        """
        d = x.size
        H = np.empty((d, d))
        for j in range(d):
            e = np.zeros(d)
            e[j] = step
            fp, gp = self.grad(x + e)
            fm, gm = self.grad(x - e)
            if not (np.isfinite(fp) and np.isfinite(fm)):
                return None
            H[:, j] = (gp - gm) / (2 * step)
        return 0.5 * (H + H.T)


@dataclass
class _LevelResult:
    x: np.ndarray
    f: float
    history: list
    iterations: int
    kkt: float
    message: str
    P: np.ndarray | None
    solve: _SolveResult
    lay: _Layout
    seconds: float
    start: str = ""


def _model_factor(H: np.ndarray | None, d: int) -> np.ndarray:
    """``L`` with ``L'L`` the proximal metric: the Hessian floored to be positive definite, or ``I``."""
    if H is None:
        return np.eye(d)
    lam, V = np.linalg.eigh(H)
    floor = 1e-8 * max(float(np.abs(lam).max(initial=0.0)), 1e-12)
    return np.sqrt(np.maximum(lam, floor))[:, None] * V.T


def _escape(obj: _Objective, step: _Step, x: np.ndarray, f: float, kkt_tol: float
            ) -> tuple[np.ndarray, np.ndarray | None, float] | None:
    """A step along the most negative curvature of ``J2^2`` from a first-order stationary point.

    The order-``n + 1`` start ``H_{n+1} = 0`` is such a point whenever the
    SPR constraint is inactive (``phi_{n+1}`` is a combination of
    ``phi_1..phi_n`` and ``d phi_n / da``, so the gradient in ``H_{n+1}``
    vanishes with the others), and a first-order method stays there. If the
    Hessian has a negative eigenvalue, ``x +- t v`` (``v`` its unit
    eigenvector, ``t = 1, 0.3, 0.1, 0.03``) is projected on the design set and
    the first point with a lower true ``J2`` is returned (with its ``P`` and
    ``f``); None if there is none.
    """
    H = obj.hessian(x)
    if H is None:
        return None
    lam, V = np.linalg.eigh(H / f)
    if not lam[0] < -max(kkt_tol, 1e-8 * float(np.abs(lam).max())):
        return None
    v = V[:, 0]
    for t in (1.0, 0.3, 0.1, 0.03):
        for sgn in (1.0, -1.0):
            xp, _ = step.project(x + sgn * t * v, obj.lay.s_k)
            if xp is None:
                continue
            fp = obj.value(xp)
            if fp < f * (1.0 - 1e-10):
                return xp, step.last_P, fp
    return None


def _run_level(obj: _Objective, step: _Step, x0: np.ndarray, P0: np.ndarray | None, *, max_iter: int,
               kkt_tol: float, model: str, delta0: float = 0.2, max_escapes: int = 3) -> _LevelResult:
    """Trust-region SCP from the feasible point ``x0`` (certified by ``P0``).

    At a first-order stationary point the run tries up to ``max_escapes``
    negative-curvature steps (:func:`_escape`, ``model="hessian"`` only)
    before it stops.
    """
    t0 = time.perf_counter()
    x = x0.copy()
    f, g = obj.grad(x)
    history = [math.sqrt(f)]
    delta, kkt, message, it = delta0, math.nan, "maximum number of iterations", 0
    P, last = P0, step.last
    failures, escapes = 0, 0
    while it < max_iter:
        it += 1
        x, P = obj.lay.rescale(x, P)
        f, g = obj.grad(x)
        gs = g / f
        H = obj.hessian(x) if model == "hessian" else None
        L = _model_factor(None if H is None else H / f, x.size)
        xn, res = step.solve(x, gs, L, delta, obj.lay.s_k)
        stationary = False
        if xn is None:
            failures += 1
            delta *= 0.25
            if failures >= 3 or delta < 1e-10:
                message = f"the convex subproblem failed ({res.solver}: {res.status})"
                break
            continue
        failures = 0
        d = xn - x
        pred = -float(gs @ d + 0.5 * np.sum((L @ d) ** 2))
        nd = float(np.linalg.norm(d))
        if pred <= 1e-15 or nd <= 1e-13:
            kkt = step.criticality(x, gs, obj.lay.s_k)
            message = ("KKT point: criticality below kkt_tol" if kkt <= kkt_tol else
                       f"no further decrease of the model (criticality {kkt:.3g})")
            stationary = True
        else:
            fn = obj.value(xn)
            actual = (f - fn) / f if np.isfinite(fn) else -math.inf
            rho = actual / pred
            if actual > 0 and rho >= 1e-4:          # accept only a true decrease of J2
                x, P, last = xn, step.last_P, res
                f, g = obj.grad(x)
                history.append(math.sqrt(f))
                if rho > 0.75 and nd > 0.8 * delta:
                    delta = min(2.0 * delta, 10.0)
                elif rho < 0.25:
                    delta = 0.5 * nd
                if actual < kkt_tol:
                    kkt = step.criticality(x, g / f, obj.lay.s_k)
                    if kkt <= kkt_tol:
                        message = "KKT point: criticality below kkt_tol"
                        stationary = True
            else:                                     # backtrack: shrink the trust region
                delta = 0.25 * nd
                if delta < 1e-10:
                    kkt = step.criticality(x, g / f, obj.lay.s_k)
                    message = ("KKT point: criticality below kkt_tol" if kkt <= kkt_tol else
                               f"trust region collapsed (criticality {kkt:.3g})")
                    stationary = True
        if stationary:
            esc = _escape(obj, step, x, f, kkt_tol) if model == "hessian" and escapes < max_escapes else None
            if esc is None:
                break
            x, P, f = esc
            last = step.last
            f, g = obj.grad(x)
            history.append(math.sqrt(f))
            escapes += 1
            delta, message = delta0, "maximum number of iterations"
    if message == "maximum number of iterations":
        kkt = step.criticality(x, g / f, obj.lay.s_k)
        if kkt <= kkt_tol:
            message = "KKT point: criticality below kkt_tol (at the iteration limit)"
    if escapes:
        message += f" (after {escapes} negative-curvature escape{'s' if escapes > 1 else ''})"
    return _LevelResult(x, f, history, it, kkt, message, P, last, obj.lay, time.perf_counter() - t0)


def _seed_points(plant: GeneralizedPlant, a_grid: np.ndarray, n_seeds: int, fixed_a: float | None,
                 kp_max: float | None = None) -> list[tuple[float, float, float | None, float]]:
    """The best ``(a, gain, kappa, J2)`` of ``G = gain a I / (s + a)`` with ``Kp = kappa I`` on a coarse grid.

    One row per pole (its best gain and ``kappa``), sorted by ``J2``.
    """
    m = plant.m
    gains = np.geomspace(1e-3, 1e3, 10)
    kappas: Any = [None]
    if plant.Cp is not None:
        kappas = np.geomspace(1e-2, 1e4, 10)
        if kp_max is not None:
            kappas = np.append(kappas[kappas < kp_max], 0.5 * kp_max)
    rows = []
    for a in ([fixed_a] if fixed_a is not None else list(a_grid)):
        best = (math.inf, 0.0, None)
        Ac, Bc = ritz_realization(a, 1, m)
        for gn in gains:
            for kp in kappas:
                J2 = h2_norm(plant, (Ac, Bc, (a * gn) * np.eye(m)), None if kp is None else kp * np.eye(m))
                if J2 < best[0]:
                    best = (J2, float(gn), None if kp is None else float(kp))
        if np.isfinite(best[0]):
            rows.append((float(a), best[1], best[2], best[0]))
    rows.sort(key=lambda r: r[3])
    return rows[:n_seeds]


def _as_start(s: Any, m: int, has_kp: bool, N_max: int) -> tuple[float, np.ndarray, np.ndarray | None]:
    if not isinstance(s, Mapping) or "a" not in s or not ({"h", "H", "Cc"} & set(s)):
        raise ValueError("start must be a mapping with 'a' and one of 'h', 'H' or 'Cc' (and 'Kp' if the plant has Cp)")
    a0 = _check_positive(s["a"], "start['a']")
    if "H" in s:
        Cc0 = np.hstack([np.atleast_2d(np.asarray(H, dtype=float)) for H in s["H"]])
    else:
        Cc0 = np.atleast_2d(np.asarray(s["h"] if "h" in s else s["Cc"], dtype=float))
    if Cc0.shape[0] != m or Cc0.shape[1] % m or not np.all(np.isfinite(Cc0)):
        raise ValueError(f"start coefficients must form a finite {m} x (n {m}) matrix, found shape {Cc0.shape}")
    if Cc0.shape[1] // m > N_max:
        raise ValueError(f"start has order {Cc0.shape[1] // m}, above N = {N_max}")
    if has_kp and s.get("Kp") is None:
        raise ValueError("the plant has Cp, so start needs 'Kp'")
    return a0, Cc0, (as_kp(s["Kp"], m) if has_kp else None)


_SCP_OPTIONS: dict[str, Any] = {
    "a": None, "a_grid": None, "start": None, "n_seeds": None, "approx_starts": True, "max_iter": None,
    "kp_max": None, "escape": 0.05, "explore_tol": 1e-3,
    "kkt_tol": None, "model": "hessian", "margin": DEFAULT_MARGIN, "solver": "CLARABEL", "fallback": "SCS",
    "certify": True,
}


def design_convex_ritz_scp(plant: GeneralizedPlant, *, N: int | None = None, quick: bool = False,
                           seed: int = 0, **options: Any) -> DesignResult:
    """Method ``convex-ritz-scp``: sequential convex programming on the true ``J2``, SPR at every iterate.

    The design vector ``x`` holds the scaled coefficients ``H_1..H_n``,
    ``log a`` and the coordinates of ``Kp`` (when the plant has ``Cp``).
    Each step solves the convex program::

        minimise    g'd + 0.5 d'B d
        subject to  ||d||_2 <= Delta,   x + d:  C in the SPR set D_n (KYP LMI, RitzSPRSet),
                    margin I <= Kp (<= kp_max I) (LMIs),   a_min <= a <= a_max

    with ``g`` the exact gradient of ``J2^2`` (adjoint Lyapunov equations,
    :func:`lmispr.h2_norm_and_gradient`) and ``B`` the proximal metric: the
    central-difference Hessian of the exact gradient with its eigenvalues
    floored to a small positive value (``model="hessian"``, the default) or
    the identity (``model="proximal"``). The ``Kp`` margin is relative, in the
    scaled units (``Kp >= margin s_k I`` with ``s_k`` the current RMS gain).
    A step is accepted only if the true
    ``J2`` decreases (actual over predicted decrease above 1e-4); otherwise
    the trust region shrinks (backtracking). The iteration stops at a KKT
    point, when the criticality measure
    ``max {-g'd : x + d feasible, ||d|| <= 1} / J2^2`` falls below
    ``kkt_tol``. The coordinates are rescaled at every iteration (unit RMS
    coefficients and ``Kp``; the design set is a cone), so the trust region
    is relative. Every iterate is SPR by construction and ``J2`` decreases
    monotonically.

    The order is swept ``n = 1 .. N`` (the paper's design-space expansion):
    order ``n + 1`` starts from the order-``n`` result with ``H_{n+1} = 0``,
    which is feasible exactly (the margin of :class:`RitzSPRSet` is
    inherited), so ``J2`` never increases along the sweep. That start is
    often a stationary point of the larger problem (``phi_{n+1}`` lies in the
    span of ``phi_1..phi_n`` and ``d phi_n / da``), so at a stationary point
    the run first tries a step along the most negative curvature of the
    Hessian, and an order that gains less than ``explore_tol`` is also started
    from ``H_{n+1} = +-escape max|H| I``. Order 1 starts
    from the best points of a coarse grid over the pole (:func:`pole_grid`,
    which holds the paper's Table 2 and 4 poles), the gain and ``Kp``; the
    pole then moves with the linearisation. When ``approx_starts`` is set,
    each order is also started from the ``convex-ritz-approx`` solution of
    that order (projected on the design set) when it is better than the
    warm start, and the better of the two runs is kept: this lets the pole
    jump between basins of ``J2`` while the sweep stays monotone.

    Parameters
    ----------
    plant : GeneralizedPlant
        A plant with as many measurements as controls; ``Kp`` is designed
        too when it has ``Cp``.
    N : int, optional
        ``N_max``, the largest order of the sweep (default 8; 3 when ``quick``).
    quick : bool
        ``N_max = 3``, one seed, eight candidate poles and looser tolerances,
        for CI.
    seed : int
        Unused (the method is deterministic); accepted for the study.
    **options
        ``a`` : float, optional
            Fix the pole (it is then no design variable).
        ``a_grid`` : array_like, optional
            The pole grid of the order-1 seeding (default :func:`pole_grid`).
        ``start`` : mapping, optional
            Start from ``{"a": a, "h" or "H": coefficients, "Kp": Kp}`` (for
            example another Ritz design) instead of the grid; the sweep then
            begins at the start's order.
        ``n_seeds`` : int
            Order-1 grid seeds refined by SCP (default 3; 1 when ``quick``).
        ``approx_starts`` : bool
            Also start each order from the SPR approximation of the H2
            optimum (default True; skipped where that method does not apply).
        ``kp_max`` : float, optional
            Bound the prewrap gain by the LMI ``Kp <= kp_max I`` (default: no bound).
        ``escape``, ``explore_tol`` : float
            When an order lowers ``J2`` by less than ``explore_tol`` (default
            1e-3, relative), it is also started from
            ``H_{n+1} = +-escape max|H| I`` (default 0.05; 0 disables).
        ``max_iter`` : int
            SCP iterations per run (default 60; 25 when ``quick``).
        ``kkt_tol`` : float
            Criticality tolerance (default 1e-6; 1e-4 when ``quick``).
        ``model`` : {"hessian", "proximal"}
            The proximal metric ``B``.
        ``margin`` : float
            The SPR margin of :class:`RitzSPRSet` and of ``Kp`` (default 1e-5).
        ``solver``, ``fallback`` : str
            cvxpy solvers (default "CLARABEL" then "SCS"); an inaccurate or
            failed status is never accepted.
        ``certify`` : bool
            Certify the result with ``certify_spr`` (default True).

    Returns
    -------
    DesignResult
        The best order of the sweep. ``info["evolution"]`` lists, for each
        order, ``{"n", "J2", "Kp", "a", "h" or "H", "iterations", "kkt",
        "message", "start", "seconds"}``; ``info["lmi_certificate"]``
        re-checks the design-LMI ``P`` of the last iterate; ``history`` holds
        the ``J2`` of the accepted iterates along the sweep, non-increasing
        (the iterates of an escape start join once they are below the
        previous order's ``J2``).

    Raises
    ------
    NotApplicable
        If the plant is not square or no seed stabilises it.

    Examples
    --------
    >>> import lmispr
    >>> r = design_convex_ritz_scp(lmispr.plants.pinned_beam(example=1), N=2, quick=True, certify=False)
    >>> [e["n"] for e in r.info["evolution"]], bool(r.J2 < 2.5)
    ([1, 2], True)
    """
    t0 = time.perf_counter()
    del seed
    method = "convex-ritz-scp"
    plant = require_square_plant(plant, method)
    opt = _check_options(options, _SCP_OPTIONS, method)
    N_max = _check_order(3 if quick else 8) if N is None else _check_order(N)
    margin = _check_positive(opt["margin"], "margin")
    solvers = _check_solvers(opt["solver"], opt["fallback"])
    if opt["model"] not in ("hessian", "proximal"):
        raise ValueError(f"model must be 'hessian' or 'proximal', found {opt['model']!r}")
    n_seeds = opt["n_seeds"] if opt["n_seeds"] is not None else (1 if quick else 3)
    max_iter = opt["max_iter"] if opt["max_iter"] is not None else (25 if quick else 60)
    for name, v in (("n_seeds", n_seeds), ("max_iter", max_iter)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{name} must be a positive integer, found {v!r}")
    kkt_tol = _check_positive(opt["kkt_tol"] if opt["kkt_tol"] is not None else (1e-4 if quick else 1e-6),
                              "kkt_tol")
    escape = 0.0 if not opt["escape"] else _check_positive(opt["escape"], "escape")
    explore_tol = _check_positive(opt["explore_tol"], "explore_tol")
    m, has_kp = plant.m, plant.Cp is not None
    fixed_a = None if opt["a"] is None else _check_positive(opt["a"], "a")
    kp_max = None if opt["kp_max"] is None else _check_positive(opt["kp_max"], "kp_max")
    if kp_max is not None and not has_kp:
        raise ValueError(f"kp_max was given but plant {plant.name!r} has no Cp")
    lo, hi = _pole_bounds(plant)
    loga_bounds = (math.log(min(lo, 0.5 * min(PAPER_POLES))), math.log(max(hi, 2.0 * max(PAPER_POLES))))
    grid = _default_pole_grid(plant, quick) if opt["a_grid"] is None else _check_grid(opt["a_grid"])

    # ---- order-n0 starting points: a given start, or the best poles of the grid
    if opt["start"] is not None:
        starts = [_as_start(opt["start"], m, has_kp, N_max) + ("given start",)]
    else:
        seeds = _seed_points(plant, grid, n_seeds, fixed_a, kp_max)
        if not seeds:
            raise NotApplicable(f"no first-order SPR Ritz controller on the seed grid stabilises {plant.name!r}")
        starts = [(a0, (a0 * gn) * np.eye(m), None if kp is None else kp * np.eye(m), f"grid seed a = {a0:.4g}")
                  for a0, gn, kp, _ in seeds]
    a0, Cc0, Kp0, _ = starts[0]
    s_g = max(float(np.linalg.norm(Cc0[:, :m])) / (a0 * math.sqrt(m)), 1e-12)     # scales fixed for the run
    s_k = max(float(np.linalg.norm(Kp0)) / math.sqrt(m), 1e-12) if has_kp else 1.0
    n0 = Cc0.shape[1] // m

    approx = None
    if opt["approx_starts"]:
        try:
            approx = _approx_context(plant, dict(_APPROX_OPTIONS), margin, solvers)
        except (NotApplicable, ValueError, ImportError):
            approx = None

    def layout(n: int) -> _Layout:
        return _Layout(n, m, has_kp, fixed_a is None, s_g, s_k, fixed_a or 1.0)

    steps: dict[int, _Step] = {}

    def step_of(n: int) -> _Step:
        if n not in steps:
            steps[n] = _Step(layout(n), margin, solvers, loga_bounds, kp_max)
        return steps[n]

    def run(x: np.ndarray, lay: _Layout, label: str, P: np.ndarray | None = None, below: float = math.inf
            ) -> _LevelResult | None:
        st = step_of(lay.N)
        if P is None:                      # not known to be feasible: project on the design set first
            x, _ = st.project(x, lay.s_k)
            if x is None:
                return None
            P = st.last_P
        obj = _Objective(plant, lay.copy())
        if not obj.value(x) < below:       # unstable, or not an improvement on the run it competes with
            return None
        st.last_P = P
        lr = _run_level(obj, st, x, P, max_iter=max_iter, kkt_tol=kkt_tol, model=opt["model"])
        lr.start = label
        return lr

    approx_state = {"misses": 0}

    def approx_start(n: int) -> tuple[np.ndarray, str] | None:
        # A start only has to land in a good basin of the pole (SCP then moves the pole), so the
        # golden section stops at 1e-2 in log a; the starts stop after two orders in a row where
        # they did not improve on the warm start.
        if approx is None or approx_state["misses"] >= 2:
            return None
        best, _ = approx.search(n, grid, 1e-2, fixed_a)
        if best is None:
            approx_state["misses"] += 1
            return None
        K = Kp0 if approx.ref.Kp is None and has_kp else approx.ref.Kp
        return layout(n).pack(best.a, best.Cc, K), f"SPR approximation (a = {best.a:.4g}, J2 = {best.J2:.6g})"

    def note_approx(won: bool) -> None:
        approx_state["misses"] = 0 if won else approx_state["misses"] + 1

    def better(a: _LevelResult | None, b: _LevelResult | None) -> _LevelResult | None:
        # b must win by more than rounding, so that ties (the same local minimum reached from two
        # starts) are broken the same way on every machine
        if a is None:
            return b
        if b is None:
            return a
        return b if b.f < a.f * (1.0 - 1e-9) else a

    levels: list[_LevelResult] = []
    seeds_info: list[dict[str, Any]] = []
    for a_s, Cc_s, Kp_s, label in starts:
        lay = layout(n0)
        x = lay.pack(a_s, Cc_s, Kp_s)
        # a grid seed C = c I (scaled) lies in D_1: it is B'P + margin trace(P) C0 with P = c / (1 + m margin) I
        c = float(x[0])
        P = (c / (1.0 + m * margin)) * np.eye(m) if (n0 == 1 and c > 0 and np.allclose(
            x[:lay.k], c * np.eye(m).ravel(), rtol=0, atol=1e-14 * c)) else None
        lr = run(x, lay, label, P)
        seeds_info.append({"start": label, "J2_start": float(h2_norm(plant, ritz_controller(a_s, Cc_s), Kp_s)),
                           "J2": None if lr is None else math.sqrt(lr.f)})
        best_n0 = better(levels[0] if levels else None, lr)
        levels = [best_n0] if best_n0 is not None else []
    if not levels:
        raise NotApplicable(f"no start gives a feasible, stabilising SPR Ritz controller on {plant.name!r}")
    n = n0
    while True:
        if opt["start"] is None:
            alt = approx_start(n) if n == n0 else None
            if alt is not None:
                lr = run(alt[0], layout(n), alt[1], below=levels[-1].f)
                seeds_info.append({"start": alt[1], "J2": None if lr is None else math.sqrt(lr.f)})
                note_approx(lr is not None and lr.f < levels[-1].f)
                levels[-1] = better(levels[-1], lr)
        if n >= N_max:
            break
        prev = levels[-1]
        lay, x_next = prev.lay.grown(prev.x)
        P_next = None if prev.P is None else np.block([[prev.P, np.zeros((prev.P.shape[0], m))],
                                                       [np.zeros((m, prev.P.shape[0] + m))]])
        lr = run(x_next, lay, f"order {n} with H_{n + 1} = 0", P_next)
        alt = approx_start(n + 1) if opt["start"] is None else None
        if alt is not None:
            lr2 = run(alt[0], layout(n + 1), alt[1], below=prev.f)
            seeds_info.append({"start": alt[1], "J2": None if lr2 is None else math.sqrt(lr2.f)})
            note_approx(lr2 is not None and (lr is None or lr2.f < lr.f))
            lr = better(lr, lr2)
        if escape and (lr is None or lr.f > prev.f * (1.0 - explore_tol)):
            # the order did not pay: H_{n+1} = 0 is often a stationary point of the larger problem, so
            # also start from H_{n+1} = +-escape max|H| I (projected), as the paper route does
            k = prev.lay.k
            for sgn in (1.0, -1.0):
                xe = x_next.copy()
                xe[k:k + m * m] = sgn * escape * float(np.max(np.abs(prev.x[:k]))) * np.eye(m).ravel()
                lab = f"order {n} with H_{n + 1} = {sgn * escape:+g} max|H| I"
                lr3 = run(xe, lay.copy(), lab, below=prev.f * (1.0 + 10 * escape))
                seeds_info.append({"start": lab, "J2": None if lr3 is None else math.sqrt(lr3.f)})
                if lr3 is not None and lr3.f < prev.f:
                    lr = better(lr, lr3)
        if lr is None:
            break
        levels.append(lr)
        n += 1

    history: list[float] = []
    evolution: list[dict[str, Any]] = []
    for lr in levels:
        # an escape start may begin above the previous order's J2: its iterates join once below it
        history.extend(h for h in lr.history if not history or h <= history[-1])
        a_l, Cc_l, Kp_l = lr.lay.unpack(lr.x)
        entry = {"n": lr.lay.N, "J2": math.sqrt(lr.f),
                 "Kp": None if Kp_l is None else (float(Kp_l[0, 0]) if m == 1 else Kp_l.tolist()), "a": a_l,
                 "iterations": lr.iterations, "kkt": lr.kkt, "message": lr.message, "start": lr.start,
                 "seconds": lr.seconds}
        entry.update(_coefficients_info(Cc_l, m))
        evolution.append(entry)
    best = min(levels, key=lambda r: r.f)
    last = levels[-1]
    a_b, Cc_b, Kp_b = best.lay.unpack(best.x)
    a_last, Cc_last, _ = last.lay.unpack(last.x)
    cert = (None if last.P is None else
            _design_certificate(step_of(last.lay.N).cone, last.P, a_last, last.lay.s_g, Cc_last, last.solve.solver,
                                last.solve.status))
    info: dict[str, Any] = {
        "evolution": evolution, "lmi_certificate": cert, "N_max": N_max, "best_n": best.lay.N, "a": a_b,
        "Kp": None if Kp_b is None else Kp_b.tolist(), "kkt": best.kkt, "margin": margin, "model": opt["model"],
        "pole": "fixed" if fixed_a is not None else "in the linearisation (log a)", "starts": seeds_info,
        "scales": {"gain": s_g, "Kp": s_k}, "solver": best.solve.solver,
        "subproblems": {k: sum(st.stats[k] for st in steps.values()) for k in ("solves", "fallback", "failed")},
        "approx_starts": approx is not None,
    }
    info.update(_coefficients_info(Cc_b, m))
    return make_result(method, plant, ritz_controller(a_b, Cc_b), Kp_b, family="convex", history=history,
                       started=t0, info=info, certify=opt["certify"],
                       message=f"order {best.lay.N} of the sweep 1..{N_max}: {best.message}")
