"""The SQP driver: one SLSQP run of ``J2`` over a parameterization, with the instability penalty."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
from scipy.optimize import minimize

from ...parameterizations import Parameterization, StateSpaceError, j2_and_gradient
from ...plant import GeneralizedPlant

__all__ = ['UnstableStart', 'PENALTY', 'SQPSettings', 'OptimizationRun', 'optimize', 'try_optimize', 'best_run', 'perturbations', 'settings_for']


class UnstableStart(ValueError):
    """The starting point of :func:`optimize` gives an unstable closed loop."""


#: The scale of the unstable-evaluation penalty (objective normalised to 1 at the start).
PENALTY = 1e6


@dataclass(frozen=True)
class SQPSettings:
    """Settings of one SLSQP run.

    Attributes
    ----------
    tol : float
        SLSQP's ``ftol`` on the normalised ``J2^2`` (default 1e-8, the paper's
        convergence tolerance).
    maxiter : int
        Iteration limit (default 500).
    """

    tol: float = 1e-8
    maxiter: int = 500

    def __post_init__(self) -> None:
        if not (np.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"tol must be a positive finite number, found {self.tol!r}")
        if isinstance(self.maxiter, bool) or not isinstance(self.maxiter, (int, np.integer)) or self.maxiter < 1:
            raise ValueError(f"maxiter must be an integer >= 1, found {self.maxiter!r}")


@dataclass(eq=False)
class OptimizationRun:
    """The outcome of :func:`optimize` from one starting point.

    Attributes
    ----------
    x : numpy.ndarray
        The final design vector (the best stable, feasible iterate).
    J2 : float
        Its closed-loop H2 norm.
    J2_start : float
        ``J2`` at the starting point.
    history : list of float
        ``J2`` at the accepted iterates.
    message : str
        SLSQP's message.
    nit, nfev, n_unstable : int
        Iterations, objective evaluations, and evaluations that hit the
        instability penalty.
    success : bool
        SLSQP's success flag.
    label : str
        The name of the starting point.
    """

    x: np.ndarray
    J2: float
    J2_start: float
    history: list[float] = field(default_factory=list)
    message: str = ""
    nit: int = 0
    nfev: int = 0
    n_unstable: int = 0
    success: bool = False
    label: str = ""

    def summary(self) -> dict[str, Any]:
        """A JSON-able summary (no design vector)."""
        return {"label": self.label, "J2_start": _f(self.J2_start), "J2": _f(self.J2), "nit": self.nit,
                "nfev": self.nfev, "n_unstable": self.n_unstable, "success": bool(self.success),
                "message": self.message}


def _f(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


class _Objective:
    """``J2^2 / f0`` in scaled coordinates ``x = D y``, with the instability penalty."""

    def __init__(self, plant: GeneralizedPlant, par: Parameterization, D: np.ndarray) -> None:
        self.plant, self.par, self.D = plant, par, D
        self.f0 = 1.0
        self.y_stable: np.ndarray | None = None
        self._key: bytes | None = None
        self._val: tuple[float, np.ndarray, float] = (np.nan, np.zeros(0), np.inf)
        self.nfev = 0
        self.n_unstable = 0

    def evaluate(self, y: np.ndarray) -> tuple[float, np.ndarray, float]:
        y = np.asarray(y, dtype=float)
        key = y.tobytes()
        if key == self._key:
            return self._val
        self.nfev += 1
        J2 = np.inf
        if np.all(np.isfinite(y)):
            try:
                J2, g, _ = j2_and_gradient(self.plant, self.par, self.D * y)
            except (StateSpaceError, np.linalg.LinAlgError, ValueError, FloatingPointError):
                J2 = np.inf
        if np.isfinite(J2):
            val = (J2 * J2 / self.f0, g * self.D / self.f0, J2)
            self.y_stable = y.copy()
        else:
            self.n_unstable += 1
            ys = y if self.y_stable is None else self.y_stable
            d = np.where(np.isfinite(y), y - ys, 0.0)
            val = (PENALTY * (1.0 + float(d @ d)), 2.0 * PENALTY * d, np.inf)
        self._key, self._val = key, val
        return val

    def fun(self, y: np.ndarray) -> float:
        return self.evaluate(y)[0]

    def jac(self, y: np.ndarray) -> np.ndarray:
        return self.evaluate(y)[1]


def optimize(plant: GeneralizedPlant, par: Parameterization, x0: Any, *,
             settings: SQPSettings | None = None,
             linear_constraints: tuple[np.ndarray, np.ndarray] | None = None,
             constraints: Sequence[tuple[Callable[[np.ndarray], float], Callable[[np.ndarray], np.ndarray]]] = (),
             bounds: Sequence[tuple[float | None, float | None]] | None = None,
             label: str = "") -> OptimizationRun:
    """Minimise ``J2`` over ``par`` from ``x0`` by SLSQP with the exact gradient.

    Parameters
    ----------
    plant : GeneralizedPlant
    par : Parameterization
    x0 : array_like
        The starting design vector; it must give a stable closed loop.
    settings : SQPSettings, optional
    linear_constraints : (G, lo), optional
        Inequalities ``G @ x >= lo`` (the Ritz SPR grid constraints).
    constraints : sequence of (fun, jac), optional
        Further inequalities ``fun(x) >= 0`` with gradients ``jac(x)``
        (the exact Ritz SPR constraint).
    bounds : sequence of (lo, hi), optional
        Box bounds replacing ``par.bounds()`` (see :func:`kp_bounds`).
    label : str
        A name for the starting point (stored in the run).

    Returns
    -------
    OptimizationRun

    Raises
    ------
    UnstableStart
        If ``x0`` gives an unstable closed loop.

    Examples
    --------
    >>> import lmispr
    >>> from lmispr.parameterizations import RitzParameterization
    >>> plant = lmispr.plants.pinned_beam(example=1)
    >>> par = RitzParameterization(N=1, m=1, has_kp=False)
    >>> run = optimize(plant, par, par.pack(a=1.0, h=[1.0]), settings=SQPSettings(tol=1e-6))
    >>> run.J2 < run.J2_start
    True
    """
    settings = settings or SQPSettings()
    x0 = par.check(x0)
    box = par.bounds() if bounds is None else list(bounds)
    if len(box) != par.size:
        raise ValueError(f"bounds must have {par.size} entries (one per variable), found {len(box)}")
    x0 = np.clip(x0, [-np.inf if b[0] is None else b[0] for b in box], [np.inf if b[1] is None else b[1] for b in box])
    D = par.scales(x0)
    obj = _Objective(plant, par, D)
    y0 = x0 / D
    _, _, J2_start = obj.evaluate(y0)
    if not np.isfinite(J2_start):
        raise UnstableStart(f"the starting point {label!r} gives an unstable closed loop on plant {plant.name!r}")
    obj.f0 = J2_start ** 2
    obj._key = None
    scaled_box = [(None if lo is None else lo / d, None if hi is None else hi / d) for (lo, hi), d in zip(box, D)]
    cons: list[dict[str, Any]] = []
    G = lo = None
    if linear_constraints is not None:
        G, lo = linear_constraints
        Gy = np.asarray(G, dtype=float) * D[None, :]
        lo = np.asarray(lo, dtype=float)
        cons.append({"type": "ineq", "fun": lambda y, Gy=Gy, lo=lo: Gy @ y - lo, "jac": lambda y, Gy=Gy: Gy})
    for cf, cj in constraints:
        cons.append({"type": "ineq", "fun": lambda y, cf=cf: np.atleast_1d(cf(D * y)),
                     "jac": lambda y, cj=cj: np.atleast_2d(cj(D * y)) * D[None, :]})
    history = [J2_start]

    def feasible(y: np.ndarray) -> bool:
        x = D * y
        if G is not None and not np.all(np.asarray(G) @ x - lo >= -1e-10 * max(1.0, float(np.max(np.abs(lo))))):
            return False
        return all(np.all(np.atleast_1d(cf(x)) >= -1e-10) for cf, _ in constraints)

    best = {"y": y0.copy(), "J2": J2_start if feasible(y0) else np.inf}

    def callback(yk: np.ndarray) -> None:
        J2k = obj.evaluate(np.asarray(yk, dtype=float))[2]
        if np.isfinite(J2k):
            history.append(float(J2k))
            if J2k < best["J2"] and feasible(np.asarray(yk)):
                best["y"], best["J2"] = np.array(yk, dtype=float), float(J2k)

    with np.errstate(all="ignore"):
        res = minimize(obj.fun, y0, jac=obj.jac, method="SLSQP", bounds=scaled_box, constraints=cons,
                       callback=callback, options={"ftol": settings.tol, "maxiter": settings.maxiter})
    yf = np.asarray(res.x, dtype=float)
    J2f = obj.evaluate(yf)[2]
    if np.isfinite(J2f) and feasible(yf) and J2f <= best["J2"] * (1 + 1e-12):
        best["y"], best["J2"] = yf, float(J2f)
        if not history or history[-1] != J2f:
            history.append(float(J2f))
    return OptimizationRun(x=D * best["y"], J2=float(best["J2"]), J2_start=float(J2_start), history=history,
                           message=str(res.message), nit=int(getattr(res, "nit", 0)), nfev=obj.nfev,
                           n_unstable=obj.n_unstable, success=bool(res.success), label=label)


def perturbations(x: np.ndarray, par: Parameterization, rng: np.random.Generator, k: int,
                   sigma: float = 0.3) -> list[np.ndarray]:
    """``k`` random multiplicative (log-space) perturbations of ``x``, clipped to the bounds."""
    out = []
    D = par.scales(x)
    lo = np.array([-np.inf if b[0] is None else b[0] for b in par.bounds()])
    hi = np.array([np.inf if b[1] is None else b[1] for b in par.bounds()])
    for _ in range(k):
        out.append(np.clip(x + sigma * D * rng.standard_normal(x.size), lo, hi))
    return out


def try_optimize(plant: GeneralizedPlant, par: Parameterization, x0: np.ndarray, settings: SQPSettings, label: str,
         **kw: Any) -> OptimizationRun | None:
    try:
        return optimize(plant, par, x0, settings=settings, label=label, **kw)
    except UnstableStart:
        return None


def best_run(runs: Sequence[OptimizationRun]) -> OptimizationRun:
    ok = [r for r in runs if np.isfinite(r.J2)]
    if not ok:
        raise RuntimeError("every start failed")
    return min(ok, key=lambda r: r.J2)


def settings_for(quick: bool, tol: float | None, maxiter: int | None, default_tol: float = 1e-8) -> SQPSettings:
    return SQPSettings(tol=default_tol if tol is None else float(tol),
                       maxiter=(150 if quick else 500) if maxiter is None else int(maxiter))
