"""The report's H-infinity, mixed and multi-plant sections (issue 17).

* :func:`hinf_table`: per plant, every controller's ``J2`` and recomputed
  closed-loop ``||T_zw||_inf`` with its verified bracket, against ``gamma_opt``;
* :func:`tip_mass_table`: per manipulator, ``J2`` of every design at the tip-mass
  factors of the robust design and the worst case;
* :func:`hinf_markdown`: both, with the ``gamma_opt`` bracket and the trade-off
  curve, as Markdown for ``report.md``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Iterable

import pandas as pd

from lmispr.plants.family import DEFAULT_TIP_MASS_FACTORS

from .results import HINF_REFERENCE_METHOD, JobOutcome

if TYPE_CHECKING:  # pragma: no cover
    from .results import StudyResult

__all__ = ["hinf_table", "tip_mass_table", "hinf_markdown", "gamma_opt_of"]


def _num(v: Any) -> float:
    return float("inf") if v is None else float(v)


def hinf_table(outcomes: Iterable[JobOutcome]) -> pd.DataFrame:
    """``plant, method, family, verdict, order, J2, Hinf, Hinf_lower, Hinf_upper, omega_peak, seconds`` per design.

    Examples
    --------
    >>> o = JobOutcome("p", "m", "convex", "ok", result={"J2": 2.0, "order": 3, "verdict": "certified",
    ...                "seconds": 1.0, "Hinf": 3.0, "hinf": {"lower": 3.0, "upper": 3.000001, "omega": 1.0}})
    >>> hinf_table([o])[["method", "Hinf"]].values.tolist()
    [['m', 3.0]]
    """
    rows = []
    for o in outcomes:
        if o.status != "ok" or o.result is None or "hinf" not in o.result:
            continue
        r, h = o.result, o.result.get("hinf") or {}
        rows.append({"plant": o.plant, "method": o.method, "family": o.family, "verdict": o.verdict,
                     "order": r.get("order"), "J2": o.J2, "Hinf": _num(r.get("Hinf")),
                     "Hinf_lower": _num(h.get("lower")) if "lower" in h else math.nan,
                     "Hinf_upper": _num(h.get("upper")) if "upper" in h else math.nan,
                     "omega_peak": h.get("omega", math.nan), "seconds": r.get("seconds", math.nan)})
    return pd.DataFrame(rows, columns=["plant", "method", "family", "verdict", "order", "J2", "Hinf", "Hinf_lower",
                                       "Hinf_upper", "omega_peak", "seconds"])


def tip_mass_table(outcomes: Iterable[JobOutcome]) -> pd.DataFrame:
    """``plant, method, verdict, J2 @ f`` for each robust-design factor ``f``, and ``worst``.

    Examples
    --------
    >>> o = JobOutcome("arm", "m", "convex", "ok", result={"verdict": "certified"},
    ...                robustness={"J2_tip_mass_set": {"0.5": 3.0, "1.0": 2.0, "1.5": 1.9, "2.0": 1.8}})
    >>> tip_mass_table([o])["worst"].tolist()
    [3.0]
    """
    cols = [f"J2 @ {f:g}" for f in DEFAULT_TIP_MASS_FACTORS]
    rows = []
    for o in outcomes:
        s = (o.robustness or {}).get("J2_tip_mass_set")
        if o.status != "ok" or not s:
            continue
        vals = [_num(s.get(str(float(f)))) for f in DEFAULT_TIP_MASS_FACTORS]
        rows.append({"plant": o.plant, "method": o.method, "verdict": o.verdict, **dict(zip(cols, vals)),
                     "worst": max(vals)})
    return pd.DataFrame(rows, columns=["plant", "method", "verdict"] + cols + ["worst"])


def gamma_opt_of(outcomes: Iterable[JobOutcome], plant: str) -> dict[str, Any] | None:
    """The ``gamma_opt`` summary (``gamma_lower``, ``gamma_upper``, ...) of the ``hinf-optimal`` row of ``plant``."""
    for o in outcomes:
        if o.plant == plant and o.method == HINF_REFERENCE_METHOD and o.status == "ok" and o.result:
            return dict(o.result.get("info") or {}, Hinf=o.result.get("Hinf"))
    return None


def _gamma_sentence(g: dict[str, Any] | None) -> str:
    if not g or g.get("gamma_upper") is None:
        return "No `hinf-optimal` row in this run: `Hinf_over_opt` is empty."
    lo, up = g.get("gamma_lower"), g.get("gamma_upper")
    meas = g.get("measurement", "y")
    if lo:
        low = (f"the lower bound is a level at which the full-order bounded-real-lemma LMIs are infeasible "
               f"({g.get('lower_status', '')})")
    else:
        low = f"no certified lower bound ({g.get('lower_status', '')})"
    s = (f"`gamma_opt` in [{lo if lo else 0:.6g}, {up:.6g}]: {low}; the upper bound is the recomputed "
         f"norm of the `hinf-optimal` controller, the denominator of `Hinf_over_opt`.")
    if meas != "y":
        s += (" On this plant the lower bound lets the controller measure `Cp x` as well, so it holds for every "
              "`Kp`; the upper bound is the best over a search of `Kp`.")
    return s


def hinf_markdown(result: "StudyResult", markdown_table: Any) -> str:
    """The report's H-infinity section: per plant, ``gamma_opt`` and every design's ``J2`` and ``Hinf``."""
    df = hinf_table(result.outcomes)
    if df.empty:
        return "No design reported a closed-loop H-infinity norm in this run."
    parts = ["Every controller's closed-loop `||T_zw||_inf` is recomputed with `lmispr.hinf.hinf_norm` "
             "(Hamiltonian level sets: `Hinf_lower` is `sigma_max` at the peak frequency, `Hinf_upper` a level "
             "whose Hamiltonian has no imaginary-axis eigenvalue), whatever the design minimised."]
    for plant, g in df.groupby("plant", sort=False):
        gam = gamma_opt_of(result.outcomes, plant)
        g = g.drop(columns=["plant"]).copy()
        ref = _num(gam.get("Hinf")) if gam and gam.get("Hinf") is not None else math.nan
        g.insert(6, "Hinf_over_opt", g["Hinf"] / ref)
        g["_c"] = (g["verdict"] != "certified") & (g["method"] != HINF_REFERENCE_METHOD)
        g = g.sort_values(["_c", "Hinf"], kind="mergesort").drop(columns=["_c"])
        parts += [f"### {plant}\n\n{_gamma_sentence(gam)}\n\n{markdown_table(g)}"]
    tm = tip_mass_table(result.outcomes)
    if not tm.empty:
        parts += ["### Tip-mass set (the robust designs' objective)\n\n"
                  "`J2` of each manipulator design on the plants rebuilt with the payload factors of "
                  "`convex-ritz-robust`; `worst` is the objective that design minimises."]
        for plant, g in tm.groupby("plant", sort=False):
            parts += [f"**{plant}**\n\n" + markdown_table(g.drop(columns=["plant"]).sort_values("worst"))]
    if getattr(result, "tradeoff", None) is not None and len(result.tradeoff):
        parts += [f"### Mixed H2/H-infinity trade-off ({result.tradeoff_plant})\n\n"
                  "`convex-ritz-mixed` at increasing `gamma`, each started from the previous design "
                  "(`lmispr.design.convex_ritz.mixed_tradeoff`); the first row is `convex-ritz-hinf`.\n\n"
                  + markdown_table(result.tradeoff)]
    return "\n\n".join(parts)
