"""The trust-region SCP engine of the Ritz designs: the scaled design vector, the convex step and one run."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ...h2 import h2_norm, h2_norm_and_gradient
from ...parameterizations import ControllerJacobian
from ...plant import GeneralizedPlant, as_kp
from .._solve import SolveResult, solve_problem
from .spr_set import RitzSPRSet, ritz_controller

__all__ = ['Layout', 'Step', 'H2Objective', 'LevelResult', 'run_level']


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
class Layout:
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

    def controller_jacobian(self, x: np.ndarray) -> "ControllerJacobian":
        """``d(Ac, Bc, Cc, Kp) / dx`` at ``x`` (arrays of shape ``(.., .., dim)``)."""
        a, Cc, _ = self.unpack(x)
        Ac, Bc, _ = ritz_controller(a, Cc)
        d = self.dim
        dA = np.zeros(Ac.shape + (d,))
        dB = np.zeros(Bc.shape + (d,))
        dC = np.zeros(Cc.shape + (d,))
        cols = np.arange(self.k)
        rows, cc = np.unravel_index(cols, Cc.shape, order="F")
        dC[rows, cc, cols] = a * self.s_g
        if self.free_pole:      # Ac = a A1 and Cc = a s_g Ct are both proportional to a
            dA[:, :, self.k] = Ac
            dC[:, :, self.k] = Cc
        dK = None
        if self.has_kp:
            dK = np.zeros((self.m, self.m, d))
            off = self.dim - len(self.basis)
            for j, E in enumerate(self.basis):
                dK[:, :, off + j] = self.s_k * E
        return ControllerJacobian(dA, dB, dC, dK)

    def copy(self) -> "Layout":
        return Layout(self.N, self.m, self.has_kp, self.free_pole, self.s_g, self.s_k, self.a_fixed)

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

    def grown(self, x: np.ndarray) -> tuple["Layout", np.ndarray]:
        """The next order's layout and ``x`` with ``H_{N+1} = 0`` (the same controller)."""
        lay = Layout(self.N + 1, self.m, self.has_kp, self.free_pole, self.s_g, self.s_k, self.a_fixed)
        return lay, np.concatenate([x[:self.k], np.zeros(self.m * self.m), x[self.k:]])


class Step:
    """The convex subproblem of one order, compiled once (DPP) and re-solved at every iteration.

    ``min g'(x - xc) + 0.5 ||L (x - xc)||^2`` subject to
    ``||x - xc||_2 <= Delta``, ``C in D_N`` (:class:`RitzSPRSet`),
    ``Kp >= margin I`` and the pole bounds.
    """

    def __init__(self, lay: Layout, margin: float, solvers: tuple[str, ...], loga_bounds: tuple[float, float],
                 kp_max: float | None = None):
        import cvxpy as cp

        self.lay = lay
        self.kp_max = kp_max
        self.accept_inaccurate = False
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
        objective = self.g @ x + 0.5 * cp.sum_squares(self.L @ x - self.Lxc) + self._model_terms(x, cons)
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        self.solvers = solvers
        self.last_P: np.ndarray | None = None
        self.last: SolveResult = SolveResult(False, "not solved", "")
        self.stats = {"solves": 0, "fallback": 0, "failed": 0}

    def _model_terms(self, x, cons: list):
        """Further objective terms (and constraints appended to ``cons``) of a subclass; none here."""
        return 0

    def solve(self, xc: np.ndarray, g: np.ndarray, L: np.ndarray, delta: float, s_k: float = 1.0
              ) -> tuple[np.ndarray | None, SolveResult]:
        """The step from ``xc``: minimise ``g'x + 0.5 ||L (x - xc)||^2`` in the trust region ``delta``."""
        if self.kmax is not None:
            self.kmax.value = self.kp_max / s_k
        self.xc.value = xc
        self.g.value = g
        self.L.value = L
        self.Lxc.value = L @ xc
        self.delta.value = float(delta)
        self._set_model(xc)
        res = solve_problem(self.problem, self.solvers, accept_inaccurate=self.accept_inaccurate)
        self.stats["solves"] += 1
        if res.ok and res.solver != self.solvers[0]:
            self.stats["fallback"] += 1
        if not res.ok or self.P.value is None:
            self.stats["failed"] += 1
            return None, res
        Pv = 0.5 * (self.P.value + self.P.value.T)
        if not self.cone.check(Pv).ok:
            self.stats["failed"] += 1
            return None, SolveResult(False, f"{res.status} (failed the eigvalsh re-check)", res.solver)
        xv = np.array(self.x.value, dtype=float).ravel()
        # the coefficients are defined by P, so P_certificate Bc = Cc' holds to rounding
        xv[:self.lay.k] = self.cone.coefficients(Pv).reshape(-1, order="F")
        if self.lay.has_kp:
            Kv = 0.5 * (self.K.value + self.K.value.T)
            if not np.linalg.eigvalsh(Kv)[0] > 0.5 * self.cone.margin:
                return None, SolveResult(False, f"{res.status} (Kp failed the eigvalsh re-check)", res.solver)
            xv[self.lay.dim - len(self.lay.basis):] = [float(np.sum(E * Kv)) for E in self.lay.basis]
        self.last_P, self.last = Pv, res
        return xv, res

    def _set_model(self, xc: np.ndarray) -> None:
        """Set the parameters of :meth:`_model_terms` for a step from ``xc``; none here."""

    def project(self, x: np.ndarray, s_k: float = 1.0) -> tuple[np.ndarray | None, SolveResult]:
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


class H2Objective:
    """``f = J2^2`` and its exact gradient in the scaled coordinates of a layout."""

    def __init__(self, plant: GeneralizedPlant, lay: Layout):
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
class LevelResult:
    x: np.ndarray
    f: float
    history: list
    iterations: int
    kkt: float
    message: str
    P: np.ndarray | None
    solve: SolveResult
    lay: Layout
    seconds: float
    start: str = ""


def _model_factor(H: np.ndarray | None, d: int) -> np.ndarray:
    """``L`` with ``L'L`` the proximal metric: the Hessian floored to be positive definite, or ``I``."""
    if H is None:
        return np.eye(d)
    lam, V = np.linalg.eigh(H)
    floor = 1e-8 * max(float(np.abs(lam).max(initial=0.0)), 1e-12)
    return np.sqrt(np.maximum(lam, floor))[:, None] * V.T


def _escape(obj: H2Objective, step: Step, x: np.ndarray, f: float, kkt_tol: float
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


def run_level(obj: H2Objective, step: Step, x0: np.ndarray, P0: np.ndarray | None, *, max_iter: int,
               kkt_tol: float, model: str, delta0: float = 0.2, max_escapes: int = 3) -> LevelResult:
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
    return LevelResult(x, f, history, it, kkt, message, P, last, obj.lay, time.perf_counter() - t0)
