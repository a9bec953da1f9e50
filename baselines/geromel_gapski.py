"""Observer-based positive-real H2 synthesis by convex optimisation (method ``geromel-gapski``).

After Geromel and Gapski, "Synthesis of positive real H2 controllers", IEEE
Trans. Automat. Control 42 (1997), with the strictness margin that makes the
controller strictly positive real (SPR) rather than only positive real, as in
the later dilated-LMI work of Forbes (Int. J. Control 92, 2019).

Derivation
----------
The controller is the observer ``xc' = (A - B2 K - L C2) xc + L y``,
``u = -K xc``, that is ``G = (Ac, Bc, Cc) = (A - B2 K - L C2, L, K)``. It is
SPR when some ``P > 0`` gives ``P Ac + Ac' P < 0`` and ``P L = K'`` (KYP
lemma). With the estimation error ``e = x - xc`` the closed loop is block
triangular in ``(xc, e)``::

    xc' = (A - B2 K) xc + L C2 e + L D21 w
    e'  = (A - L C2) e + (B1 - L D21) w
    z   = (C1 - D12 K) xc + C1 e

**Controllability form** (``L`` fixed, ``K`` designed). A block-diagonal
Gramian bound ``blkdiag(S, Z)`` in ``(xc, e)`` -- that is
``[[S + Z, S], [S, S]]`` in ``(x, xc)``, the structure of Geromel and Gapski
-- satisfies the closed-loop Lyapunov inequality when::

    [[(A - B2 K) S + S (A - B2 K)' + L V L',  L C2 Z - L V L'],
     [Z C2' L' - L V L',  (A - L C2) Z + Z (A - L C2)' + Be Be']] <= 0,

with ``V = D21 D21'`` and ``Be = B1 - L D21`` (using ``D21 B1' = 0``), and
then ``J2^2 <= tr(C1 S C1') + tr(C1 Z C1') - 2 tr(D12'C1 S K') + tr(R K S K')``,
``R = D12'D12``. (``D12'C1 = 0`` on the plants themselves; the prewrapped
plant of a manipulator has ``D12'C1 = -R Kp Cp`` because ``z`` penalises the
total actuator command, and the Kalman/LQR gains carry the Riccati cross
term.) The choice ``P = S^-1``, i.e. ``K = L' S^-1``, makes everything linear
in ``S``: ``K S = L'`` (so the cross term is the constant
``-2 tr(D12'C1 L)``), ``R K S K' = R L' S^-1 L`` (a Schur complement), and
the SPR inequality becomes, after congruence with ``S``,
``(A - L C2) S + S (A - L C2)' - B2 L' - L B2' < 0``. When ``L`` is the
Kalman gain, ``L C2 Y = L V L'`` with ``Y`` the filter Riccati solution, so
``Z = Y`` is optimal and the coupling block vanishes: this is the classical
structure ``G = [[S + Y, S], [S, S]]``. For any other stabilising ``L`` (the
iterations of :mod:`baselines.shimomura_pullen`) ``Z`` stays a variable.

**Observability form** (the dual: ``K`` fixed, ``L`` designed). A
block-diagonal observability bound ``blkdiag(U, T)`` in ``(x, e)``, with
``T = P`` and ``L = T^-1 K'``, gives::

    [[(A - B2 K)' U + U (A - B2 K) + Ck' Ck,  U B2 K + C1'D12 K - K' R K],
     [K' B2' U + K' D12'C1 - K' R K,  A' T + T A - C2' K - K' C2 + K' R K]] <= 0,
    T A + A' T - T B2 K - K' B2' T - K' C2 - C2' K < 0,

``Ck = C1 - D12 K`` and ``J2^2 <= tr(B1' U B1) + tr(B1' T B1) + tr(V K T^-1 K')``.
With ``K`` the LQR gain ``R^-1 (B2'X + D12'C1)``, ``U = X`` (the control
Riccati solution) is optimal and the coupling vanishes. This is the
controllability form of the dual plant ``(A', C1', C2', B1', B2', D21', D12')``
with ``L = K'``, which is how it is solved.

Each program minimises its bound with a strictness margin ``2 delta S`` (or
``2 delta T``) on the designed blocks and on the SPR inequality, so the
controller's KYP inequality holds with ``P Ac + Ac' P <= -2 delta P``. The
returned ``J2`` is always the true closed-loop value, which lies below the
bound. Both programs are solved in coordinates in which the exact error
Gramian of the fixed gain is the identity (Clarabel by default), and the
recovered controller is re-checked with numpy (``SPRStep.kyp_margin``).

**The KYP scale** ``alpha``. Tying the KYP matrix to the Gramian block as
``P = alpha S^-1`` (controllability form) or ``P = T / alpha``
(observability form) keeps both programs linear for every fixed
``alpha > 0``: ``alpha`` multiplies ``B2 L' + L B2'`` (``C2' K + K' C2``) and
the Schur block. The ``alpha``-program is exactly Geromel and Gapski's
program (``alpha = 1``) for the plant with its measurement expressed in units
``y / alpha``: the Kalman gain becomes ``alpha L``, ``L V L'`` is unchanged,
and the controller for the rescaled plant is ``K = alpha L' S^-1`` in the
original units. Rescaling ``y`` changes neither the plant nor the SPR
property of a controller, so ``alpha`` is a choice of units that the
published program leaves open, and its value matters: on beam example 3 the
literal program gives ``J2 = 3.40`` (1.62 x the H2 optimum) and ``alpha = 4.7``
gives 2.108 (1.0027 x). ``geromel-gapski`` searches it by default
(:meth:`ObserverSPRProgram.search`); ``alpha=1`` reproduces the literal
program.

Proportional prewrap
--------------------
For plants with a position output ``Cp`` (the manipulators) the programs are
solved on the prewrapped plant ``A - B2 Kp Cp``. The default
(``kp="outer"``) searches the scalar ``c`` in ``Kp = c Kp_H2``, where
``Kp_H2`` is the gain of :func:`baselines.lqg.h2_optimal_over_kp`, on the
grid ``c = 4^k``, ``k = -3..1`` (extended while the best point is at an end)
followed by a bounded Brent search on ``log c``, separately for each
structure and scoring the true ``J2`` (a 1-D search keeps the cost at about
15 programs per structure; for the two-link arm it fixes the shape of
``Kp_H2``). ``kp="h2"`` keeps ``Kp_H2`` (backing off by factors of 2 if the
program fails there); a number or matrix fixes ``Kp``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize_scalar

from lmispr.design.lqg import starting_kp
from lmispr.design.reduction import SDP_AUTO_STATES, reducible_design
from lmispr.design.result import DesignResult, NotApplicable, make_result, require_square_plant
from lmispr.h2 import h2_norm
from lmispr.plant import GeneralizedPlant

from .lqg import LQGSolution, lqg

__all__ = [
    "STRUCTURES",
    "SPRStep",
    "check_solver",
    "kyp_balanced_realization",
    "ObserverSPRProgram",
    "spr_gain_for_observer",
    "spr_observer_for_gain",
    "geromel_gapski_step",
    "design_geromel_gapski",
]

#: The two Gramian structures: ``L`` fixed (controllability form, Geromel and
#: Gapski's ``[[S + Y, S], [S, S]]``) and ``K`` fixed (observability form).
STRUCTURES = ("controllability", "observability")

_OK = ("optimal",)
_INACCURATE = ("optimal_inaccurate",)


@dataclass(frozen=True, eq=False)
class SPRStep:
    """One convex observer-based SPR design step and its evidence.

    Attributes
    ----------
    structure : str
        ``"controllability"`` (``L`` fixed, ``K = L' P``) or
        ``"observability"`` (``K`` fixed, ``L = P^-1 K'``).
    K, L : numpy.ndarray
        Regulator and observer gains; the controller is
        ``(A - B2 K - L C2, L, K)`` on the (prewrapped) plant.
    P : numpy.ndarray
        The controller's KYP matrix: ``P L = K'`` and
        ``P Ac + Ac' P <= -2 delta P``.
    Ac, Bc, Cc : numpy.ndarray
        The controller.
    bound : float
        The SDP's upper bound on ``J2``.
    J2 : float
        The true closed-loop ``J2`` (``inf`` if unstable).
    delta : float
        The strictness (decay-rate) margin used.
    kyp_margin : float
        ``-max eig(P^-1/2 (P Ac + Ac' P) P^-1/2) / 2``: the achieved decay-rate
        margin, recomputed with numpy (positive means SPR).
    status, solver : str
        The solver's status and name.
    seconds : float
        Wall-clock time of the step (build, solve, recovery).
    """

    structure: str
    K: np.ndarray
    L: np.ndarray
    P: np.ndarray
    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    bound: float
    J2: float
    delta: float
    kyp_margin: float
    status: str
    solver: str
    seconds: float
    extras: Mapping[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """The JSON-able scalars of the step."""
        return {"structure": self.structure, "bound": float(self.bound), "J2": float(self.J2),
                "delta": float(self.delta), "kyp_margin": float(self.kyp_margin), "status": self.status,
                "solver": self.solver, "seconds": float(self.seconds)}


# --------------------------------------------------------------------------- helpers
def check_solver(solver: str) -> str:
    """Check that ``solver`` is an installed cvxpy SDP solver and return its cvxpy name.

    Examples
    --------
    >>> check_solver("clarabel")
    'CLARABEL'
    >>> check_solver("NOPE")
    Traceback (most recent call last):
    ...
    ValueError: solver 'NOPE' is not installed; installed SDP-capable solvers: ...
    """
    import cvxpy as cp

    name = str(solver).upper()
    sdp = [s for s in ("CLARABEL", "SCS", "MOSEK", "CVXOPT", "COPT", "SDPA") if s in cp.installed_solvers()]
    if name not in sdp:
        raise ValueError(f"solver {solver!r} is not installed; installed SDP-capable solvers: {', '.join(sdp)}")
    return name


def _sym(M):
    return 0.5 * (M + M.T)


def _sqrtm_spd(M: np.ndarray) -> np.ndarray:
    w, U = np.linalg.eigh(_sym(M))
    return (U * np.sqrt(np.maximum(w, 0.0))) @ U.T


def _observer_controller(A: np.ndarray, B2: np.ndarray, C2: np.ndarray, K: np.ndarray, L: np.ndarray):
    return A - B2 @ K - L @ C2, L, K


def _kyp_margin(P: np.ndarray, Ac: np.ndarray) -> float:
    """Half the smallest eigenvalue of ``-P^-1/2 (P Ac + Ac'P) P^-1/2`` (a decay rate)."""
    w, U = np.linalg.eigh(_sym(P))
    if w[0] <= 0:
        return -np.inf
    Pih = (U / np.sqrt(w)) @ U.T
    M = Pih @ _sym(P @ Ac + Ac.T @ P) @ Pih
    return float(-np.linalg.eigvalsh(_sym(M))[-1] / 2.0)


def kyp_balanced_realization(Ac: Any, Bc: Any, Cc: Any, P: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                         np.ndarray]:
    """The realization of ``(Ac, Bc, Cc)`` in which its KYP matrix ``P`` becomes the identity.

    With ``xc = T x~`` and ``T = P^-1/2``: ``A~ = P^1/2 Ac P^-1/2``, ``B~ = P^1/2 Bc``,
    ``C~ = Cc P^-1/2``. If ``P Bc = Cc'`` and ``P Ac + Ac' P <= -2 delta P``, then
    ``B~ = C~'`` and ``A~ + A~' <= -2 delta I``: the best-conditioned certificate
    of the same transfer matrix, whatever the conditioning of the plant's
    coordinates.

    Returns
    -------
    A~, B~, C~, T : numpy.ndarray

    Examples
    --------
    >>> import numpy as np
    >>> P = np.diag([4.0, 1e-4])
    >>> Ac, Bc = np.array([[-1.0, 0.0], [0.0, -3.0]]), np.array([[1.0], [2.0]])
    >>> A2, B2, C2, T = kyp_balanced_realization(Ac, Bc, (P @ Bc).T, P)
    >>> bool(np.allclose(B2, C2.T)), bool(np.allclose(T @ A2 @ np.linalg.inv(T), Ac))
    (True, True)
    """
    P = _sym(np.asarray(P, dtype=float))
    w, U = np.linalg.eigh(P)
    if not w[0] > 0:
        raise ValueError(f"P must be positive definite, found minimum eigenvalue {w[0]:.3g}")
    Ph = (U * np.sqrt(w)) @ U.T
    T = (U / np.sqrt(w)) @ U.T
    return Ph @ np.asarray(Ac) @ T, Ph @ np.asarray(Bc), np.asarray(Cc) @ T, T


def _export(step_like_Ac, Bc, Cc, P, realization: str):
    """The exported controller realization and its KYP matrix (``"kyp-balanced"`` or ``"observer"``)."""
    if realization == "observer":
        return (step_like_Ac, Bc, Cc), np.asarray(P), np.eye(P.shape[0])
    if realization != "kyp-balanced":
        raise ValueError(f"realization must be 'kyp-balanced' or 'observer', found {realization!r}")
    A2, B2, C2, T = kyp_balanced_realization(step_like_Ac, Bc, Cc, P)
    return (A2, B2, C2), np.eye(P.shape[0]), T


def _default_delta(A: np.ndarray, B2: np.ndarray, C2: np.ndarray, sol: LQGSolution, margin: float) -> float:
    """Strictness margin: ``margin`` times the slowest decay rate of the H2-optimal closed loop."""
    rates = []
    for M in (A - B2 @ sol.K, A - sol.L @ C2):
        rates.append(float(-np.max(np.linalg.eigvals(M).real)))
    rate = min(rates)
    if not rate > 0:
        raise NotApplicable("the H2-optimal closed loop is not exponentially stable; no strict margin can be set")
    return margin * rate


def _solve(prob, solver: str, solver_options: Mapping[str, Any] | None) -> str:
    import cvxpy as cp

    opts = dict(solver_options or {})
    try:
        with warnings.catch_warnings():
            # An inaccurate solution is reported in the status and then verified with numpy.
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=solver, **opts)
    except cp.error.SolverError as exc:
        return f"solver_error: {exc}"
    return str(prob.status)


# ----------------------------------------------------------------- the SDP (one core, two forms)
class _CtrbCore:
    """The controllability-form program for a fixed ``L``, compiled once with ``alpha`` as a parameter.

    With ``alpha`` the KYP matrix is ``P = alpha S^-1`` and ``K = alpha L' S^-1``
    (``alpha = 1`` is the program of Geromel and Gapski). The observability
    form is this program on the dual (transposed) plant.
    """

    def __init__(self, A, B1, B2, C1, C2, D12, D21, L, *, delta: float, reg: float):
        import cvxpy as cp

        n, m = A.shape[0], B2.shape[1]
        self.n, self.L, self.C1 = n, L, C1
        self.R = D12.T @ D12
        # The cross term D12'C1 (nonzero on a prewrapped plant, whose z penalises the total command)
        # adds the constant -2 alpha tr(D12'C1 L) to the bound.
        self.cross = float(np.trace(D12.T @ C1 @ L))
        V = D21 @ D21.T
        Ae = A - L @ C2
        self.status0 = ""
        if np.max(np.linalg.eigvals(Ae).real) >= -1e-9 * max(1.0, float(np.linalg.norm(Ae, 1))):
            self.status0 = "fixed_gain_not_stabilising"
            return
        Be = B1 - L @ D21
        LVL = _sym(L @ V @ L.T)
        LDB = L @ D21 @ B1.T            # zero on the primal (D21 B1' = 0); D12'C1 on the dual
        try:
            Ye = _sym(sla.solve_continuous_lyapunov(Ae, -Be @ Be.T))
            # Condition the program: x = T x~ with T T' = Ye (regularised), so Z~ = I when decoupled.
            w = np.linalg.eigvalsh(Ye)
            Ys = Ye + max(0.0, 1e-9 * max(w[-1], np.finfo(float).tiny) - w[0]) * np.eye(n)
            T = np.linalg.cholesky(Ys)
        except (np.linalg.LinAlgError, ValueError) as exc:
            self.status0 = f"error_gramian_failed: {exc}"
            return
        coupling = L @ C2 @ Ye + LDB - LVL
        self.decoupled = bool(np.linalg.norm(coupling) <= 1e-8 * max(np.linalg.norm(LVL), np.finfo(float).tiny))
        Ti = sla.solve_triangular(T, np.eye(n), lower=True)
        At, B2t, C1t, C2t, Lt = Ti @ A @ T, Ti @ B2, C1 @ T, C2 @ T, Ti @ L
        Aet = At - Lt @ C2t
        Yt = _sym(Ti @ Ye @ Ti.T)
        LVLt = _sym(Lt @ V @ Lt.T)
        LDBt = Ti @ LDB @ Ti.T
        BeBet = _sym((Ti @ Be) @ (Ti @ Be).T)
        Rh = _sqrtm_spd(self.R)
        self.T, self.Yt, self.delta = T, Yt, delta
        self._num = (At, B2t, C2t, Lt, Aet, LVLt, LDBt, BeBet)
        obj_scale = max(float(np.trace(C1t @ Yt @ C1t.T)), float(np.trace(C1t @ C1t.T)) / n,
                        np.finfo(float).tiny)
        self.alpha = cp.Parameter(nonneg=True, value=1.0)
        self.S = S = cp.Variable((n, n), symmetric=True)
        Wv = cp.Variable((m, m), symmetric=True)
        B2L = B2t @ Lt.T
        BL = self.alpha * (B2L + B2L.T)
        M11 = At @ S + S @ At.T - BL + LVLt + 2 * delta * S
        spr = Aet @ S + S @ Aet.T - BL + 2 * delta * S
        RL = Rh @ Lt.T
        schur = cp.bmat([[Wv, self.alpha * RL], [self.alpha * RL.T, S]])
        cons = [_sym(spr) << 0, _sym(schur) >> 0, S >> 1e-9 * np.eye(n)]
        obj = cp.trace(C1t @ S @ C1t.T) + cp.trace(Wv) + reg * obj_scale / n * cp.trace(S)
        if self.decoupled:
            self.Z = None
            cons.append(_sym(M11) << 0)
        else:
            self.Z = Z = cp.Variable((n, n), symmetric=True)
            M12 = Lt @ C2t @ Z + LDBt - LVLt
            M22 = Aet @ Z + Z @ Aet.T + BeBet
            big = cp.bmat([[M11, M12], [M12.T, M22]])
            cons += [_sym(big) << 0, Z >> 0]
            obj = obj + cp.trace(C1t @ Z @ C1t.T) + reg * obj_scale / n * cp.trace(Z)
        self.prob = cp.Problem(cp.Minimize(obj), cons)

    def solve(self, alpha: float, solver: str, solver_options: Mapping[str, Any] | None):
        """Return ``(S, Z, bound, status, extras)`` in the original coordinates (``S`` None on failure)."""
        if self.status0:
            return None, None, np.inf, self.status0, {}
        self.alpha.value = float(alpha)
        status = _solve(self.prob, solver, solver_options)
        S = self.S
        if status not in _OK + _INACCURATE or S.value is None:
            return None, None, np.inf, status, {}
        At, B2t, C2t, Lt, Aet, LVLt, LDBt, BeBet = self._num
        T, delta, n = self.T, self.delta, self.n
        St = _sym(S.value)
        Zt = self.Yt if self.Z is None else _sym(self.Z.value)
        # Residuals of the program's inequalities at the returned point (relative, numpy).
        BL = alpha * (B2t @ Lt.T + Lt @ B2t.T)
        M11v = _sym(At @ St + St @ At.T - BL + LVLt + 2 * delta * St)
        sprv = _sym(Aet @ St + St @ Aet.T - BL + 2 * delta * St)
        if self.Z is None:
            Mv = M11v
        else:
            M12v = Lt @ C2t @ Zt + LDBt - LVLt
            Mv = np.block([[M11v, M12v], [M12v.T, _sym(Aet @ Zt + Zt @ Aet.T + BeBet)]])
        scale = max(1.0, float(np.linalg.norm(At, 2) * np.linalg.norm(St, 2)))
        extras = {"decoupled": self.decoupled, "gramian_residual": float(np.linalg.eigvalsh(Mv)[-1] / scale),
                  "spr_residual": float(np.linalg.eigvalsh(sprv)[-1] / scale),
                  "cond_S": float(np.linalg.cond(St)), "alpha": float(alpha)}
        Sx = _sym(T @ St @ T.T)
        Zx = _sym(T @ Zt @ T.T)
        try:
            SiL = np.linalg.solve(Sx, self.L)
        except np.linalg.LinAlgError:
            return None, None, np.inf, "recovery_failed: S is singular", {}
        C1, R, L = self.C1, self.R, self.L
        b2 = float(np.trace(C1 @ Sx @ C1.T) + np.trace(C1 @ Zx @ C1.T) - 2.0 * alpha * self.cross
                   + alpha ** 2 * np.trace(R @ L.T @ SiL))
        return Sx, Zx, float(np.sqrt(max(b2, 0.0))), status, extras


class ObserverSPRProgram:
    """The convex observer-based SPR H2 program of one Gramian structure, for a fixed gain.

    ``structure="controllability"``: ``L`` is fixed and the program designs
    ``K = alpha L' S^-1`` with the KYP matrix ``P = alpha S^-1``, for ``S > 0``,
    ``Z >= 0`` and ``W``::

        min  tr(C1 S C1') + tr(C1 Z C1') + tr(W)
        s.t. [[A S + S A' - alpha (B2 L' + L B2') + L V L' + 2 delta S,  L C2 Z - L V L'],
              [Z C2' L' - L V L',  (A - L C2) Z + Z (A - L C2)' + Be Be']] <= 0
             (A - L C2) S + S (A - L C2)' - alpha (B2 L' + L B2') + 2 delta S <= 0
             [[W, alpha R^1/2 L'], [alpha L R^1/2, S]] >= 0

    (the bound adds the constant ``-2 alpha tr(D12'C1 L)``, zero unless the
    plant is prewrapped). ``structure="observability"``: ``K`` is fixed and
    the program designs ``L = alpha T^-1 K'`` with ``P = T / alpha``: the same
    program on the dual plant ``(A', C1', C2', B1', B2', D21', D12')`` with
    ``L = K'``, that is (``N = C1'D12 K - K' R K``)::

        min  tr(B1' U B1) + tr(B1' T B1) + tr(W)
        s.t. [[(A - B2 K)' U + U (A - B2 K) + Ck' Ck,  U B2 K + N],
              [K' B2' U + N',  A' T + T A - alpha (C2' K + K' C2) + K' R K + 2 delta T]] <= 0
             T (A - B2 K) + (A - B2 K)' T - alpha (K' C2 + C2' K) + 2 delta T <= 0
             [[W, alpha V^1/2 K], [alpha K' V^1/2, T]] >= 0

    ``alpha = 1`` is the program of Geromel and Gapski; ``alpha`` is the free
    scale between the controller's KYP matrix and the Gramian bound (any
    ``alpha > 0`` keeps the program convex and the controller SPR). When the
    fixed gain is the Kalman (LQR) gain, the coupling block vanishes at the
    exact error Gramian, which is then fixed. The fixed gain must make
    ``A - L C2`` (``A - B2 K``) Hurwitz. The program is compiled once and
    re-solved for each ``alpha``.

    Parameters
    ----------
    plant : GeneralizedPlant
    gain : array_like
        ``L`` (``n x p``) or ``K`` (``m x n``).
    Kp : float or array_like, optional
        Proportional prewrap gain.
    structure : {"controllability", "observability"}
    delta : float
        Decay-rate margin (> 0): ``P Ac + Ac' P <= -2 delta P``.
    reg : float
        Relative weight of ``tr(S) + tr(Z)`` added to the objective to make the
        minimiser unique (default 1e-7); the reported bound excludes it.

    Examples
    --------
    >>> import lmispr
    >>> from baselines.lqg import lqg
    >>> plant = lmispr.plants.pinned_beam(example=3)
    >>> prog = ObserverSPRProgram(plant, lqg(plant).L, structure="controllability", delta=1e-5)
    >>> s1, s4 = prog.solve(1.0), prog.solve(4.0)
    >>> round(s1.J2, 2), round(s4.J2, 2)
    (3.4, 2.11)
    """

    def __init__(self, plant: GeneralizedPlant, gain: Any, Kp: Any = None, *, structure: str, delta: float,
                 reg: float = 1e-7):
        if structure not in STRUCTURES:
            raise ValueError(f"structure must be one of {STRUCTURES}, found {structure!r}")
        if not (np.isfinite(delta) and delta > 0):
            raise ValueError(f"delta must be a positive number, found {delta!r}")
        self.plant, self.Kp, self.structure = plant, Kp, structure
        self.pw = pw = plant if Kp is None else plant.prewrap(Kp)
        g = np.asarray(gain, dtype=float)
        if structure == "controllability":
            if g.shape != (pw.n, pw.p):
                raise ValueError(f"L must be {pw.n} x {pw.p} (states x measurements), found {g.shape}")
            self.core = _CtrbCore(pw.A, pw.B1, pw.B2, pw.C1, pw.C2, pw.D12, pw.D21, g, delta=delta, reg=reg)
        else:
            if g.shape != (pw.m, pw.n):
                raise ValueError(f"K must be {pw.m} x {pw.n} (controls x states), found {g.shape}")
            self.core = _CtrbCore(pw.A.T, pw.C1.T, pw.C2.T, pw.B1.T, pw.B2.T, pw.D21.T, pw.D12.T, g.T,
                                  delta=delta, reg=reg)
        self.gain, self.delta = g, float(delta)

    def solve(self, alpha: float = 1.0, *, solver: str = "CLARABEL",
              solver_options: Mapping[str, Any] | None = None) -> SPRStep | str:
        """Solve at one ``alpha`` (> 0) and recover the SPR controller.

        Returns
        -------
        SPRStep or str
            The step, or the solver status when the program has no solution.
        """
        if not (np.isfinite(alpha) and alpha > 0):
            raise ValueError(f"alpha must be a positive number, found {alpha!r}")
        t0 = time.perf_counter()
        pw = self.pw
        X, _, bound, status, extras = self.core.solve(alpha, solver, solver_options)
        if X is None:
            return status
        if np.linalg.eigvalsh(X)[0] <= 0:
            return "recovery_failed: the Gramian variable is not positive definite"
        if self.structure == "controllability":
            L = self.gain
            c = sla.cho_factor(X)
            K = alpha * sla.cho_solve(c, L).T           # K = alpha L' S^-1: P L = K' with P = alpha S^-1
            P = _sym(alpha * sla.cho_solve(c, np.eye(pw.n)))
        else:
            K = self.gain
            L = alpha * np.linalg.solve(X, K.T)         # L = alpha T^-1 K': P L = K' with P = T / alpha
            P = _sym(X / alpha)
        Ac, Bc, Cc = _observer_controller(pw.A, pw.B2, pw.C2, K, L)
        J2 = h2_norm(self.plant, (Ac, Bc, Cc), self.Kp)
        return SPRStep(self.structure, K, L, P, Ac, Bc, Cc, bound, J2, self.delta, _kyp_margin(P, Ac), status,
                       solver, time.perf_counter() - t0, extras)

    def search(self, alpha0: float = 1.0, *, solver: str = "CLARABEL",
               solver_options: Mapping[str, Any] | None = None, xatol: float = 0.05,
               maxiter: int = 10) -> SPRStep | str:
        """Minimise the true ``J2`` over ``alpha`` by a bracketing grid and a Brent search on ``log alpha``.

        The grid ``alpha0 * 4^k`` (``k = -1, 0, 1``, extended while its best
        point is at an end, up to ``|k| = 6``) brackets the minimum; a bounded
        Brent search refines it to ``xatol`` in ``log alpha``. Returns the best
        SPR step found (the step at ``alpha0`` is among the candidates), or a
        status string if no ``alpha`` gave one.
        """
        cache: dict[float, Any] = {}

        def f(t: float) -> float:
            key = round(float(t), 10)
            if key not in cache:
                cache[key] = self.solve(float(np.exp(t)), solver=solver, solver_options=solver_options)
            return _step_score(cache[key])

        _log_search(f, float(np.log(alpha0)), xatol=xatol, maxiter=maxiter)
        if not cache:
            return "no evaluation"
        return min(cache.values(), key=_step_score)


def _step_score(s: Any) -> float:
    return float(s.J2) if isinstance(s, SPRStep) and s.kyp_margin > 0 else np.inf


def spr_gain_for_observer(plant: GeneralizedPlant, L: Any, Kp: Any = None, *, delta: float, alpha: float = 1.0,
                          solver: str = "CLARABEL", solver_options: Mapping[str, Any] | None = None,
                          reg: float = 1e-7) -> SPRStep | str:
    """Controllability-form step: the SPR regulator gain ``K = alpha L' S^-1`` for a fixed observer ``L``.

    See :class:`ObserverSPRProgram` (``structure="controllability"``) for the
    program; ``alpha = 1`` is Geromel and Gapski's.

    Returns
    -------
    SPRStep or str
        The step, or the solver status (a string) when no solution was found.

    Examples
    --------
    >>> import lmispr
    >>> from baselines.lqg import lqg
    >>> plant = lmispr.plants.pinned_beam(example=1)
    >>> step = spr_gain_for_observer(plant, lqg(plant).L, delta=1e-5)
    >>> bool(step.kyp_margin > 0), bool(step.bound >= step.J2)
    (True, True)
    """
    prog = ObserverSPRProgram(plant, L, Kp, structure="controllability", delta=delta, reg=reg)
    return prog.solve(alpha, solver=solver, solver_options=solver_options)


def spr_observer_for_gain(plant: GeneralizedPlant, K: Any, Kp: Any = None, *, delta: float, alpha: float = 1.0,
                          solver: str = "CLARABEL", solver_options: Mapping[str, Any] | None = None,
                          reg: float = 1e-7) -> SPRStep | str:
    """Observability-form step: the SPR observer ``L = alpha T^-1 K'`` for a fixed regulator ``K``.

    See :class:`ObserverSPRProgram` (``structure="observability"``); the
    controller's KYP matrix is ``P = T / alpha`` and satisfies
    ``P (A - B2 K) + (A - B2 K)' P - K' C2 - C2' K <= -2 delta P``.

    Examples
    --------
    >>> import lmispr
    >>> from baselines.lqg import lqg
    >>> plant = lmispr.plants.pinned_beam(example=1)
    >>> step = spr_observer_for_gain(plant, lqg(plant).K, delta=1e-5)
    >>> bool(step.kyp_margin > 0), bool(step.bound >= step.J2)
    (True, True)
    """
    prog = ObserverSPRProgram(plant, K, Kp, structure="observability", delta=delta, reg=reg)
    return prog.solve(alpha, solver=solver, solver_options=solver_options)


# ------------------------------------------------------------------ design at fixed Kp
def _lqg_or_not_applicable(plant: GeneralizedPlant, Kp: Any) -> LQGSolution:
    try:
        return lqg(plant, Kp)
    except ValueError as exc:
        raise NotApplicable(str(exc)) from exc


def geromel_gapski_step(plant: GeneralizedPlant, Kp: Any = None, *, structure: str = "controllability",
                        margin: float = 1e-3, alpha: float | str = 1.0, solver: str = "CLARABEL",
                        solver_options: Mapping[str, Any] | None = None, reg: float = 1e-7) -> SPRStep | str:
    """One Geromel-Gapski design at a fixed prewrap gain.

    ``structure="controllability"`` fixes ``L`` at the Kalman gain and
    designs ``K = L' S^-1`` (:func:`spr_gain_for_observer`);
    ``"observability"`` fixes ``K`` at the LQR gain and designs
    ``L = T^-1 K'`` (:func:`spr_observer_for_gain`). The strictness margin
    is ``delta = margin * r``, with ``r`` the slowest decay rate of the
    H2-optimal closed loop; ``alpha`` is the KYP scale of
    :class:`ObserverSPRProgram` (1 for Geromel and Gapski), or ``"search"``
    to minimise the true ``J2`` over it (:meth:`ObserverSPRProgram.search`,
    which includes ``alpha = 1`` among its candidates).

    Returns
    -------
    SPRStep or str
        The step, or the solver status when the program has no solution.

    Raises
    ------
    NotApplicable
        If the plant is not square or its H2 Riccati equations have no
        stabilising solution.

    Examples
    --------
    >>> import lmispr
    >>> step = geromel_gapski_step(lmispr.plants.pinned_beam(example=2), structure="observability")
    >>> round(step.J2, 2)
    1.25
    """
    if structure not in STRUCTURES:
        raise ValueError(f"structure must be one of {STRUCTURES}, found {structure!r}")
    alpha = _check_alpha(alpha)
    if not (np.isfinite(margin) and 0 < margin < 1):
        raise ValueError(f"margin must be in (0, 1), found {margin!r}")
    require_square_plant(plant, "geromel-gapski")
    solver = check_solver(solver)
    sol = _lqg_or_not_applicable(plant, Kp)
    A = plant.A if Kp is None else plant.prewrap(Kp).A
    delta = _default_delta(A, plant.B2, plant.C2, sol, margin)
    gain = sol.L if structure == "controllability" else sol.K
    prog = ObserverSPRProgram(plant, gain, Kp, structure=structure, delta=delta, reg=reg)
    if isinstance(alpha, str):
        return prog.search(1.0, solver=solver, solver_options=solver_options)
    return prog.solve(alpha, solver=solver, solver_options=solver_options)


def _check_alpha(alpha: Any) -> float | str:
    if isinstance(alpha, str):
        if alpha != "search":
            raise ValueError(f"alpha must be 'search' or a positive number, found {alpha!r}")
        return alpha
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float, np.integer, np.floating)) \
            or not (np.isfinite(alpha) and alpha > 0):
        raise ValueError(f"alpha must be 'search' or a positive number, found {alpha!r}")
    return float(alpha)


def _resolve_kp(plant: GeneralizedPlant, kp: Any) -> tuple[np.ndarray | None, str, float | None]:
    """Return the starting ``Kp``, the strategy and the H2-optimal ``J2`` over ``Kp``
    (:func:`lmispr.design.lqg.starting_kp`; a gain on a plant without ``Cp`` is an error here)."""
    if plant.Cp is None and not (kp is None or (isinstance(kp, str) and kp in ("outer", "h2"))):
        raise ValueError(f"plant {plant.name!r} has no position output Cp, so kp must be None, found {kp!r}")
    Kp0, _, strategy, J2_h2 = starting_kp(plant, kp)
    return Kp0, strategy, J2_h2


def _log_search(f: Callable[[float], float], t0: float, *, step: float = float(np.log(4.0)), kmin: int = -1,
                kmax: int = 1, kmax_expand: int = 6, xatol: float = 0.05, maxiter: int = 10) -> None:
    """Minimise ``f(t)`` over ``t``: the grid ``t0 + k step`` (``kmin <= k <= kmax``), extended while its
    best finite point is at an end (up to ``|k| = kmax_expand``), then a bounded Brent search between the
    neighbours of the best grid point. ``f`` is expected to cache its evaluations."""
    grid = [t0 + k * step for k in range(kmin, kmax + 1)]
    vals = [f(t) for t in grid]
    if not np.any(np.isfinite(vals)):
        return
    while True:
        i = int(np.argmin(vals))
        if i == 0 and grid[0] > t0 - kmax_expand * step:
            grid.insert(0, grid[0] - step)
            vals.insert(0, f(grid[0]))
        elif i == len(grid) - 1 and grid[-1] < t0 + kmax_expand * step:
            grid.append(grid[-1] + step)
            vals.append(f(grid[-1]))
        else:
            break
    i = int(np.argmin(vals))
    worst = max(v for v in vals if np.isfinite(v))

    def g(t: float) -> float:
        # Brent needs finite values: a failed evaluation counts as twice the worst finite grid value.
        v = f(t)
        return v if np.isfinite(v) else 2.0 * abs(worst) + 1.0

    minimize_scalar(g, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]), method="bounded",
                    options={"xatol": xatol, "maxiter": maxiter})


def _best_over_kp(plant: GeneralizedPlant, Kp0: np.ndarray | None, strategy: str, run: Callable[[Any], Any],
                  score: Callable[[Any], float]) -> tuple[Any, np.ndarray | None, list[dict[str, Any]]]:
    """Run ``run(Kp)`` at ``Kp0`` or over ``c Kp0`` (strategy ``outer``); return the best and the trace."""
    trace: list[dict[str, Any]] = []
    cache: dict[float, Any] = {}

    def evaluate(c: float) -> float:
        key = round(float(c), 12)
        if key not in cache:
            K = None if Kp0 is None else c * Kp0
            try:
                out = run(K)
            except NotApplicable as exc:
                out = str(exc)
            cache[key] = (out, K)
            trace.append({"scale": float(c), "J2": score(out)})
        return score(cache[key][0])

    if strategy == "outer":
        # Kp = c Kp_H2 with c = 4^k, k = -3..1 first (the H2 optimum is often at a larger Kp than the
        # SPR programs can reach), then Brent on log c.
        _log_search(lambda t: evaluate(float(np.exp(t))), 0.0, kmin=-3, kmax=1, kmax_expand=5, xatol=0.02,
                    maxiter=12)
    elif not np.isfinite(evaluate(1.0)) and strategy == "h2":
        # The H2-optimal Kp can sit where the SPR program is numerically out of reach: back off.
        for c in (0.5, 0.25, 0.125, 2.0, 4.0):
            if np.isfinite(evaluate(c)):
                break
    best = min(cache.values(), key=lambda v: score(v[0]))
    return best[0], best[1], trace


@reducible_design(1e-4, auto_states=SDP_AUTO_STATES)
def design_geromel_gapski(plant: GeneralizedPlant, *, quick: bool = False, seed: int = 0,
                          structure: str = "best", kp: Any = "outer", alpha: float | str = "search",
                          margin: float = 1e-3, solver: str = "CLARABEL",
                          solver_options: Mapping[str, Any] | None = None, reg: float = 1e-7,
                          realization: str = "kyp-balanced", certify: bool = True) -> DesignResult:
    """Method ``geromel-gapski``: observer-based SPR H2 design by the convex program of each Gramian structure.

    The program of Geromel and Gapski is not invariant to the units of the
    loop's port: measuring ``y`` in units ``y / alpha`` (or ``u`` in
    ``alpha u``) leaves the plant, the Kalman and LQR closed loops and the
    SPR property of any controller unchanged, but turns their program into
    the ``alpha``-program of :class:`ObserverSPRProgram` (``K = alpha L'
    S^-1``). The default therefore chooses those units: at the best ``Kp``
    found with ``alpha = 1`` it minimises the true ``J2`` over ``alpha``
    (:meth:`ObserverSPRProgram.search`, about ten programs; ``alpha = 1``
    is among the candidates, so the result is never worse than the literal
    program). ``alpha=1`` gives the program exactly as published.

    Parameters
    ----------
    plant : GeneralizedPlant
        A square plant (``m == p``) that meets the Section 4 assumptions.
    quick : bool
        Skip the outer ``Kp`` search (``kp="outer"`` becomes ``"h2"``).
        (Both structures are still solved.)
    seed : int
        Unused (the method is deterministic); accepted for the uniform interface.
    structure : {"best", "controllability", "observability"}
        The Gramian structure. ``"best"`` (default) solves both and returns
        the one with the lower true ``J2``; both are reported in ``info``.
    kp : {"outer", "h2"} or float or array_like
        Prewrap gain for plants with ``Cp`` (ignored otherwise): ``"outer"``
        (default) searches ``c`` in ``Kp = c Kp_H2``, ``"h2"`` uses
        ``Kp_H2`` from :func:`baselines.lqg.h2_optimal_over_kp`, a number or
        matrix fixes ``Kp``.
    alpha : "search" or float
        The port scale (KYP scale) ``alpha``: ``"search"`` (default) searches
        it as described above; a positive number fixes it (``1.0`` is Geromel
        and Gapski's program in the plant's own units).
    margin : float
        SPR strictness: the decay-rate margin ``delta`` as a fraction of the
        slowest decay rate of the H2-optimal closed loop (default 1e-3).
    solver, solver_options
        The cvxpy SDP solver (default Clarabel) and its options.
    reg : float
        Relative trace regularisation of the Gramian variables (default 1e-7).
    realization : {"kyp-balanced", "observer"}
        The exported state coordinates of the controller. ``"kyp-balanced"``
        (default) uses :func:`kyp_balanced_realization`, in which the
        controller's KYP matrix is the identity (a well-conditioned
        certificate even when the plant's coordinates are badly scaled, as
        for the manipulators); ``"observer"`` exports
        ``(A - B2 K - L C2, L, K)``. ``info`` holds ``K``, ``L``, the KYP
        matrix ``kyp_P`` of the observer realization and the transform ``T``
        (``x_observer = T x_exported``).
    certify : bool
        Run :func:`lmispr.certify.certify_spr` on the result (default True).
    design_model : {"auto", "full", "reduced"}, int or DesignModel
        The design model (:func:`lmispr.design.reduction.resolve_design_model`).
        ``"auto"`` (default) designs on a modal truncation when the plant has
        more than 16 states (the interior-point cost of the program grows like
        ``n^6``: 1.6 s of CPU at n = 10, 32 s at n = 20) and a model of at
        most 40 states meets ``design_tol``; the controller is then evaluated
        (``J2``) and certified on the full plant, and ``info["design_model"]``
        records the model. ``"full"`` designs on the plant itself.
    design_tol : float, optional
        The relative LQG loss on the full plant allowed for the design model
        (default 1e-4: the program's Gramian bounds grow more conservative
        with more states, so fewer modes cost nothing).

    Returns
    -------
    DesignResult
        ``info["structures"]`` holds, per structure, the bound, the true
        ``J2``, ``alpha``, ``J2_alpha1`` (the true ``J2`` of the literal
        program, ``alpha = 1``), the achieved KYP margin, ``Kp`` and the
        solver status; ``info["alpha"]`` and ``info["J2_alpha1"]`` give the
        same for the returned structure (the best literal value over both
        structures);
        ``info["J2_h2"]`` the unconstrained H2 optimum (over ``Kp`` where
        the plant has ``Cp``, else at no prewrap), ``info["ratio_to_h2"]``
        the ratio to it, and ``info["J2_h2_at_kp"]`` the optimum at the
        returned ``Kp``.

    Raises
    ------
    NotApplicable
        If the plant is not square, its H2 Riccati equations have no
        stabilising solution, or no structure yields a feasible SPR program.

    Examples
    --------
    >>> import lmispr
    >>> r = design_geromel_gapski(lmispr.plants.pinned_beam(example=1), certify=False)
    >>> r.method, r.order, r.info["structure"]
    ('geromel-gapski', 10, 'controllability')
    >>> round(r.J2, 3), r.J2 <= r.info["bound"]
    (1.993, True)
    >>> r3 = design_geromel_gapski(lmispr.plants.pinned_beam(example=3), certify=False)
    >>> round(r3.info["J2_alpha1"], 2), round(r3.J2, 3), round(r3.info["ratio_to_h2"], 4)
    (3.4, 2.108, 1.0027)
    """
    del seed
    t0 = time.perf_counter()
    if structure not in ("best",) + STRUCTURES:
        raise ValueError(f"structure must be 'best' or one of {STRUCTURES}, found {structure!r}")
    if realization not in ("kyp-balanced", "observer"):
        raise ValueError(f"realization must be 'kyp-balanced' or 'observer', found {realization!r}")
    require_square_plant(plant, "geromel-gapski")
    solver = check_solver(solver)
    alpha = _check_alpha(alpha)
    Kp0, strategy, J2_h2_opt = _resolve_kp(plant, kp)
    if quick and strategy == "outer":
        strategy = "h2"
    names = STRUCTURES if structure == "best" else (structure,)
    per: dict[str, dict[str, Any]] = {}
    steps: dict[str, tuple[SPRStep, np.ndarray | None]] = {}
    for name in names:
        def run(K, a=1.0 if alpha == "search" else alpha, name=name):
            return geromel_gapski_step(plant, K, structure=name, margin=margin, alpha=a, solver=solver,
                                       solver_options=solver_options, reg=reg)

        step, Kp, trace = _best_over_kp(plant, Kp0, strategy, run, _step_score)
        literal = _step_score(step) if alpha == "search" or alpha == 1.0 else np.inf
        J2_alpha1 = float(literal) if np.isfinite(literal) else None
        if alpha == "search":
            try:
                searched = run(Kp, "search")
            except NotApplicable:
                searched = None
            if _step_score(searched) < _step_score(step):
                step = searched
        if isinstance(step, SPRStep) and np.isfinite(_step_score(step)):
            steps[name] = (step, Kp)
            per[name] = {**step.summary(), "Kp": None if Kp is None else np.asarray(Kp).tolist(),
                         "kp_trace": trace, "J2_alpha1": J2_alpha1, **{k: v for k, v in step.extras.items()}}
        else:
            per[name] = {"status": step if isinstance(step, str) else "not SPR after recovery",
                         "kp_trace": trace, "J2_alpha1": J2_alpha1}
    if not steps:
        reasons = "; ".join(f"{k}: {v['status']}" for k, v in per.items())
        raise NotApplicable(f"the observer-based SPR program has no solution on plant {plant.name!r} ({reasons})")
    best_name = min(steps, key=lambda k: steps[k][0].J2)
    step, Kp = steps[best_name]
    J2_h2 = lqg(plant, Kp).J2
    J2_h2_opt = J2_h2 if J2_h2_opt is None else J2_h2_opt
    info = {"structure": best_name, "structures": per, "bound": step.bound, "J2_bound": step.bound,
            "J2_h2": J2_h2_opt, "ratio_to_h2": step.J2 / J2_h2_opt, "J2_h2_at_kp": J2_h2,
            "ratio_to_h2_at_kp": step.J2 / J2_h2, "kp_strategy": strategy,
            "Kp_h2": None if Kp0 is None or strategy == "fixed" else np.asarray(Kp0).tolist(),
            "delta": step.delta, "kyp_margin": step.kyp_margin, "kyp_P": step.P.tolist(),
            "K": step.K.tolist(), "L": step.L.tolist(), "solver": solver, "margin": margin,
            "alpha": float(step.extras.get("alpha", 1.0)), "alpha_mode": alpha}
    literal = [v["J2_alpha1"] for v in per.values() if v["J2_alpha1"] is not None]
    info["J2_alpha1"] = float(min(literal)) if literal else None
    controller, P_exported, T = _export(step.Ac, step.Bc, step.Cc, step.P, realization)
    info.update(realization=realization, T=T.tolist(), kyp_P_exported=P_exported.tolist())
    msg = (f"{best_name} structure, alpha {info['alpha']:.4g}: bound {step.bound:.6g}, J2 {step.J2:.6g} "
           f"({step.J2 / J2_h2_opt:.4f} x H2 optimum); solver status {step.status}")
    if info["J2_alpha1"] is not None:
        msg += f"; alpha = 1 (the literal program): J2 {info['J2_alpha1']:.6g}"
    return make_result("geromel-gapski", plant, controller, Kp, family="baseline",
                       history=(step.J2,), message=msg, started=t0, info=info, certify=certify)
