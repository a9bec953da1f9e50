"""Robustness to unmodelled modes (spillover): manipulator designs closed on higher-fidelity arms.

Each manipulator controller is designed on the study plant (the paper's
model: two assumed modes per link). :func:`fidelity_rows` closes it, with its
``Kp``, on the same arm built with more modes (6 and 10 per link by default)
and records whether the loop is stable and its ``J2``. This is the practical
argument for SPR control: an SPR controller on the positive-real (collocated,
``mu``-tip rate) map cannot destabilise any of the unmodelled modes, while the
unconstrained H2 optimum can.

Consistency. The higher-fidelity plant comes from the **same constructor with
the same arguments** except the number of modes, so its states differ but its
input and output maps are the same physical signals with the same weights:

* ``w``: the same joint-torque disturbances and measurement noise (``B1``, ``D21``);
* ``u``: the same joint torques (``B2``), and the prewrap ``u = -Kp Cp x - G y``
  uses the same ``mu``-tip position ``Cp`` and the controller the same
  ``mu``-tip rate ``y`` (``C2``), each expanded in the larger modal basis;
* ``z``: the same true-tip (``mu = 1``) position and rate and the same control
  penalty, with the same weights (``C1``, ``D12``).

So the ``J2`` on the higher-fidelity plant is the same cost, evaluated on a
better model of the same arm. Stability and ``J2`` come from
:func:`studies.robustness.closed_loop_h2` (the diagonally balanced closed loop).

Outputs: ``fidelity.csv`` (:func:`fidelity_table`) and
``figures/fidelity.png`` (:func:`fidelity_figure`), and a section of ``report.md``.
"""

from __future__ import annotations

import inspect
import math
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Sequence

import pandas as pd

from .registry import PlantSpec
from .results import JobOutcome
from .robustness import closed_loop_h2

__all__ = ["FIDELITY_COLUMNS", "FIDELITY_MODES", "fidelity_figure", "fidelity_rows", "fidelity_table",
           "modes_keyword"]

#: The modes per link of the higher-fidelity plants (the study plant has 2).
FIDELITY_MODES = (6, 10)

#: The columns of ``fidelity.csv``.
FIDELITY_COLUMNS = ("plant", "method", "family", "verdict", "design_modes", "modes", "states", "stable", "J2",
                    "J2_nominal")

#: Constructor keywords that set the number of assumed modes (per link), tried in this order.
_MODE_KEYWORDS = ("n_modes_per_link", "n_modes")


def modes_keyword(spec: PlantSpec) -> tuple[str, int] | None:
    """The constructor keyword that sets the number of modes and its value for the study plant.

    None when the constructor has no such keyword (the fidelity check does
    not apply).

    Examples
    --------
    >>> from studies.registry import default_registry
    >>> reg = default_registry()
    >>> modes_keyword(reg.plants["two-link"]), modes_keyword(reg.plants["beam1"])
    (('n_modes_per_link', 2), ('n_modes', 5))
    """
    params = inspect.signature(spec.resolve()).parameters
    key = next((k for k in _MODE_KEYWORDS if k in params), None)
    if key is None:
        return None
    value = dict(spec.kwargs).get(key, params[key].default)
    return key, int(value)


@lru_cache(maxsize=64)
def _plant_with_modes(spec: PlantSpec, key: str, modes: int) -> Any:
    return spec.build(**{key: int(modes)})


def fidelity_rows(spec: PlantSpec, controller: Any, Kp: Any, modes: Sequence[int] = FIDELITY_MODES
                  ) -> list[dict[str, Any]]:
    """Close ``controller`` (with ``Kp``) on the arm rebuilt with more modes.

    Parameters
    ----------
    spec : PlantSpec
        The study plant; its constructor must take ``n_modes_per_link`` or
        ``n_modes`` (else the result is empty).
    controller : tuple or object with Ac, Bc, Cc
    Kp : float, array_like or None
    modes : sequence of int
        The numbers of modes (per link) to try; those not above the study
        plant's are skipped.

    Returns
    -------
    list of dict
        ``{"design_modes", "modes", "states", "stable", "J2"}`` per plant
        (``J2`` is ``inf`` when unstable).

    Examples
    --------
    >>> from studies.registry import default_registry
    >>> spec = default_registry().plants["single-link"]
    >>> rows = fidelity_rows(spec, ([[-67.5816]], [[1.0]], [[147.0903]]), 2.1565)
    >>> [(r["modes"], r["states"], r["stable"]) for r in rows]
    [(6, 14, True), (10, 22, True)]
    """
    found = modes_keyword(spec)
    if found is None:
        return []
    key, nominal = found
    rows = []
    for k in sorted({int(k) for k in modes}):
        if k <= nominal:
            continue
        plant = _plant_with_modes(spec, key, k)
        J2, stable = closed_loop_h2(plant, controller, Kp)
        rows.append({"design_modes": nominal, "modes": k, "states": int(plant.n), "stable": bool(stable),
                     "J2": float(J2)})
    return rows


def fidelity_table(outcomes: Iterable[JobOutcome]) -> pd.DataFrame:
    """``fidelity.csv``: one row per (design, higher-fidelity plant), columns :data:`FIDELITY_COLUMNS`."""
    rows = []
    for o in outcomes:
        for r in getattr(o, "fidelity", None) or ():
            if "error" in r:
                continue
            rows.append({"plant": o.plant, "method": o.method, "family": o.family, "verdict": o.verdict,
                         "design_modes": r["design_modes"], "modes": r["modes"], "states": r["states"],
                         "stable": bool(r["stable"]), "J2": float("inf") if r["J2"] is None else float(r["J2"]),
                         "J2_nominal": o.J2})
    return pd.DataFrame(rows, columns=list(FIDELITY_COLUMNS))


def fidelity_figure(outcomes: Sequence[JobOutcome], path: Path) -> Path | None:
    """J2 of every manipulator design on the study plant and on the higher-fidelity plants.

    One panel per plant; an unstable loop is drawn as a red cross at the top
    of its panel (labelled "unstable"). Returns the path, or None without data.
    """
    df = fidelity_table(outcomes)
    if df.empty:
        return None
    from matplotlib.figure import Figure

    plants = list(dict.fromkeys(df["plant"]))
    fig = Figure(figsize=(7.0, 3.0 * len(plants)), layout="constrained")
    axes = fig.subplots(len(plants), 1, squeeze=False)
    for ax, p in zip(axes[:, 0], plants):
        g = df[df["plant"] == p]
        methods = list(dict.fromkeys(g["method"]))
        x = {m: i for i, m in enumerate(methods)}
        finite = [v for v in list(g["J2"]) + list(g["J2_nominal"]) if math.isfinite(v) and v > 0]
        top = 2.0 * max(finite) if finite else 1.0
        nominal = g.drop_duplicates("method")
        ax.semilogy([x[m] for m in nominal["method"]], nominal["J2_nominal"], "ko", ms=5,
                    label=f"design plant ({int(g['design_modes'].iloc[0])} modes per link)")
        unstable_labelled = False
        for j, (k, gk) in enumerate(g.groupby("modes", sort=True)):
            stable = gk[gk["stable"]]
            ax.semilogy([x[m] + 0.15 * (j + 1) for m in stable["method"]], stable["J2"], "s", ms=5, color=f"C{j}",
                        label=f"{k} modes per link")
            bad = gk[~gk["stable"]]
            if len(bad):
                ax.semilogy([x[m] + 0.15 * (j + 1) for m in bad["method"]], [top] * len(bad), "x", ms=9, mew=2,
                            color="C3", label=None if unstable_labelled else "unstable (drawn at the top)")
                unstable_labelled = True
        ax.set_xticks(range(len(methods)), methods, rotation=30, ha="right", fontsize=7)
        ax.set_ylim(top=top * 1.6)
        ax.set_ylabel("J2")
        ax.set_title(f"{p}: each design closed on the arm with more modes", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path
