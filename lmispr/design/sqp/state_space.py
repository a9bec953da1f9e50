"""Method ``paper-state-space``: the full-order KYP-constructed SPR controller (Sections 5.3, 6.3)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ...h2 import h2_norm
from ...parameterizations import StateSpaceError, StateSpaceParameterization
from ...plant import GeneralizedPlant
from ..reduction import reducible_design
from ..result import DesignResult, NotApplicable, require_square_plant
from .bounds import kp_bounds
from .driver import best_run, perturbations, settings_for, try_optimize
from .finish import finish
from .seed import first_order_seed, kp_matrix

__all__ = ['design_state_space']


def _state_space_start(plant: GeneralizedPlant, par: StateSpaceParameterization, Kp0: Any,
                       q_factor: float = 1.0) -> tuple[np.ndarray, float]:
    """``Q = q_factor diag(C1'C1)`` (floored), ``R = diag(D12'D12)``, ``Qc = alpha I`` with the best ``alpha``."""
    qd = np.diag(plant.C1.T @ plant.C1).copy()
    floor = 1e-3 * max(float(np.max(qd)), 1e-12)
    qd = q_factor * np.maximum(qd, floor)
    rd = np.maximum(np.diag(plant.D12.T @ plant.D12), 1e-12)
    best = (np.inf, None)
    for alpha in np.logspace(-8, 8, 33):
        x = par.pack(Q=qd, R=rd, Qc=alpha, Kp=Kp0)
        try:
            pt = par.controller(x)
            J2 = h2_norm(plant, pt.controller, pt.Kp)
        except (StateSpaceError, np.linalg.LinAlgError, ValueError):
            continue
        if J2 < best[0]:
            best = (J2, x)
    if best[1] is None:
        raise NotApplicable(f"paper-state-space: no Qc = alpha I (alpha in 1e-8..1e8) stabilises plant {plant.name!r} "
                            f"with the H2 weights Q = diag(C1'C1), R = D12'D12")
    return best[1], best[0]


@reducible_design(1e-5)
def design_state_space(plant: GeneralizedPlant, *, quick: bool = False, seed: int = 0, certify: bool = True,
                       tol: float | None = None, maxiter: int | None = None, n_random: int | None = None,
                       kp_max: float | None = None, **certify_kwargs: Any) -> DesignResult:
    """Method ``paper-state-space``: the full-order KYP-constructed SPR controller (Sections 5.3, 6.3).

    ``Kc = R^-1 B2' X`` from the Riccati equation with diagonal ``Q, R`` on
    the prewrapped plant, ``Ac = A - B2 Kp Cp - B2 Kc``, ``Pc`` from
    ``Pc Ac + Ac' Pc = -Qc`` (``Qc`` diagonal), ``Bc = Pc^-1 Kc'``,
    ``Cc = Kc``. Design variables ``diag Q, diag R, diag Qc, Kp`` (all
    positive by logarithms, ``Kp`` SPD); the gradient goes through the
    Riccati and Lyapunov equations by their adjoints
    (:class:`lmispr.parameterizations.StateSpaceParameterization`).

    Parameters
    ----------
    plant : GeneralizedPlant
        Square (``m = p``).
    quick : bool
        One start and at most 150 iterations.
    seed : int
        Seeds the random perturbation starts.
    certify : bool
        Certify the final controller (default True).
    tol, maxiter : optional
        SLSQP ``ftol`` (default 1e-8) and iteration limit.
    n_random : int, optional
        Random perturbation starts (default 1; 0 if ``quick``).
    kp_max : float, optional
        Upper bound on ``Kp`` (SISO; its ``L D L'`` pivots for MIMO, see
        :func:`kp_bounds`). Default None: ``Kp`` is free, as in the paper.
    design_model, design_tol
        The design model and its LQG-loss tolerance (default ``"auto"`` and
        1e-5; see :func:`lmispr.design.reduction.reducible_design`): above 30
        states the design runs on a modal model of at most 40 states and the
        controller, of order twice its number of modes, is evaluated and
        certified on the full plant.

    Notes
    -----
    The problem is strongly multimodal (on the single-link arm, SLSQP from
    different weights ends in local minima spread over 15 % of ``J2``), so
    the starts form a small grid: ``Q = f diag(C1'C1)`` (entries floored at
    1e-3 of the largest) with ``f in {1, 100}``, ``R = diag(D12'D12)``,
    ``Kp = k Kp_seed`` with ``k in {1, 10}`` (SISO) or ``{1, 3, 10, 30}``
    (MIMO, whose time budget is larger; ``Kp_seed`` from
    :func:`first_order_seed`; no ``Kp`` without ``Cp``), and for each
    ``Qc = alpha I`` with the best ``alpha`` on a log grid ``1e-8..1e8``;
    then ``n_random`` log-space perturbations (sigma 0.3) of the first.
    ``quick`` uses only ``f = 1, k = 1``.

    Examples
    --------
    >>> import lmispr
    >>> r = design_state_space(lmispr.plants.pinned_beam(example=1), quick=True, certify=False)
    >>> r.method, r.order
    ('paper-state-space', 10)
    """
    t0 = time.perf_counter()
    plant = require_square_plant(plant, "paper-state-space")
    m = plant.m
    settings = settings_for(quick, tol, maxiter)
    rng = np.random.default_rng(seed)
    par = StateSpaceParameterization(plant)
    box = kp_bounds(par, kp_max)
    Kp_seed = None
    seed_info: dict[str, Any] = {}
    if plant.Cp is not None:
        s0 = first_order_seed(plant, quick=True, kp_max=kp_max)[0]
        Kp_seed = kp_matrix(s0.Kp, m)
        seed_info = {"a": s0.a, "h1": s0.h1, "Kp": s0.Kp, "J2": s0.J2}
    kfacs = (1.0,) if (quick or Kp_seed is None) else ((1.0, 10.0) if m == 1 else (1.0, 3.0, 10.0, 30.0))
    qfacs = (1.0,) if quick else (1.0, 100.0)
    starts: list[tuple[str, np.ndarray]] = []
    for kf in kfacs:
        Kp0 = None if Kp_seed is None else kf * np.asarray(Kp_seed)
        if Kp0 is not None and kp_max is not None:
            Kp0 = Kp0 * min(1.0, kp_max / float(np.max(np.diag(Kp0))))
        for qf in qfacs:
            try:
                x0, _ = _state_space_start(plant, par, Kp0, qf)
            except NotApplicable:
                continue
            lab = f"Q = {qf:g} diag(C1'C1), R = D12'D12, best Qc = alpha I" + ("" if Kp0 is None else f", Kp = {kf:g} Kp_seed")
            starts.append((lab, x0))
    if not starts:
        raise NotApplicable(f"paper-state-space: no starting weights Q = f diag(C1'C1), R = D12'D12, Qc = alpha I "
                            f"give a stable closed loop on plant {plant.name!r}")
    n_random = (0 if quick else 1) if n_random is None else int(n_random)
    for i, xp in enumerate(perturbations(starts[0][1], par, rng, n_random)):
        starts.append((f"perturbation {i + 1} of the first start (seed {seed})", xp))
    runs = [r for r in (try_optimize(plant, par, x0, settings, lab, bounds=box) for lab, x0 in starts) if r is not None]
    best = best_run(runs)
    info = {"parameterization": repr(par), "tol": settings.tol, "maxiter": settings.maxiter, "quick": quick,
            "kp_max": kp_max, "seed": seed_info, "balancing": par.t.tolist(),
            "kyp_matrix": par.kyp_matrix(best.x).tolist()}
    return finish("paper-state-space", plant, par, best, started=t0, certify=certify, info=info, runs=runs,
                   certify_kwargs=certify_kwargs)
