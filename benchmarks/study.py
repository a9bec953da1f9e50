"""Benchmark: wall time of the comparative study, whole and per job.

Run: python benchmarks/study.py [--full] [--jobs N] [--repeats R] [--plants ...] [--methods ...]

Runs ``lmispr study`` (quick by default, ``--full`` for the default run)
``--repeats`` times into temporary directories and prints the median wall
time of the whole study, of the design jobs, and the median per-job wall time
and design time of every (plant, method) (a job includes its tip-mass
sweep), plus the time of the nonlinear two-link step and of the outputs. The study's own targets: quick under 3
minutes (CI), full under 15 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from collections import defaultdict

from studies.executors import default_jobs
from studies.run import run_study


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the full default study instead of --quick")
    ap.add_argument("--jobs", type=int, default=default_jobs(), help="worker processes (default: usable CPUs)")
    ap.add_argument("--repeats", type=int, default=1, help="repetitions (default 1)")
    ap.add_argument("--plants", nargs="+", default=None)
    ap.add_argument("--methods", nargs="+", default=None)
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args()

    totals, jobs_t, outputs_t, nonlinear_t = [], [], [], []
    per_job: dict[tuple[str, str], list[float]] = defaultdict(list)
    per_design: dict[tuple[str, str], list[float]] = defaultdict(list)
    status: dict[tuple[str, str], str] = {}
    for _ in range(max(1, args.repeats)):
        with tempfile.TemporaryDirectory() as d:
            res = run_study(args.plants, args.methods, d, quick=not args.full, jobs=args.jobs,
                            figures=not args.no_figures, progress=False)
        totals.append(res.wall_seconds)
        jobs_t.append(res.jobs_seconds)
        nonlinear_t.append(res.nonlinear_seconds)
        outputs_t.append(res.wall_seconds - res.jobs_seconds - res.nonlinear_seconds)
        for o in res.outcomes:
            per_job[(o.plant, o.method)].append(o.wall_seconds)
            if o.status == "ok":
                per_design[(o.plant, o.method)].append(float(o.result.get("seconds", 0.0)))
            status[(o.plant, o.method)] = o.status

    med = statistics.median
    mode = "full" if args.full else "quick"
    print(f"lmispr study ({mode}, {args.jobs} job(s), {len(totals)} run(s)):")
    print(f"  median wall time {med(totals):.1f} s (design jobs {med(jobs_t):.1f} s, nonlinear two-link "
          f"tracking {med(nonlinear_t):.1f} s, outputs and figures {med(outputs_t):.1f} s)")
    print(f"  {'plant':<12} {'method':<20} {'status':<15} {'job s':>8} {'design s':>9}")
    for key in sorted(per_job, key=lambda k: -med(per_job[k])):
        d = per_design.get(key)
        print(f"  {key[0]:<12} {key[1]:<20} {status[key]:<15} {med(per_job[key]):>8.2f} "
              f"{med(d) if d else float('nan'):>9.2f}")
    serial = sum(med(v) for v in per_job.values())
    print(f"  sum of per-job medians {serial:.1f} s; parallel efficiency "
          f"{serial / max(med(jobs_t), 1e-9) / max(args.jobs, 1):.2f}")


if __name__ == "__main__":
    main()
