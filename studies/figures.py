"""The study's figures (``figures/*.png``).

The plotting primitives of general use (Bode diagrams of SISO controllers,
time responses, J2 and stability against the tip-mass factor, ranking bars,
the MIMO singular-value and Hermitian-part plot) live in
:mod:`lmispr.plotting` and are re-exported here. :func:`make_figures` draws
the study's figures from a :class:`studies.results.StudyResult`:

* ``<plant>_bode.png``: Bode diagrams of every SISO controller on the plant
  (the paper's Figs. 2, 5 and 7);
* ``<plant>_<method>_evolution_bode.png``: the Bode diagrams of the Ritz
  controllers of orders 1..N of a method that reports its evolution
  (Fig. 5);
* ``<plant>_sigma_hermitian.png``: for MIMO controllers, the maximum
  singular value of ``G(jw)`` and ``lambda_min(G(jw) + G(jw)^H)``, drawn by
  :func:`lmispr.plotting.plot_hermitian_part` (Figs. 9, 11 and 13; SPR needs
  the latter > 0);
* ``<plant>_response_<method>.png``: the single-link true tip position and
  velocity from ``[rho(0), rho'(0)] = [pi/4, 1]``, nominal and with 1.5x
  tip mass (Figs. 3, 6 and 8);
* ``<plant>_robustness.png``: J2 and stability against the tip-mass factor
  for every controller on a manipulator;
* ``ritz_evolution.png``: J2 against the order n;
* ``ranking.png``: the SPR price J2 / J2(h2-optimal) - 1 (%) per plant, coloured by verdict.

Figures are drawn on :class:`matplotlib.figure.Figure` objects without
pyplot, so no display or global backend is needed.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Mapping

import numpy as np

from lmispr.plotting import (
    VERDICT_COLORS,
    frequency_grid,
    frequency_response,
    plot_bode,
    plot_hermitian_part,
    plot_initial_response,
    plot_j2_hinf,
    plot_ranking_bars,
    plot_tip_mass_robustness,
    plot_tradeoff,
)

from .fidelity import fidelity_figure

if TYPE_CHECKING:  # pragma: no cover
    from .results import JobOutcome, StudyResult

__all__ = [
    "VERDICT_COLORS",
    "frequency_grid",
    "frequency_response",
    "make_figures",
    "plot_bode",
    "plot_initial_response",
    "plot_ranking_bars",
    "plot_tip_mass_robustness",
]

log = logging.getLogger("studies")

_DPI = 110


# --------------------------------------------------------------------------- study figures
def _figure(rows: int, cols: int = 1, height: float = 2.6, width: float = 7.0):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=_DPI)
    return path


def _legend_below(fig: Any, ax: Any) -> None:
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=7, frameon=False)


def _method_colors(names: Iterable[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab20"]
    return {n: cmap(i % 20) for i, n in enumerate(dict.fromkeys(names))}


def _designs(result: "StudyResult", plant: str) -> list["JobOutcome"]:
    return [o for o in result.outcomes if o.plant == plant and o.status == "ok" and o.result is not None]


def _ctrl(o: "JobOutcome", m: int, p: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # From the JSON-able record (a zero-order controller has empty lists).
    r = o.result
    nc = int(r["order"])
    return (np.asarray(r["Ac"], float).reshape(nc, nc), np.asarray(r["Bc"], float).reshape(nc, p),
            np.asarray(r["Cc"], float).reshape(m, nc))


def _label(o: "JobOutcome") -> str:
    return f"{o.method} ({o.verdict})"


def _dynamic_controllers(result: "StudyResult", plant: str) -> tuple[list, list, np.ndarray | None]:
    # The designs of positive order on ``plant``, their controllers and a common frequency grid.
    designs = [o for o in _designs(result, plant) if o.result["order"] > 0]
    if not designs:
        return [], [], None
    model = result.plants[plant]
    ctrls = [_ctrl(o, model.m, model.p) for o in designs]
    return designs, ctrls, frequency_grid(ctrls)


def _bode_figure(result: "StudyResult", plant: str, colors: Mapping[str, Any]) -> Path | None:
    designs, ctrls, w = _dynamic_controllers(result, plant)
    if not designs:
        return None
    fig, ax = _figure(2)
    for o, c in zip(designs, ctrls):
        plot_bode(ax[0, 0], ax[1, 0], c, w, label=_label(o), color=colors[o.method])
    ax[0, 0].set_title(f"{plant}: Bode diagrams of the SISO controllers g(s), u = -g y", fontsize=10)
    _legend_below(fig, ax[0, 0])
    return _save(fig, result.out / "figures" / f"{plant}_bode.png")


def _sigma_figure(result: "StudyResult", plant: str, colors: Mapping[str, Any]) -> Path | None:
    designs, ctrls, w = _dynamic_controllers(result, plant)
    if not designs:
        return None
    fig, ax = _figure(2)
    lam_max = 0.0
    for o, c in zip(designs, ctrls):
        plot_hermitian_part(c, ax=ax[1, 0], w=w, sigma_max=True, sigma_ax=ax[0, 0], label=_label(o),
                            mark_min=False, color=colors[o.method])
        lam_max = max(lam_max, max(abs(v) for v in ax[1, 0].lines[-1].get_ydata()))
    # a symmetric-log axis shows both the decay to zero at high frequency and any dip below it
    ax[1, 0].set_yscale("symlog", linthresh=max(1e-9, 1e-3 * lam_max))
    ax[1, 0].axhline(0.0, color="k", lw=0.8)
    ax[0, 0].set_title(f"{plant}: max singular value and min Hermitian part of G(jw)", fontsize=10)
    _legend_below(fig, ax[0, 0])
    return _save(fig, result.out / "figures" / f"{plant}_sigma_hermitian.png")


def _evolution_controllers(o: "JobOutcome") -> list[tuple[int, tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    from lmispr.parameterizations.ritz import ritz_realization

    out = []
    for e in o.evolution or ():
        try:
            h = np.asarray(e["h"], float).ravel()
            a = float(e["a"])
            if np.ndim(e["h"]) != 1:
                continue
            Ac, Bc = ritz_realization(a, int(h.size))
            out.append((int(e.get("n", h.size)), (Ac, Bc, h[None, :])))
        except (KeyError, TypeError, ValueError):
            continue
    return out


def _evolution_bode_figure(result: "StudyResult", plant: str, method: str) -> Path | None:
    o = next(o for o in _designs(result, plant) if o.method == method)
    ctrls = _evolution_controllers(o)
    if not ctrls:
        return None
    w = frequency_grid([c for _, c in ctrls])
    fig, ax = _figure(2)
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    for k, (n, c) in enumerate(ctrls):
        plot_bode(ax[0, 0], ax[1, 0], c, w, label=f"n = {n}", color=cmap(k / max(1, len(ctrls) - 1)))
    ax[0, 0].set_title(f"{o.plant} / {o.method}: controllers along the order evolution")
    ax[0, 0].legend(fontsize=7)
    return _save(fig, result.out / "figures" / f"{o.plant}_{o.method}_evolution_bode.png")


def _response_figure(result: "StudyResult", plant: str, method: str, t_final: float = 10.0) -> Path | None:
    from lmispr.simulate import simulate_initial

    o = next(o for o in _designs(result, plant) if o.method == method)
    nominal = result.plants[plant]
    try:
        heavy = result.plant_specs[plant].build_with_tip_mass(1.5)
    except Exception as exc:  # noqa: BLE001
        log.warning("no 1.5x tip-mass plant for %s (%s); the response is nominal only", plant, exc)
        heavy = None
    c = _ctrl(o, nominal.m, nominal.p)
    Kp = o.result.get("Kp")
    r0 = simulate_initial(nominal, c, Kp, t_final=t_final)
    r1 = None if heavy is None else simulate_initial(heavy, c, Kp, t_final=t_final)
    fig, ax = _figure(2, height=2.3)
    clip = 5.0 * max(float(np.max(np.abs(r0.rho))), 1e-3) if r0.stable else None
    plot_initial_response(ax[0, 0], ax[1, 0], r0, label="nominal tip mass" + ("" if r0.stable else " (unstable)"),
                          clip=clip, color="C0")
    if r1 is not None:
        plot_initial_response(ax[0, 0], ax[1, 0], r1, label="1.5 x tip mass" + ("" if r1.stable else " (unstable)"),
                              clip=clip, color="C3", ls="--")
    ax[0, 0].set_title(f"{plant} / {o.method} ({o.verdict}): true tip from [pi/4 m, 1 m/s]", fontsize=10)
    ax[0, 0].legend(fontsize=8)
    return _save(fig, result.out / "figures" / f"{plant}_response_{o.method}.png")


def _robustness_figure(result: "StudyResult", plant: str, colors: Mapping[str, Any]) -> Path | None:
    sweeps = {o.method: o.robustness for o in _designs(result, plant) if o.robustness and "f" in o.robustness}
    if not sweeps:
        return None
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.0 + 0.25 * len(sweeps)), layout="constrained")
    ax_J2, ax_band = fig.subplots(2, 1, sharex=True, height_ratios=[2.0, 0.6 + 0.12 * len(sweeps)])
    plot_tip_mass_robustness(ax_J2, ax_band, sweeps, colors)
    ax_J2.set_title(f"{plant}: controllers designed at f = 1, closed on the plant with tip mass x f", fontsize=10)
    _legend_below(fig, ax_J2)
    return _save(fig, result.out / "figures" / f"{plant}_robustness.png")


def _evolution_figure(result: "StudyResult") -> Path | None:
    from .report import evolution_table

    ev = evolution_table(result.outcomes)
    if ev.empty:
        return None
    plants = list(dict.fromkeys(ev["plant"]))
    fig, ax = _figure(len(plants), height=2.2)
    for i, p in enumerate(plants):
        a = ax[i, 0]
        for m, g in ev[ev["plant"] == p].groupby("method", sort=False):
            a.plot(g["n"], g["J2"], "o-", label=m)
        ref = result.ranking[(result.ranking["plant"] == p) & (result.ranking["method"] == "h2-optimal")]["J2"]
        if len(ref) and np.isfinite(ref.iloc[0]):
            a.axhline(float(ref.iloc[0]), color="k", ls=":", lw=0.8, label="h2-optimal (bound)")
        from matplotlib.ticker import MaxNLocator

        a.xaxis.set_major_locator(MaxNLocator(integer=True))
        a.set_title(f"{p}: J2 against the controller order n", fontsize=10)
        a.set_xlabel("order n")
        a.set_ylabel("J2")
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
    return _save(fig, result.out / "figures" / "ritz_evolution.png")


def _ranking_figure(result: "StudyResult") -> Path | None:
    rk = result.ranking
    if rk.empty:
        return None
    plants = list(dict.fromkeys(rk["plant"]))
    heights = [max(1.2, 0.28 * int((rk["plant"] == p).sum()) + 0.8) for p in plants]
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, sum(heights)), layout="constrained")
    axes = fig.subplots(len(plants), 1, squeeze=False, height_ratios=heights)
    for a, p in zip(axes[:, 0], plants):
        g = rk[rk["plant"] == p]
        ratios = [r if not (math.isnan(r) and math.isinf(j)) else math.inf
                  for r, j in zip(g["J2_over_H2"].astype(float), g["J2"].astype(float))]
        plot_ranking_bars(a, g["method"].tolist(), ratios, g["verdict"].tolist(), title=p)
    from matplotlib.patches import Patch

    fig.legend(handles=[Patch(color=c, label=v) for v, c in VERDICT_COLORS.items()], loc="outside lower center",
               ncols=len(VERDICT_COLORS), fontsize=8)
    return _save(fig, result.out / "figures" / "ranking.png")


def _fidelity_figure(result: "StudyResult") -> Path | None:
    return fidelity_figure(result.outcomes, result.out / "figures" / "fidelity.png")


def _reference_value(result: "StudyResult", plant: str, method: str, column: str) -> float | None:
    g = result.ranking[(result.ranking["plant"] == plant) & (result.ranking["method"] == method)][column]
    return float(g.iloc[0]) if len(g) and np.isfinite(g.iloc[0]) else None


def _j2_hinf_figure(result: "StudyResult") -> Path | None:
    """J2 against ||T||_inf of every certified design, per plant, with the H2 and H-infinity optima."""
    rk = result.ranking
    plants = [p for p in dict.fromkeys(rk["plant"]) if np.isfinite(rk[rk["plant"] == p]["Hinf"]).any()]
    if not plants:
        return None
    fig, ax = _figure(len(plants), height=3.0)
    for i, p in enumerate(plants):
        g = rk[(rk["plant"] == p) & (rk["verdict"] == "certified")]
        pts = {m: (float(h), float(j)) for m, h, j in zip(g["method"], g["Hinf"], g["J2"])}
        gam = _reference_value(result, p, "hinf-optimal", "Hinf")
        plot_j2_hinf(ax[i, 0], pts, j2_opt=_reference_value(result, p, "h2-optimal", "J2"), gamma_opt=gam,
                     title=f"{p}: certified SPR designs (the lines are the unconstrained optima)")
        ax[i, 0].legend(fontsize=6, ncols=2)
    return _save(fig, result.out / "figures" / "j2_vs_hinf.png")


def _tradeoff_figure(result: "StudyResult") -> Path | None:
    df = getattr(result, "tradeoff", None)
    if df is None or not len(df):
        return None
    p = result.tradeoff_plant
    fig, ax = _figure(1, height=3.2)
    plot_tradeoff(ax[0, 0], df["gamma"], df["J2"], df["Hinf"], j2_opt=_reference_value(result, p, "h2-optimal", "J2"),
                  gamma_opt=_reference_value(result, p, "hinf-optimal", "Hinf"),
                  title=f"{p}: SPR mixed H2/H-infinity designs, J2 subject to ||T||_inf <= gamma")
    return _save(fig, result.out / "figures" / f"{p}_tradeoff.png")


def _draw(label: str, name: str, args: tuple[Any, ...], result: Any) -> tuple[str, list[Path], str]:
    """Draw one figure; returns (label, paths, error message or "")."""
    try:
        p = globals()[name](result, *args)
    except Exception as exc:  # noqa: BLE001 - a figure must not kill the study
        return label, [], f"{type(exc).__name__}: {exc}"
    return label, ([] if p is None else p if isinstance(p, list) else [p]), ""


def _figure_tasks(result: "StudyResult") -> list[tuple[str, str, tuple[Any, ...]]]:
    colors = _method_colors(o.method for o in result.outcomes)
    tasks: list[tuple[str, str, tuple[Any, ...]]] = []
    for plant, model in result.plants.items():
        designs = _designs(result, plant)
        if not designs:
            continue
        spec = result.plant_specs[plant]
        if model.is_siso:
            tasks.append((f"{plant} Bode", "_bode_figure", (plant, colors)))
            tasks += [(f"{plant}/{o.method} evolution Bode", "_evolution_bode_figure", (plant, o.method))
                      for o in designs if o.evolution]
        elif model.m == model.p:
            tasks.append((f"{plant} sigma/Hermitian", "_sigma_figure", (plant, colors)))
        if spec.manipulator:
            tasks.append((f"{plant} robustness", "_robustness_figure", (plant, colors)))
            if model.is_siso:
                tasks += [(f"{plant}/{o.method} response", "_response_figure", (plant, o.method)) for o in designs]
    tasks.append(("Ritz evolution", "_evolution_figure", ()))
    tasks.append(("fidelity", "_fidelity_figure", ()))
    tasks.append(("J2 against Hinf", "_j2_hinf_figure", ()))
    tasks.append(("mixed trade-off", "_tradeoff_figure", ()))
    tasks.append(("ranking", "_ranking_figure", ()))
    return tasks


def make_figures(result: "StudyResult") -> list[Path]:
    """Draw every study figure into ``<out>/figures``; returns the paths written.

    A figure that fails is logged and skipped; it never stops the study.
    (Drawing them in worker processes was measured slower on 2 cores: the
    spawn start-up and the transfer of the result outweigh ~0.5 s a figure.)
    """
    paths: list[Path] = []
    for label, name, args in _figure_tasks(result):
        label, ps, err = _draw(label, name, args, result)
        if err:
            log.error("figure %s failed: %s", label, err)
        paths += ps
    log.info("wrote %d figure(s) to %s", len(paths), result.out / "figures")
    return paths
