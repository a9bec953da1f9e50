"""The ranking table of the study (:data:`studies.results.RANKING_COLUMNS`).
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

from .results import HINF_REFERENCE_METHOD, RANKING_COLUMNS, REFERENCE_METHOD, JobOutcome

__all__ = ["rank"]

def _number(v: object) -> float:
    """A JSON number as a float: null (how the JSON records store inf) is ``inf``."""
    return float("inf") if v is None else float(v)


def _sort_group(row: pd.Series, reference: str) -> int:
    if row["method"] == reference:
        return 0
    if row["verdict"] == "certified":
        return 1
    if row["verdict"] == "error":
        return 3
    return 2


def rank(outcomes: Iterable[JobOutcome], reference: str = REFERENCE_METHOD,
         plant_order: Sequence[str] | None = None) -> pd.DataFrame:
    """The ranking table with exactly :data:`RANKING_COLUMNS`.

    One row per (plant, method) job that ran (not-applicable and
    unavailable jobs are left out; failed jobs appear with verdict
    ``"error"``). Within each plant the
    reference method comes first (``J2_over_H2 = 1``), then the certified
    designs by increasing J2, then the uncertified ones (refuted,
    inconclusive, not checked) by J2, then the errors. ``J2`` is ``inf``
    for a design whose nominal closed loop is unstable. ``Hinf`` is the
    closed-loop H-infinity norm of every controller (:func:`lmispr.hinf.hinf_norm`,
    whatever it was designed for) and ``Hinf_over_opt`` its ratio to the
    ``hinf-optimal`` row's (``gamma_opt``). ``J2_tip_mass_worst`` is the
    largest ``J2`` over the tip-mass factors 0.5, 1, 1.5, 2. The robustness
    columns are NaN (empty in the CSV) on plants without a tip-mass sweep.

    Parameters
    ----------
    outcomes : iterable of JobOutcome
    reference : str
        The reference method id (default ``"h2-optimal"``).
    plant_order : sequence of str, optional
        Order of the plants (default: first appearance).

    Examples
    --------
    >>> mk = lambda m, J2, v: JobOutcome("p", m, "baseline", "ok",
    ...                                   result={"J2": J2, "order": 1, "verdict": v, "seconds": 0.1})
    >>> df = rank([mk("b", 3.0, "certified"), mk("h2-optimal", 2.0, "refuted"), mk("c", 2.5, "refuted"),
    ...            mk("a", 4.0, "certified")])
    >>> df["method"].tolist(), df["J2_over_H2"].tolist()
    (['h2-optimal', 'b', 'a', 'c'], [1.0, 1.5, 2.0, 1.25])
    """
    rows = []
    for o in outcomes:
        if o.status in ("not-applicable", "unavailable"):
            continue
        rob = o.robustness or {}
        r = o.result or {}
        rows.append({
            "plant": o.plant, "method": o.method, "family": o.family,
            "order": r.get("order") if o.status == "ok" else None,
            "J2": o.J2 if o.status == "ok" else float("nan"),
            "Hinf": _number(r["Hinf"]) if o.status == "ok" and "Hinf" in r else float("nan"),
            "verdict": o.verdict,
            "seconds": float(r.get("seconds", o.wall_seconds)) if o.status == "ok" else float(o.wall_seconds),
            "stable_tip_mass_min": rob.get("stable_tip_mass_min", float("nan")),
            "stable_tip_mass_max": rob.get("stable_tip_mass_max", float("nan")),
            "J2_tip_mass_1.5": rob.get("J2_tip_mass_1.5", float("nan")),
            "J2_tip_mass_worst": rob.get("J2_tip_mass_worst", float("nan")),
        })
    ratios = ("J2_over_H2", "Hinf_over_opt")
    df = pd.DataFrame(rows, columns=[c for c in RANKING_COLUMNS if c not in ratios])
    if df.empty:
        for c in ratios:
            df[c] = pd.Series(dtype=float)
        return df[list(RANKING_COLUMNS)]
    for c in ("J2", "Hinf", "seconds", "stable_tip_mass_min", "stable_tip_mass_max", "J2_tip_mass_1.5",
              "J2_tip_mass_worst"):
        df[c] = pd.to_numeric(df[c], errors="coerce").astype(float)
    df["order"] = pd.array([None if v is None or (isinstance(v, float) and math.isnan(v)) else int(v)
                            for v in df["order"]], dtype="Int64")
    ref = df[(df["method"] == reference) & np.isfinite(df["J2"]) & (df["J2"] > 0)].groupby("plant")["J2"].first()
    df["J2_over_H2"] = df["J2"] / df["plant"].map(ref).astype(float)
    gref = df[(df["method"] == HINF_REFERENCE_METHOD) & np.isfinite(df["Hinf"]) & (df["Hinf"] > 0)
              ].groupby("plant")["Hinf"].first()
    df["Hinf_over_opt"] = df["Hinf"] / df["plant"].map(gref).astype(float)
    order = list(plant_order) if plant_order is not None else list(dict.fromkeys(df["plant"]))
    order += [p for p in dict.fromkeys(df["plant"]) if p not in order]
    df["_p"] = df["plant"].map({p: i for i, p in enumerate(order)})
    df["_g"] = df.apply(_sort_group, axis=1, reference=reference)
    df["_j"] = df["J2"].fillna(np.inf)
    df = df.sort_values(["_p", "_g", "_j", "method"], kind="mergesort").drop(columns=["_p", "_g", "_j"])
    return df[list(RANKING_COLUMNS)].reset_index(drop=True)
