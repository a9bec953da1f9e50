"""The first-order seed ``h1 / (s + a)`` (with ``Kp I``) from which every paper design starts."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...h2 import h2_norm
from ...parameterizations import Parameterization, RitzParameterization
from ...plant import GeneralizedPlant
from ..result import NotApplicable
from .bounds import design_bounds, plant_scales
from .driver import SQPSettings, optimize

__all__ = ['Seed', 'first_order_seed', 'kp_matrix']


@dataclass(frozen=True)
class Seed:
    a: float
    h1: float
    Kp: float | None
    J2: float
    label: str


def first_order_seed(plant: GeneralizedPlant, *, quick: bool = False, n_best: int | None = None,
                     settings: SQPSettings | None = None, kp_max: float | None = None) -> list[Seed]:
    """Optimised first-order SPR controllers ``h1 / (s + a)`` (with ``Kp I``) to seed every design.

    A log grid over ``a = w_ref 10^[-2, 2]``, the DC gain
    ``h1 / a = d_ref 10^[-3, 1]`` and ``Kp = k_ref 10^[-3, 1]`` (9 points per
    axis, 5 if ``quick``; see ``plant_scales``) is evaluated, and the
    ``n_best`` best stable grid points that are not neighbours of a better
    one (default 3, 1 if ``quick``) are polished by SLSQP over
    ``(log a, h1, log Kp)`` with ``G = h1/(s + a) I`` and ``Kp = k I``
    (SPR: ``h1 >= 0`` is a bound), with ``Kp <= kp_max`` if given.

    Returns
    -------
    list
        Seeds with fields ``a, h1, Kp, J2, label``, best first.

    Raises
    ------
    NotApplicable
        If no grid point gives a stable closed loop.
    """
    sc = plant_scales(plant)
    npts = 5 if quick else 9
    n_best = (1 if quick else 3) if n_best is None else int(n_best)
    m = plant.m
    has_kp = plant.Cp is not None
    ga = sc["w_ref"] * np.logspace(-2, 2, npts)
    gd = sc["d_ref"] * np.logspace(-3, 1, npts)
    gk = sc["k_ref"] * np.logspace(-3, 1, npts) if has_kp else np.array([np.nan])
    if has_kp and kp_max is not None:
        gk = gk[gk <= kp_max] if np.any(gk <= kp_max) else np.array([float(kp_max)])
    I = np.eye(m)
    vals = np.full((ga.size, gd.size, gk.size), np.inf)
    for i, a in enumerate(ga):
        Ac, Bc = -a * I, I
        for j, d in enumerate(gd):
            Cc = d * a * I
            for k, kp in enumerate(gk):
                vals[i, j, k] = h2_norm(plant, (Ac, Bc, Cc), kp * I if has_kp else None)
    if not np.any(np.isfinite(vals)):
        raise NotApplicable(f"no first-order SPR controller h1/(s+a) in the seed grid stabilises plant {plant.name!r} "
                            f"(is the plant passive?)")
    order = np.argsort(vals, axis=None)
    picked: list[tuple[int, int, int]] = []
    for flat in order:
        idx = np.unravel_index(flat, vals.shape)
        if not np.isfinite(vals[idx]):
            break
        if all(max(abs(int(u) - int(v)) for u, v in zip(idx, p)) > 1 for p in picked):
            picked.append(tuple(int(t) for t in idx))
        if len(picked) >= n_best:
            break
    par = RitzParameterization(N=1, m=1, has_kp=has_kp)
    par_m = _ScalarFirstOrder(par, m)
    seeds = []
    settings = settings or SQPSettings(tol=1e-10, maxiter=100 if quick else 300)
    box = design_bounds(par_m, plant, kp_max)
    box[1] = (0.0, None)
    for (i, j, k) in picked:
        a, h1 = ga[i], gd[j] * ga[i]
        x0 = par.pack(a=a, h=[h1], Kp=gk[k] if has_kp else None)
        lab = f"grid(a={a:.3g}, h1={h1:.3g}" + (f", Kp={gk[k]:.3g})" if has_kp else ")")
        run = optimize(plant, par_m, x0, settings=settings, bounds=box, label=lab)
        u = par.unpack(run.x)
        seeds.append(Seed(a=u["a"], h1=u["h"][0], Kp=u["Kp"], J2=run.J2, label=run.label))
    seeds.sort(key=lambda s: s.J2)
    return seeds


class _ScalarFirstOrder(Parameterization):
    """``h1 / (s + a) I_m`` with ``Kp = k I_m``: the seed family (3 variables at most)."""

    def __init__(self, par: RitzParameterization, m: int) -> None:
        self.base, self.m, self.has_kp = par, m, par.has_kp
        self.size, self.names = par.size, par.names

    @property
    def order(self) -> int:
        return self.m

    def bounds(self):
        return self.base.bounds()

    def scales(self, x):
        return self.base.scales(x)

    def controller(self, x):
        pt = self.base.controller(x)
        I = np.eye(self.m)
        return type(pt)(np.kron(pt.Ac, I), np.kron(pt.Bc, I), np.kron(pt.Cc, I),
                        None if pt.Kp is None else float(pt.Kp[0, 0]) * I)

    def jacobian(self, x):
        J = self.base.jacobian(x)
        I = np.eye(self.m)

        def k(M):
            return None if M is None else np.stack([np.kron(M[:, :, i], I) for i in range(M.shape[2])], axis=2)

        return type(J)(k(J.Ac), k(J.Bc), k(J.Cc), k(J.Kp))


def kp_matrix(kp: Any, m: int) -> Any:
    if kp is None:
        return None
    return np.asarray(kp, dtype=float) if np.ndim(kp) else float(kp) * np.eye(m)
