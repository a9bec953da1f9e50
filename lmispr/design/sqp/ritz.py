"""Method ``paper-ritz``: the variable-order Ritz SPR controller with the design-space expansion (Sections 5.2, 6.2)."""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

from ...h2 import h2_norm
from ...parameterizations import RitzParameterization, ritz_frequency_grid, ritz_spr_basis, ritz_spr_minimum
from ...plant import GeneralizedPlant
from ..result import DesignResult, require_square_plant
from .bounds import design_bounds
from .driver import OptimizationRun, SQPSettings, best_run, settings_for, try_optimize
from .finish import finish
from .seed import first_order_seed, kp_matrix

__all__ = ['design_ritz', 'ritz_evolution_table', 'exact_spr_constraint']


def exact_spr_constraint(par: RitzParameterization, scale: float, margin: float
                         ) -> tuple[Callable[[np.ndarray], float], Callable[[np.ndarray], np.ndarray]]:
    """``(fun, jac)`` of the exact SPR constraint ``min_w a (1 + (w/a)^2) Re g(jw) / scale - margin >= 0``.

    The minimum over all frequencies is that of a polynomial on ``[-1, 1]``
    (:func:`lmispr.parameterizations.ritz_spr_minimum`); its gradient is the
    Danskin gradient ``psi(nu*) / scale`` at the minimiser.
    """
    hs = par.h_slice

    def exact(x: np.ndarray) -> float:
        return ritz_spr_minimum(x[hs])[0] / scale - margin

    def exact_jac(x: np.ndarray) -> np.ndarray:
        _, nu_star = ritz_spr_minimum(x[hs])
        J = np.zeros(par.size)
        J[hs] = ritz_spr_basis(par.N, [nu_star])[0] / scale
        return J

    return exact, exact_jac


def _ritz_stage(plant: GeneralizedPlant, par: RitzParameterization, x0: np.ndarray, settings: SQPSettings,
                nu: np.ndarray, margin: float, label: str, max_exchange: int,
                kp_max: float | None = None) -> tuple[OptimizationRun, dict[str, Any]]:
    """One Ritz optimisation: the grid constraints, the exact constraint and the exchange safeguard."""
    scale = max(float(np.max(np.abs(x0[par.h_slice]))), 1e-300)
    grid = np.unique(np.concatenate([[0.0], nu, [np.inf]]))
    exact, exact_jac = exact_spr_constraint(par, scale, margin)
    added: list[float] = []
    run = None
    x = x0
    for _ in range(max_exchange + 1):
        _, G = par.spr_constraints(x, grid, scale)
        lo = np.full(G.shape[0], margin)
        r = try_optimize(plant, par, x, settings, label, linear_constraints=(G, lo), constraints=[(exact, exact_jac)],
                 bounds=design_bounds(par, plant, kp_max))
        if r is None:
            break
        run, x = r, r.x
        qmin, w_min = par.spr_minimum(x)
        if qmin >= 0.5 * margin * scale:
            break
        nu_min = w_min / float(np.exp(x[0]))
        added.append(nu_min)
        grid = np.unique(np.concatenate([grid, [nu_min]]))
    if run is None:
        raise RuntimeError(f"the Ritz stage {label!r} could not start")
    qmin, w_min = par.spr_minimum(run.x)
    return run, {"grid_points": int(grid.size), "exchange_points": added, "qmin_relative": qmin / scale,
                 "w_at_qmin": w_min}


def design_ritz(plant: GeneralizedPlant, *, n_max: int = 5, quick: bool = False, seed: int = 0,
                certify: bool = True, tol: float | None = None, maxiter: int | None = None,
                points_per_decade: int = 20, band: tuple[float, float] = (1e-4, 1e4), spr_margin: float = 1e-5,
                max_exchange: int = 5, escape: float = 0.05, kp_max: float | None = None,
                **certify_kwargs: Any) -> DesignResult:
    """Method ``paper-ritz``: the variable-order Ritz SPR controller (Sections 5.2, 6.2).

    ``G(s) = g(s) Z`` with ``g(s) = sum_n h_n (s - a)^(n-1) / (s + a)^n``
    (``Z = 1`` SISO; ``Z`` SPD with ``Z_11 = 1`` MIMO) and ``Kp`` SPD. The
    design space is expanded as in the paper: ``n = 1`` is optimised first,
    then order ``n + 1`` starts from the optimum of order ``n`` with
    ``h_{n+1} = 1e-14``, up to ``n_max``, so ``J2`` cannot increase with ``n``.

    That start is, however, a stationary point of the order-``n + 1``
    problem whenever the SPR constraint is inactive: ``phi_{n+1} = phi_n -
    2 a (s - a)^(n-1) / (s + a)^(n+1)`` lies in the span of
    ``phi_1..phi_n`` and ``dg/da``, so ``dJ2/dh_{n+1}`` is a combination of
    the vanishing ``dJ2/dh_k`` and ``dJ2/da``, and a gradient method does
    not leave it. Each stage therefore also starts from
    ``h_{n+1} = +escape max|h|`` and ``-escape max|h|`` (only ``+`` if
    ``quick``), and keeps the best SPR result that does not increase ``J2``.

    SPR constraint: ``Re g(jw) > 0`` at ``points_per_decade`` log-spaced
    points per decade of ``w / a`` in ``band`` (default 20 points per decade
    on ``[1e-4, 1e4]``, 161 points; see
    :func:`lmispr.parameterizations.ritz_frequency_grid`), written in the
    well-scaled form ``a (1 + (w/a)^2) Re g(jw) / max|h| >= spr_margin``,
    plus the two end points ``w = 0`` and ``w = inf`` (the DC value and
    ``lim w^2 Re g``, so condition 3 of Definition 1 holds strictly). These
    constraints are linear in ``h``. On top of the paper's grid, one exact
    constraint ``min_w a (1 + (w/a)^2) Re g(jw) / max|h| >= spr_margin``
    is imposed: the minimum over *all* frequencies of a polynomial on
    ``[-1, 1]`` (:func:`lmispr.parameterizations.ritz_spr_minimum`), with
    its Danskin gradient. It keeps the optimum SPR between grid points when
    the constraint is active (it touches near the first flexible mode on the
    single-link arm). As a safeguard, if the exact minimum still violates the
    margin after a solve, that frequency joins the grid and the stage is
    solved again (at most ``max_exchange`` times).

    Parameters
    ----------
    plant : GeneralizedPlant
        Square (``m = p``).
    n_max : int
        The final number of Ritz terms (default 5, as in the paper).
    quick : bool
        One first-order start and at most 150 iterations per stage.
    seed : int
        Unused by the continuation (which is deterministic); accepted for the
        uniform interface.
    certify : bool
        Certify the final controller (default True).
    tol, maxiter : optional
        SLSQP ``ftol`` (default 1e-8) and iteration limit per stage.
    points_per_decade, band, spr_margin, max_exchange
        The SPR constraint set, as above.
    escape : float
        The relative size of the extra ``h_{n+1}`` starts (default 0.05).
    kp_max : float, optional
        Upper bound on ``Kp`` (SISO; its ``L D L'`` pivots for MIMO, see
        :func:`kp_bounds`). Default None: ``Kp`` is free, as in the paper.

    Returns
    -------
    DesignResult
        The ``n_max`` design; ``info["evolution"]`` lists, for each ``n``,
        ``{"n", "J2", "Kp", "a", "h", "Z", "qmin_relative", "seconds"}``
        (see :func:`ritz_evolution_table`).

    Examples
    --------
    >>> import lmispr
    >>> r = design_ritz(lmispr.plants.pinned_beam(example=1), n_max=2, quick=True, certify=False)
    >>> [e["n"] for e in r.info["evolution"]]
    [1, 2]
    >>> r.info["evolution"][1]["J2"] <= r.info["evolution"][0]["J2"]
    True
    """
    t0 = time.perf_counter()
    del seed
    plant = require_square_plant(plant, "paper-ritz")
    if isinstance(n_max, bool) or not isinstance(n_max, (int, np.integer)) or n_max < 1:
        raise ValueError(f"n_max must be an integer >= 1, found {n_max!r}")
    if not (np.isfinite(spr_margin) and spr_margin > 0):
        raise ValueError(f"spr_margin must be a positive finite number, found {spr_margin!r}")
    m = plant.m
    has_kp = plant.Cp is not None
    settings = settings_for(quick, tol, maxiter)
    nu = ritz_frequency_grid(points_per_decade, band)
    seeds = first_order_seed(plant, quick=quick, kp_max=kp_max)
    par = RitzParameterization(N=1, m=m, has_kp=has_kp)
    runs1, diag1 = [], []
    for s in seeds:
        x0 = par.pack(a=s.a, h=[s.h1], Z=np.eye(m) if m > 1 else None, Kp=kp_matrix(s.Kp, m))
        try:
            r, d = _ritz_stage(plant, par, x0, settings, nu, spr_margin, f"n=1 from {s.label}", max_exchange, kp_max)
        except RuntimeError:
            continue
        runs1.append(r)
        diag1.append(d)
    best = best_run(runs1)
    diag = diag1[next(i for i, r in enumerate(runs1) if r is best)]
    all_runs = list(runs1)
    stage_best = [best]
    evolution = [_evolution_row(par, best, diag, time.perf_counter() - t0)]
    x = best.x
    for N in range(2, int(n_max) + 1):
        par_prev = par
        par = RitzParameterization(N=N, m=m, has_kp=has_kp)
        x0 = par_prev.extend(x, 1e-14)
        pt0 = par.controller(x0)
        J2_0 = h2_norm(plant, pt0.controller, pt0.Kp)
        hscale = float(np.max(np.abs(x[par_prev.h_slice])))
        cands = [(f"n={N} from n={N - 1}, h{N} = 1e-14", x0)]
        for sgn in ((1.0,) if quick else (1.0, -1.0)):
            cands.append((f"n={N} from n={N - 1}, h{N} = {sgn * escape:+g} max|h|",
                          par_prev.extend(x, sgn * escape * hscale)))
        stage: list[tuple[OptimizationRun, dict[str, Any]]] = []
        for lab, xs in cands:
            try:
                stage.append(_ritz_stage(plant, par, xs, settings, nu, spr_margin, lab, max_exchange, kp_max))
            except RuntimeError:
                continue
        stage = [(r, d) for r, d in stage if np.isfinite(r.J2) and d["qmin_relative"] > 0]
        all_runs.extend(r for r, _ in stage)
        if stage and min(r.J2 for r, _ in stage) <= J2_0:
            r, d = min(stage, key=lambda rd: rd[0].J2)
        else:
            r = OptimizationRun(x=x0, J2=J2_0, J2_start=J2_0, history=[J2_0], message="kept the n-1 optimum",
                                label=f"n={N}: kept the n={N - 1} optimum")
            qmin, w_min = par.spr_minimum(x0)
            d = {"qmin_relative": qmin / max(hscale, 1e-300), "w_at_qmin": w_min}
        stage_best.append(r)
        best, x = r, r.x
        evolution.append(_evolution_row(par, r, d, time.perf_counter() - t0))
    info = {"parameterization": repr(par), "tol": settings.tol, "maxiter": settings.maxiter, "quick": quick,
            "evolution": evolution, "n_max": int(n_max), "kp_max": kp_max,
            "spr_constraint": {"points_per_decade": int(points_per_decade), "band_w_over_a": [float(b) for b in band],
                               "n_points": int(nu.size) + 2, "margin": float(spr_margin),
                               "band_rad_s": [float(band[0] * np.exp(x[0])), float(band[1] * np.exp(x[0]))]},
            "seeds": [{"a": s.a, "h1": s.h1, "Kp": s.Kp, "J2": s.J2} for s in seeds]}
    # The history of the continuation: the best run of every stage.
    history = [h for r in stage_best for h in r.history]
    return finish("paper-ritz", plant, par, best, started=t0, certify=certify, info=info, runs=all_runs,
                   certify_kwargs=certify_kwargs, history=history, fallback=False)


def _evolution_row(par: RitzParameterization, run: OptimizationRun, d: dict[str, Any], seconds: float) -> dict[str, Any]:
    u = par.unpack(run.x)
    return {"n": par.N, "J2": float(run.J2), "Kp": u["Kp"], "a": u["a"], "h": u["h"], "Z": u["Z"],
            "qmin_relative": float(d.get("qmin_relative", np.nan)), "seconds": float(seconds),
            "exchange_points": list(d.get("exchange_points", []))}


def ritz_evolution_table(result: DesignResult) -> "Any":
    """The Ritz design-space expansion as a DataFrame (the shape of the paper's Tables 2 and 4).

    Columns ``plant, n, J2, Kp, a, h1..h<n_max>``; for MIMO designs also
    ``Z11, Z12, Z22`` (``Z_ij`` for every ``i <= j``) and ``Kp11, Kp12, Kp22``,
    with ``Kp`` then holding the nested list. Missing ``h`` are NaN.

    Examples
    --------
    >>> import lmispr
    >>> r = design_ritz(lmispr.plants.pinned_beam(example=1), n_max=2, quick=True, certify=False)
    >>> list(ritz_evolution_table(r).columns)
    ['plant', 'n', 'J2', 'Kp', 'a', 'h1', 'h2']
    """
    import pandas as pd

    evo = result.info.get("evolution") if isinstance(result.info, dict) or hasattr(result.info, "get") else None
    if not evo:
        raise ValueError(f"result must come from design_ritz (info['evolution'] missing), found method {result.method!r}")
    n_max = max(int(e["n"]) for e in evo)
    rows = []
    for e in evo:
        row: dict[str, Any] = {"plant": result.plant, "n": int(e["n"]), "J2": float(e["J2"]), "Kp": e["Kp"],
                               "a": float(e["a"])}
        for k in range(n_max):
            row[f"h{k + 1}"] = float(e["h"][k]) if k < len(e["h"]) else np.nan
        if e.get("Z") is not None:
            Z = np.asarray(e["Z"])
            for i in range(Z.shape[0]):
                for j in range(i, Z.shape[0]):
                    row[f"Z{i + 1}{j + 1}"] = float(Z[i, j])
        if e["Kp"] is not None and np.ndim(e["Kp"]) == 2:
            K = np.asarray(e["Kp"])
            for i in range(K.shape[0]):
                for j in range(i, K.shape[0]):
                    row[f"Kp{i + 1}{j + 1}"] = float(K[i, j])
        rows.append(row)
    return pd.DataFrame(rows)
