"""Method ``convex-ritz-approx``: the optimal SPR Ritz approximation of the H2-optimal controller."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ...h2 import h2_norm
from ...plant import GeneralizedPlant
from ..reduction import reducible_design
from ..result import DesignResult, NotApplicable, make_result, require_square_plant
from ._options import check_options, check_order, check_positive, check_solvers
from .._solve import SolveResult, solve_problem
from .approx_objective import ApproxObjective, Reference, as_reference
from .poles import check_grid, default_pole_grid
from .spr_set import DEFAULT_MARGIN, RitzSPRSet, coefficients_info, design_certificate, ritz_controller

__all__ = ['design_convex_ritz_approx', 'Approximation', 'APPROX_OPTIONS', 'approx_context']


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
              ) -> tuple[np.ndarray | None, SolveResult]:
        s = a * scale
        norm = max(r0, np.finfo(float).tiny)
        self.F.value = _psd_factor(G * (s * s / norm))
        self.c.value = c * (s / norm)
        res = solve_problem(self.problem, self.solvers)
        if not res.ok or self.P.value is None:
            return None, res
        Pv = 0.5 * (self.P.value + self.P.value.T)
        if not self.cone.check(Pv).ok:
            return None, SolveResult(False, f"{res.status} (failed the eigvalsh re-check)", res.solver)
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
    solve: SolveResult | None = None


class Approximation:
    """The SPR approximation of ``K_ref`` with the pole search, for any order."""

    def __init__(self, plant: GeneralizedPlant, ref: Reference, *, weight: str, evaluation: str, n_grid: int,
                 margin: float, solvers: tuple[str, ...]):
        self.plant, self.ref = plant, ref
        self.objective = ApproxObjective(plant, ref, weight, evaluation, n_grid)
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
        Kja = self.objective.vecK.freqresp(np.array([a]))[0]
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


def approx_context(plant: GeneralizedPlant, opt: Mapping[str, Any], margin: float,
                    solvers: tuple[str, ...]) -> Approximation:
    ref = as_reference(opt["reference"], plant)
    return Approximation(plant, ref, weight=opt["weight"], evaluation=opt["evaluation"], n_grid=opt["n_grid"],
                          margin=margin, solvers=solvers)


APPROX_OPTIONS: dict[str, Any] = {
    "weight": "closed-loop", "reference": None, "evaluation": "auto", "n_grid": 3000, "a": None,
    "a_grid": None, "a_tol": 1e-3, "margin": DEFAULT_MARGIN, "solver": "CLARABEL", "fallback": "SCS",
    "certify": True,
}


@reducible_design(1e-5, full_only=("reference",))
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
        ``design_model`` : {"auto", "full", "reduced"}, int or DesignModel
            The design model (:func:`lmispr.design.reduction.resolve_design_model`).
            ``"auto"`` (default) designs on a modal truncation when the plant
            has more than 30 states and a model of at most 40 states meets
            ``design_tol``; the controller is then evaluated (``J2``) and
            certified on the full plant, and ``info["design_model"]`` records
            the model. ``"full"`` designs on the plant itself. A given
            ``reference`` is a controller of the full plant, so it implies
            ``"full"``.
        ``design_tol`` : float, optional
            The relative LQG loss on the full plant allowed for the design
            model (default 1e-5).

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
    opt = check_options(options, APPROX_OPTIONS, method)
    N = check_order(3 if quick else 8) if N is None else check_order(N)
    margin = check_positive(opt["margin"], "margin")
    solvers = check_solvers(opt["solver"], opt["fallback"])
    a_tol = check_positive(opt["a_tol"], "a_tol") * (10.0 if quick else 1.0)
    fixed_a = None if opt["a"] is None else check_positive(opt["a"], "a")
    grid = default_pole_grid(plant, quick) if opt["a_grid"] is None else check_grid(opt["a_grid"])
    ctx = approx_context(plant, opt, margin, solvers)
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
        "lmi_certificate": design_certificate(cone, best.P, best.a, best.scale, best.Cc, best.solve.solver,
                                               best.solve.status),
    }
    info.update(coefficients_info(best.Cc, plant.m))
    history = [float(h) for h in np.minimum.accumulate([p.J2 for p in pts]) if np.isfinite(h)]
    return make_result(method, plant, ritz_controller(best.a, best.Cc), ctx.ref.Kp, family="convex",
                       history=history, started=t0, info=info, certify=opt["certify"],
                       message=f"SPR approximation of the {ctx.ref.method} controller, N = {N}, a = {best.a:.6g}")
