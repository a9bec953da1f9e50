"""Method ``paper-third-order``: the Marquez-Damaren third-order SPR controller (Sections 5.1, 6.1)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ...parameterizations import ThirdOrderParameterization
from ...plant import GeneralizedPlant
from ..result import DesignResult, require_square_plant
from .bounds import design_bounds
from .driver import best_run, perturbations, settings_for, try_optimize
from .finish import finish
from .seed import first_order_seed, kp_matrix

__all__ = ['design_third_order']


def _third_order_from_first(a: float, h1: float, w: float, zeta: float = 0.7) -> tuple[list[float], list[float]]:
    """``h1 (s^2 + 2 zeta w s + w^2) / ((s + a)(s^2 + 2 zeta w s + w^2))`` as (num, den)."""
    quad = np.array([1.0, 2.0 * zeta * w, w * w])
    den = np.polymul([1.0, a], quad)
    return list(h1 * quad), list(den)


def design_third_order(plant: GeneralizedPlant, *, quick: bool = False, seed: int = 0, certify: bool = True,
                       tol: float | None = None, maxiter: int | None = None, n_random: int | None = None,
                       kp_max: float | None = None, **certify_kwargs: Any) -> DesignResult:
    """Method ``paper-third-order``: Marquez-Damaren third-order SPR controller (Sections 5.1, 6.1).

    SISO: ``g(s) = (n2 s^2 + n1 s + n0) / (s^3 + a s^2 + b s + c)`` with
    the SPR numerator of Marquez and Damaren, and ``Kp > 0``. MIMO: one such
    block per channel on the diagonal (two for the paper's two-link arm) and
    ``Kp`` symmetric positive definite; the paper's tolerance ``1e-5``.
    See :class:`lmispr.parameterizations.ThirdOrderParameterization`.

    Parameters
    ----------
    plant : GeneralizedPlant
        Square (``m = p``); ``Kp`` is designed when the plant has ``Cp``.
    quick : bool
        One start and at most 150 iterations.
    seed : int
        Seeds the random perturbation starts.
    certify : bool
        Certify the final controller with ``certify_spr`` (default True).
    tol, maxiter : optional
        SLSQP ``ftol`` (default 1e-8 SISO, 1e-5 MIMO) and iteration limit.
    n_random : int, optional
        Random perturbation starts (default 2; 0 if ``quick``).
    kp_max : float, optional
        Upper bound on ``Kp`` (SISO; its ``L D L'`` pivots for MIMO, see
        :func:`kp_bounds`). Default None: ``Kp`` is free, as in the paper.
    **certify_kwargs
        Passed to ``certify_spr``.

    Notes
    -----
    Starts (all from the first-order seed ``h1 / (s + a)`` and its ``Kp``,
    see :func:`first_order_seed`): the seed times a cancelling second-order
    factor ``(s^2 + 1.4 w s + w^2) / (s^2 + 1.4 w s + w^2)`` with ``w = 3 a``
    and ``w = a / 3`` (both exactly the seed's ``J2``), then ``n_random``
    log-space perturbations (sigma 0.3) of the first.

    Examples
    --------
    >>> import lmispr
    >>> r = design_third_order(lmispr.plants.pinned_beam(example=1), quick=True, certify=False)
    >>> r.method, r.order
    ('paper-third-order', 3)
    """
    t0 = time.perf_counter()
    plant = require_square_plant(plant, "paper-third-order")
    m = plant.m
    has_kp = plant.Cp is not None
    settings = settings_for(quick, tol, maxiter, 1e-8 if m == 1 else 1e-5)
    rng = np.random.default_rng(seed)
    seeds = first_order_seed(plant, quick=quick, kp_max=kp_max)
    s0 = seeds[0]
    par = ThirdOrderParameterization(m=m, has_kp=has_kp)
    box = design_bounds(par, plant, kp_max)
    Kp0 = kp_matrix(s0.Kp, m)
    starts: list[tuple[str, np.ndarray]] = []
    for fac in ((3.0,) if quick else (3.0, 1.0 / 3.0)):
        num, den = _third_order_from_first(s0.a, s0.h1, fac * s0.a)
        starts.append((f"first-order seed x cancelling pair at {fac:.3g} a", par.pack_transfer_functions([(num, den)] * m, Kp=Kp0)))
    n_random = (0 if quick else 2) if n_random is None else int(n_random)
    for i, xp in enumerate(perturbations(starts[0][1], par, rng, n_random)):
        starts.append((f"perturbation {i + 1} (seed {seed})", xp))
    runs = [r for r in (try_optimize(plant, par, x0, settings, lab, bounds=box) for lab, x0 in starts) if r is not None]
    best = best_run(runs)
    info = {"parameterization": repr(par), "tol": settings.tol, "maxiter": settings.maxiter, "kp_max": kp_max,
            "seed": {"a": s0.a, "h1": s0.h1, "Kp": s0.Kp, "J2": s0.J2}, "quick": quick}
    return finish("paper-third-order", plant, par, best, started=t0, certify=certify, info=info, runs=runs,
                   certify_kwargs=certify_kwargs)
