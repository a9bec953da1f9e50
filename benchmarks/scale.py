"""Benchmark: design time against the plant order n for every method, and certification time up to n = 1000.

Run: python benchmarks/scale.py [--methods M ...] [--n 10 20 50 100 200] [--cert-n 10 20 50 100 200 500 1000]
                                [--cap 900] [--out benchmarks/results/scale.jsonl] [--figure docs/figures/scale.png]
     python benchmarks/scale.py --plot-only       (redraw the figure and the tables from --out)

Design points: ``pinned_beam(example=1, n_modes=n/2)`` (``n`` states) and each
registered study method with its defaults (the heavy methods design on a
reduced modal model when ``n > 30``: ``design_model="auto"``, see
:mod:`lmispr.design.reduction`). Each point runs in a **child process**
(``python benchmarks/scale.py --point design METHOD n``) that is killed after
``--cap`` seconds of wall time. The child records the wall time and the CPU
time (``time.process_time()``) of the design (certification switched off),
then of ``certify_spr`` on the controller, the full-plant ``J2``, its ratio to
the H2 optimum of the same plant and the design model used. With one BLAS
thread the CPU time estimates the wall time on an idle core.

Certification points: ``certify_spr`` (method ``"auto"``, CERTIFIED with a
verified KYP matrix) on the SPR-by-construction systems of
``benchmarks/certify.py``, median of 3 runs in a child process.

Every row records the 1-minute load average before and after the point
(``os.getloadavg()``). The machine this was run on is shared with other jobs:
compare CPU times with CPU times. The figure is a log-log plot of CPU time
against n with the least-squares slope of ``log t`` against ``log n`` (over
the points with ``n >= 20``) in the legend; the tables are printed in
Markdown.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DEFAULT_METHODS = ("h2-optimal", "paper-third-order", "paper-ritz", "paper-state-space", "convex-ritz-approx",
                   "convex-ritz-scp", "dissipative-lqg", "geromel-gapski", "shimomura-pullen", "first-order-rate")


# ------------------------------------------------------------------------------------ children
def _design_point(method: str, n: int) -> dict:
    import lmispr
    from lmispr.certify import certify_spr
    from lmispr.design.lqg import lqg
    from studies.registry import default_registry

    plant = lmispr.plants.pinned_beam(example=1, n_modes=n // 2)
    fn = default_registry().methods[method].resolve()
    w0, c0 = time.perf_counter(), time.process_time()
    r = fn(plant, certify=False)
    w1, c1 = time.perf_counter(), time.process_time()
    cert = certify_spr((r.Ac, r.Bc, r.Cc))
    w2, c2 = time.perf_counter(), time.process_time()
    J2_h2 = lqg(plant).J2
    dm = dict(r.info.get("design_model") or {})
    return {"design_wall": w1 - w0, "design_cpu": c1 - c0, "certify_wall": w2 - w1, "certify_cpu": c2 - c1,
            "J2": r.J2 if math.isfinite(r.J2) else None, "J2_h2": J2_h2,
            "ratio": r.J2 / J2_h2 if math.isfinite(r.J2) else None, "order": r.order,
            "verdict": cert.verdict.value, "verified": bool(cert.verify()) if cert.verdict.value == "certified" else None,
            "design_states": dm.get("states", plant.n), "design_modes": dm.get("modes"),
            "lqg_loss": dm.get("lqg_loss")}


def _certify_point(n: int) -> dict:
    import importlib.util

    import numpy as np

    from lmispr.certify import certify_spr

    spec = importlib.util.spec_from_file_location("_bench_certify", HERE / "certify.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mats = mod.spr_system(n)
    walls, cpus, verdict = [], [], None
    for _ in range(3):
        w0, c0 = time.perf_counter(), time.process_time()
        cert = certify_spr(mats)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
        verdict = cert.verdict.value if cert.verdict.value != "certified" or cert.verify() else "failed-verify"
    return {"certify_wall": float(np.median(walls)), "certify_cpu": float(np.median(cpus)), "verdict": verdict}


# ------------------------------------------------------------------------------------ driver
def _run_point(kind: str, args: list[str], cap: float) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    row: dict = {"kind": kind, "args": args, "cap": cap, "load_before": load0,
                 "started": time.strftime("%Y-%m-%d %H:%M:%S")}
    try:
        proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--point", kind, *args],
                              capture_output=True, text=True, timeout=cap, env=env, cwd=ROOT)
        if proc.returncode == 0:
            row.update(json.loads(proc.stdout.strip().splitlines()[-1]))
            row["status"] = "ok"
        else:
            row.update(status="error", error=proc.stderr.strip().splitlines()[-1:] or [f"exit {proc.returncode}"])
    except subprocess.TimeoutExpired:
        row["status"] = "killed"
    row["wall_total"] = time.perf_counter() - t0
    row["load_after"] = os.getloadavg()[0]
    return row


def _slope(points: list[tuple[float, float]]) -> float | None:
    import numpy as np

    pts = [(n, t) for n, t in points if n >= 20 and t and t > 0]
    if len(pts) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def _load(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _latest(rows: list[dict]) -> dict[tuple, dict]:
    out: dict[tuple, dict] = {}
    for r in rows:
        out[(r["kind"], *r["args"])] = r
    return out


def tables(rows: list[dict]) -> str:
    """Markdown tables of the design and certification points (the latest row of each point)."""
    latest = _latest(rows)
    design = [r for k, r in latest.items() if k[0] == "design"]
    ns = sorted({int(r["args"][1]) for r in design})
    methods = list(dict.fromkeys(r["args"][0] for r in design))
    lines = ["| method | " + " | ".join(f"n = {n}" for n in ns) + " | slope (cpu) |",
             "|---|" + "---|" * (len(ns) + 1)]
    for m in methods:
        cells, pts = [], []
        for n in ns:
            r = latest.get(("design", m, str(n)))
            if r is None:
                cells.append("-")
            elif r["status"] == "killed":
                cells.append(f"> {r['cap']:g} s wall (killed; load {r['load_before']:.1f})")
            elif r["status"] != "ok":
                cells.append(f"error: {' '.join(r.get('error', []))[:60]}")
            else:
                cpu = r["design_cpu"] + r["certify_cpu"]
                wall = r["design_wall"] + r["certify_wall"]
                pts.append((n, cpu))
                ratio = "-" if r["ratio"] is None else f"{r['ratio']:.5f}"
                dm = "" if r["design_states"] == n else f", model {r['design_states']}"
                cells.append(f"cpu {cpu:.3g} s / wall {wall:.3g} s (load {r['load_before']:.1f}); "
                             f"{ratio}; {r['verdict']}{dm}")
        s = _slope(pts)
        lines.append(f"| {m} | " + " | ".join(cells) + f" | {'-' if s is None else f'{s:.2f}'} |")
    cert = sorted((int(k[1]), r) for k, r in latest.items() if k[0] == "certify")
    if cert:
        lines += ["", "| n | certify_spr cpu (s) | wall (s) | load | verdict |", "|---|---|---|---|---|"]
        for n, r in cert:
            if r["status"] == "ok":
                lines.append(f"| {n} | {r['certify_cpu']:.4g} | {r['certify_wall']:.4g} | {r['load_before']:.1f} | "
                             f"{r['verdict']} |")
            else:
                lines.append(f"| {n} | {r['status']} | | {r['load_before']:.1f} | |")
        s = _slope([(n, r.get("certify_cpu")) for n, r in cert if r["status"] == "ok"])
        lines.append(f"\ncertification slope (cpu, n >= 20): {'-' if s is None else f'{s:.2f}'}")
    return "\n".join(lines)


def figure(rows: list[dict], path: Path) -> Path:
    """The log-log figure: design CPU time (design + certification) and certification CPU time against n."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    latest = _latest(rows)
    fig = Figure(figsize=(10.0, 4.4), layout="constrained")
    ax_d, ax_c = fig.subplots(1, 2)
    methods = list(dict.fromkeys(k[1] for k in latest if k[0] == "design"))
    for i, m in enumerate(methods):
        pts = sorted((int(k[2]), r["design_cpu"] + r["certify_cpu"]) for k, r in latest.items()
                     if k[0] == "design" and k[1] == m and r["status"] == "ok")
        killed = sorted(int(k[2]) for k, r in latest.items() if k[0] == "design" and k[1] == m and r["status"] == "killed")
        if not pts:
            continue
        s = _slope(pts)
        style = "-" if i < 10 else "--"
        line, = ax_d.loglog(*zip(*pts), "o" + style, ms=4, label=f"{m} (slope {'-' if s is None else f'{s:.2f}'})")
        for n in killed:
            ax_d.loglog([n], [latest[("design", m, str(n))]["cap"]], "x", color=line.get_color(), ms=8)
    ax_d.axhline(60.0, color="k", ls=":", lw=0.8)
    ax_d.axhline(300.0, color="k", ls="--", lw=0.8)
    ax_d.text(1.0, 60.0, "60 s (target at n = 100) ", ha="right", va="bottom", fontsize=7, transform=ax_d.get_yaxis_transform())
    ax_d.text(1.0, 300.0, "5 min (target at n = 200) ", ha="right", va="bottom", fontsize=7,
              transform=ax_d.get_yaxis_transform())
    ax_d.set_xlabel("plant order n (pinned_beam(1, n_modes=n/2))")
    ax_d.set_ylabel("CPU seconds (design + certification)")
    ax_d.set_title("design time against n (x: killed at the cap)", fontsize=10)
    ax_d.grid(True, which="both", alpha=0.3)
    ax_d.legend(fontsize=7, loc="center left")
    cert = sorted((int(k[1]), r["certify_cpu"]) for k, r in latest.items() if k[0] == "certify" and r["status"] == "ok")
    if cert:
        s = _slope(cert)
        ax_c.loglog(*zip(*cert), "o-", ms=4, label=f"certify_spr, auto (slope {'-' if s is None else f'{s:.2f}'})")
        ax_c.legend(fontsize=8)
    ax_c.set_xlabel("system order n (SPR by construction)")
    ax_c.set_ylabel("CPU seconds (median of 3)")
    ax_c.set_title("certification time against n", fontsize=10)
    ax_c.grid(True, which="both", alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--point", nargs="+", help=argparse.SUPPRESS)
    ap.add_argument("--methods", nargs="+", default=list(DEFAULT_METHODS))
    ap.add_argument("--n", type=int, nargs="+", default=[10, 20, 50, 100, 200])
    ap.add_argument("--cert-n", type=int, nargs="+", default=[10, 20, 50, 100, 200, 500, 1000])
    ap.add_argument("--cap", type=float, default=900.0, help="wall-time cap per point (seconds)")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "scale.jsonl")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "figures" / "scale.png")
    ap.add_argument("--plot-only", action="store_true")
    ap.add_argument("--skip-done", action="store_true", help="skip points that already have an ok row in --out")
    args = ap.parse_args(argv)
    if args.point:
        kind, *rest = args.point
        res = _design_point(rest[0], int(rest[1])) if kind == "design" else _certify_point(int(rest[0]))
        print(json.dumps(res))
        return 0
    if not args.plot_only:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        done = {k for k, r in _latest(_load(args.out)).items() if r["status"] == "ok"} if args.skip_done else set()
        todo = [("design", [m, str(n)]) for n in args.n for m in args.methods]
        todo += [("certify", [str(n)]) for n in args.cert_n]
        print(f"# {len(todo)} points; cap {args.cap:g} s wall each; BLAS threads "
              f"{os.environ.get('OPENBLAS_NUM_THREADS')}; {os.cpu_count()} CPUs (shared machine)", flush=True)
        for kind, a in todo:
            if (kind, *a) in done:
                continue
            row = _run_point(kind, a, args.cap)
            with open(args.out, "a", encoding="utf-8") as fh:
                fh.write(json.dumps(row) + "\n")
            brief = {k: row.get(k) for k in ("status", "design_cpu", "design_wall", "certify_cpu", "ratio", "verdict",
                                             "design_states", "load_before")}
            print(kind, *a, json.dumps(brief), flush=True)
    rows = _load(args.out)
    print(tables(rows))
    print("figure:", figure(rows, args.figure))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
