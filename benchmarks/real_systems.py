"""Verdict and time of certify_spr / certify_pr on every public model in tests/data/real_systems (issue 22).

For each ``NAME.npz`` / ``NAME.json`` it prints the label, both verdicts with
their reasons and the route that decided (``solver["name"]``), whether the
verdict matches the label (see ``tests/test_real_systems.py``: a realization
with a hidden marginal mode counts as right when the default verdict names
the mode and ``minimal=True`` certifies), and the median of three wall-clock
times per call. Run from the repository root:
``python benchmarks/real_systems.py [--repeat 3] [--markdown]``; ``--beams`` times the FE beams
(``tests/structures.py``, 80 to 400 states, damping ``1e-7``) and the interconnections of passive
systems with repeated poles instead; ``--feedthrough`` runs ``certify_spr`` on the same beams plus a
feedthrough ``d`` (1e-6, 1e-2, 1; damping 1e-7 and 1e-4), which makes them SPR: Hurwitz, and
``Re G(j w) >= d > 0``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lmispr.certify import certify_pr, certify_spr  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "real_systems"


def timed(f, sys_, repeat, **kw):
    times, c = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        c = f(sys_, **kw)
        times.append(time.perf_counter() - t)
    return c, statistics.median(times)


def right(label, spr, pr, sys_, kw):
    v = (spr.verdict.value, pr.verdict.value)
    if label == "spr":
        if v == ("certified", "certified"):
            return True
        hidden = spr.evidence.get("hidden") and spr.evidence.get("minimal_verdict") == "certified"
        return bool(hidden and certify_spr(sys_, minimal=True, **kw).verdict.value == "certified"
                    and (pr.verdict.value == "certified" or pr.evidence.get("minimal_verdict") == "certified"))
    if label == "pr_not_spr":
        return v == ("refuted", "certified")
    return v == ("refuted", "refuted")


def beams(repeat: int) -> None:
    """The FE beams of ``tests/structures.py`` (damping 1e-7) and the rac_P1/rac_P2 interconnections."""
    from tests.structures import fe_beam, series_of_passive

    print("| beam | n | decades | certify_pr | s | certify_spr | s |")
    print("|---|---|---|---|---|---|---|")
    for coords in ("modal", "physical"):
        for n in (80, 160, 240, 400):
            A, B, C, D, w = fe_beam(n, coords=coords)
            s = (A, B, C, D)
            pr, tp = timed(certify_pr, s, repeat)
            spr, ts = timed(certify_spr, s, repeat)
            ok = pr.verify() and spr.verify()
            print(f"| {coords} | {n} | {np.log10(w[-1] / w[0]):.1f} | {pr.verdict.value} ({pr.solver.get('name')})"
                  f"{'' if ok else ' NOT VERIFIED'} | {tp:.2f} | {spr.verdict.value} ({spr.reason}) | {ts:.2f} |",
                  flush=True)
    print()
    print("| interconnection | certify_spr | s | certify_pr | s |")
    print("|---|---|---|---|---|")
    for kind in ("series", "series21", "series11", "parallel", "feedback"):
        G = series_of_passive(kind)
        spr, ts = timed(certify_spr, G, repeat)
        pr, tp = timed(certify_pr, G, repeat)
        print(f"| {kind} | {spr.verdict.value} ({spr.reason}) | {ts:.3f} | {pr.verdict.value} ({pr.reason}) | "
              f"{tp:.3f} |", flush=True)
    print(f"\nload average {os.getloadavg()[0]:.2f}; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")


def beams_feedthrough(repeat: int) -> None:
    """``certify_spr`` of ``d + G_beam``: SPR for every ``d > 0`` (the verdict, the route, the time)."""
    from tests.structures import fe_beam

    print("| beam | n | damping | d | certify_spr | route | s |")
    print("|---|---|---|---|---|---|---|")
    for n in (80, 160, 400):
        for coords in ("modal", "physical"):
            for zeta in (1e-7, 1e-4):
                for d in (1e-6, 1e-2, 1.0):
                    A, B, C, _, _ = fe_beam(n, coords=coords, zeta=zeta)
                    c, t = timed(certify_spr, (A, B, C, np.array([[d]])), repeat)
                    ok = c.verify() if c.verdict.value == "certified" else True
                    route = c.solver.get("name") or c.solver.get("status")
                    print(f"| {coords} | {n} | {zeta:g} | {d:g} | {c.verdict.value} ({c.reason})"
                          f"{'' if ok else ' NOT VERIFIED'} | {route} | {t:.2f} |", flush=True)
    print(f"\nload average {os.getloadavg()[0]:.2f}; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--beams", action="store_true", help="the FE beams and interconnections instead")
    ap.add_argument("--feedthrough", action="store_true", help="certify_spr of the FE beams plus a feedthrough")
    args = ap.parse_args()
    if args.feedthrough:
        beams_feedthrough(args.repeat)
        return
    if args.beams:
        beams(args.repeat)
        return
    rows = []
    for p in sorted(DATA.glob("*.npz")):
        z = np.load(p)
        meta = json.loads(p.with_suffix(".json").read_text())
        s = (z["A"], z["B"], z["C"], z["D"])
        kw = {"dt": float(z["dt"])} if "dt" in z.files else {}
        spr, ts = timed(certify_spr, s, args.repeat, **kw)
        pr, tp = timed(certify_pr, s, args.repeat, **kw)
        ok = right(meta["label"], spr, pr, s, kw) and spr.verify() and pr.verify()
        rows.append((p.stem, z["A"].shape[0], meta["label"], f"{spr.verdict.value} ({spr.reason}, "
                     f"{spr.solver.get('name')})", ts, f"{pr.verdict.value} ({pr.reason}, {pr.solver.get('name')})",
                     tp, ok))
        if not args.markdown:
            r = rows[-1]
            print(f"{r[0]:32s} n={r[1]:4d} {r[2]:10s} SPR {r[3]:58s} {r[4]:6.3f} s | PR {r[5]:48s} {r[6]:6.3f} s "
                  f"{'ok' if r[7] else 'WRONG'}", flush=True)
    if args.markdown:
        print("| system | n | label | certify_spr | s | certify_pr | s | right |")
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| `{r[0]}` | {r[1]} | {r[2]} | {r[3]} | {r[4]:.3f} | {r[5]} | {r[6]:.3f} | "
                  f"{'yes' if r[7] else 'NO'} |")
    nwrong = sum(not r[7] for r in rows)
    print(f"\n{len(rows)} systems, {nwrong} wrong, slowest call {max(max(r[4], r[6]) for r in rows):.2f} s; "
          f"load average {os.getloadavg()[0]:.2f}; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")


if __name__ == "__main__":
    main()
