"""Benchmark of issue 17: gamma_opt, the SPR-H-infinity designs, and the robust designs on the tip-mass set.

For each plant it prints one Markdown row with

* the ``gamma_opt`` bracket of :func:`lmispr.design.hinf_optimal.gamma_opt`
  (lower: a level at which the full-order bounded-real-lemma LMIs are proven
  infeasible; upper: the recomputed norm of a central controller) and its time;
* the recomputed ``||T_zw||_inf`` of every SPR-H-infinity design
  (``convex-ritz-hinf``, ``paper-third-order-hinf``, ``paper-ritz-hinf``,
  ``paper-state-space-hinf``), its certificate verdict and design seconds;
* the best certified design and its ratio to ``gamma_opt`` (the upper end);
* the H-infinity norm of the best SPR-H2 design among ``convex-ritz-scp`` and
  the paper's three H2 designs (the one with the lowest certified J2).

On the manipulators (``--robust``) it also prints the worst J2 over the tip-mass
factors 0.5, 1, 1.5, 2 of ``convex-ritz-robust`` against every nominal design
(the four H2 designs above and the SPR-H-infinity designs).

BLAS is pinned to one thread (small dense matrices) unless already set.

Usage::

    python benchmarks/design_hinf.py                          # all plants
    python benchmarks/design_hinf.py --plants beam1 beam2     # a subset
    python benchmarks/design_hinf.py --plants single-link two-link --robust
    python benchmarks/design_hinf.py --quick                  # the CI settings
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from typing import Any, Callable  # noqa: E402

import lmispr  # noqa: E402
from lmispr.design import sqp  # noqa: E402
from lmispr.design.convex_ritz import (  # noqa: E402
    design_convex_ritz_hinf,
    design_convex_ritz_robust,
    design_convex_ritz_scp,
)
from lmispr.design.hinf_optimal import gamma_opt  # noqa: E402
from lmispr.h2 import h2_norm  # noqa: E402
from lmispr.hinf import hinf_norm  # noqa: E402

PLANTS = ("beam1", "beam2", "beam3", "beam4", "single-link", "two-link")
HINF_METHODS: dict[str, Callable[..., Any]] = {
    "convex-ritz-hinf": design_convex_ritz_hinf,
    "paper-third-order-hinf": sqp.design_third_order_hinf,
    "paper-ritz-hinf": sqp.design_ritz_hinf,
    "paper-state-space-hinf": sqp.design_state_space_hinf,
}
H2_METHODS: dict[str, Callable[..., Any]] = {
    "convex-ritz-scp": design_convex_ritz_scp,
    "paper-third-order": sqp.design_third_order,
    "paper-ritz": sqp.design_ritz,
    "paper-state-space": sqp.design_state_space,
}


def build(name: str):
    if name.startswith("beam"):
        return lmispr.plants.pinned_beam(example=int(name[4:]))
    return getattr(lmispr.plants, name.replace("-", "_"))()


def run(fn: Callable[..., Any], plant: Any, quick: bool) -> tuple[Any, float]:
    t0 = time.perf_counter()
    try:
        r = fn(plant, quick=quick)
    except Exception as exc:  # noqa: BLE001 - a failing method is a row, not a crash
        return exc, time.perf_counter() - t0
    return r, time.perf_counter() - t0


def hinf_of(r: Any, plant: Any) -> float:
    return hinf_norm(plant, (r.Ac, r.Bc, r.Cc), r.Kp).value


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plants", nargs="+", default=list(PLANTS), choices=PLANTS)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--robust", action="store_true", help="also the robust designs on the manipulators")
    ap.add_argument("--json", help="write every number to this JSON file")
    args = ap.parse_args(argv)
    rows, robust_rows, record = [], [], {}
    for name in args.plants:
        plant = build(name)
        t0 = time.perf_counter()
        g = gamma_opt(plant, n_kp=5 if args.quick else 9)
        t_g = time.perf_counter() - t0
        rec: dict[str, Any] = {"gamma_lower": g.lower, "gamma_upper": g.upper, "gamma_seconds": t_g,
                               "lower_status": g.lower_status, "measurement": g.measurement, "designs": {}}
        designs: dict[str, Any] = {}
        for m, fn in {**HINF_METHODS, **H2_METHODS}.items():
            r, s = run(fn, plant, args.quick)
            if isinstance(r, Exception):
                rec["designs"][m] = {"error": f"{type(r).__name__}: {r}", "seconds": s}
                continue
            designs[m] = r
            rec["designs"][m] = {"Hinf": hinf_of(r, plant), "J2": r.J2, "verdict": r.verdict, "seconds": s}
            print(f"{name} {m}: Hinf {rec['designs'][m]['Hinf']:.6g}, J2 {r.J2:.6g}, {r.verdict}, {s:.1f} s",
                  file=sys.stderr, flush=True)
        cert = {m: d for m, d in rec["designs"].items() if d.get("verdict") == "certified"}
        best_h = min((m for m in cert if m in HINF_METHODS), key=lambda m: cert[m]["Hinf"], default=None)
        best_2 = min((m for m in cert if m in H2_METHODS), key=lambda m: cert[m]["J2"], default=None)
        cells = [name, f"[{g.lower:.5g}, {g.upper:.5g}]", f"{t_g:.1f}"]
        for m in HINF_METHODS:
            d = rec["designs"].get(m, {})
            cells.append(f"{d['Hinf']:.5g} ({d['seconds']:.0f} s)" if "Hinf" in d else "error")
        if best_h:
            cells += [f"{best_h}: {cert[best_h]['Hinf']:.5g}", f"{cert[best_h]['Hinf'] / g.upper:.4f}"]
        else:
            cells += ["none certified", ""]
        cells.append(f"{best_2}: {cert[best_2]['Hinf']:.5g} (J2 {cert[best_2]['J2']:.5g})" if best_2 else "")
        rows.append(cells)
        if args.robust and name in ("single-link", "two-link"):
            fam = lmispr.plants.tip_mass_family(plant)
            r, s = run(lambda p, quick: design_convex_ritz_robust(p, quick=quick, start=designs.get("convex-ritz-scp")),
                       plant, args.quick)
            worst = {m: max(h2_norm(p, (d.Ac, d.Bc, d.Cc), d.Kp) for p in fam) for m, d in designs.items()}
            rec["robust"] = {"worst": r.info["J2_worst"], "J2_set": r.info["J2_set"], "seconds": s,
                             "verdict": r.verdict, "nominal_worst": worst}
            best_nom = min(worst, key=worst.get)
            robust_rows.append([name, f"{r.info['J2_worst']:.5g} ({r.verdict}, {s:.0f} s)",
                                f"{best_nom}: {worst[best_nom]:.5g}",
                                "yes" if r.info["J2_worst"] < min(worst.values()) else "NO"])
        record[name] = rec
    print("| plant | gamma_opt [lower, upper] | s | " + " | ".join(HINF_METHODS)
          + " | best certified SPR-Hinf | / gamma_opt | Hinf of the best SPR-H2 design |")
    print("|" + "---|" * (6 + len(HINF_METHODS)))
    for c in rows:
        print("| " + " | ".join(c) + " |")
    if robust_rows:
        print("\n| plant | convex-ritz-robust worst J2 | best nominal worst J2 | robust below every nominal |")
        print("|---|---|---|---|")
        for c in robust_rows:
            print("| " + " | ".join(c) + " |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(record, fh, indent=1, default=lambda v: None if isinstance(v, float) and not math.isfinite(v)
                      else str(v))
    return 0


if __name__ == "__main__":
    sys.exit(main())
