"""Benchmark: finite-element structures at 10^3, 10^4 and 10^5 DOF -- validation, certification, reduction,
design and full-model verification, time and peak memory.

Run: python benchmarks/fe_scale.py [--dof 1000 10000 100000] [--repeat 3] [--out benchmarks/results/fe_scale.jsonl]
                                   [--figure PNG  (default: docs/figures/fe_scale.png for the default --out,
                                                   else the --out path with .png)]
     python benchmarks/fe_scale.py --plot-only

Every (stage, size) point runs in a **child process** (``--point STAGE DOF``)
which reports its wall time (median of ``--repeat`` runs for the fast
stages) and its peak resident memory (``resource.getrusage(RUSAGE_SELF)
.ru_maxrss``, minus the resident size after the imports, so it is the
memory the stage itself needed). The model is the cantilever of
:func:`lmispr.plants.fe_beam` with ``DOF / 2`` elements (tip force, tip
rate; ``nc``: force at mid-span, rate at the tip).

Stages:

``validate``      ``SecondOrderModel(M, D, K, B)`` on the generated matrices (symmetry, shapes, finiteness).
``certify``       collocated ``certify_pr`` + ``verify()`` (the energy certificate).
``refute_nc``     non-collocated ``certify_pr`` (frequency witness) + ``verify()``.
``reduce``        ``modal_model(model, 8)`` (shift-invert ``eigsh``).
``design``        ``convex-ritz-scp`` on the 8-mode design model (its size does not depend on DOF).
``loop``          the controller designed on the 8-mode model, then ``certify_loop`` on the full model (passivity
                  theorem; the definiteness of ``M``, ``K + B Kp B'``, ``D_s`` is proved in double precision or,
                  when that is undecided, in extended precision), with its built-in independent ``verify()``.
``verify_loop``   ``certify_loop`` (passivity theorem) + ``full_model_h2`` (default route) of the designed
                  controller (the controller is designed once per size, outside the timing).
``j2_adi``        full-model ``J2`` of that controller by low-rank ADI (``full_model_h2(method="adi")``).
``j2_quad``       the same by frequency quadrature (``method="quadrature"``).
``j2_split``      the same by the modal split (``method="split"``, ``split_h2``: 32 modes + static correction
                  exactly, the remainder by a coarse quadrature).
``j2_dense``      the same by the dense Lyapunov reference (``dense_reference_h2``, up to 2000 DOF).

The ``j2_*`` stages share one controller per size, designed by the first of them
(``convex-ritz-scp`` on the 8-mode model) and stored in
``benchmarks/results/fe_scale_ctrl_<DOF>.json``, so the three routes see the same
loop. ``--structure truss`` uses :func:`lmispr.plants.fe_truss` with ``DOF / 12``
bays; its ``j2_*`` stages use the fixed controller ``(-4 I, I, 3 I)`` instead.
``--structure plate`` uses :func:`lmispr.plants.fe_plate` (well-conditioned at 10^5 DOF).
``--blas-threads N`` sets ``OPENBLAS_NUM_THREADS``/``OMP_NUM_THREADS`` in the
children (default: unset; on the shared 2-core machine 2 BLAS threads under
load made a 600 x 600 ``eigh`` 40x slower, so the J2 rows were run with 1).

Each row records the 1-minute load average before and after. The figure is
log-log time against DOF per stage with the least-squares slope in the
legend; the Markdown table is printed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STAGES = ("validate", "certify", "refute_nc", "reduce", "design", "loop", "verify_loop", "j2_adi", "j2_quad",
          "j2_dense", "j2_split")
#: ``--structure``: the model of a point (``DOF`` is rounded to the generator's sizes).
STRUCTURES = ("beam", "truss", "plate")
HERE = Path(__file__).resolve().parent


def _rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _controller(model, dof: int, structure: str) -> tuple:
    """The J2 stages' controller: designed once per size and stored, so every route sees the same loop."""
    import numpy as np

    from lmispr.design.convex_ritz import design_convex_ritz_scp
    from lmispr.plants import from_second_order

    if structure != "beam":
        nu = model.n_inputs
        return -4.0 * np.eye(nu), np.eye(nu), 3.0 * np.eye(nu), None
    path = HERE / "results" / f"fe_scale_ctrl_{dof}.json"
    if path.exists():
        d = json.loads(path.read_text())
    else:
        res = design_convex_ritz_scp(from_second_order(model, n_modes=8))
        d = {"Ac": np.asarray(res.Ac).tolist(), "Bc": np.asarray(res.Bc).tolist(), "Cc": np.asarray(res.Cc).tolist(),
             "Kp": None if res.Kp is None else np.asarray(res.Kp).tolist(), "J2_design": float(res.J2)}
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(d))
    return (np.array(d["Ac"]), np.array(d["Bc"]), np.array(d["Cc"]), None if d["Kp"] is None else np.array(d["Kp"]))


def _model(structure: str, dof: int, nc: bool = False):
    """The model of a point: ``fe_beam(dof // 2)``, ``fe_truss(dof // 12)`` or ``fe_plate(n)`` with about ``dof`` DOF."""
    from lmispr.plants import fe_beam, fe_plate, fe_truss

    if structure == "beam":
        return fe_beam(dof // 2, actuators=0.5, sensors=1.0) if nc else fe_beam(dof // 2)
    if nc:
        raise ValueError(f"the non-collocated stage is defined for the beam only, found --structure {structure}")
    if structure == "truss":
        return fe_truss(max(1, dof // 12))
    n = max(1, round((1 + math.sqrt(1 + 4 * dof / 6)) / 2) - 1)       # 6 n (n + 1) = dof
    return fe_plate(n)


def _point(stage: str, dof: int, repeat: int, structure: str = "beam", split_k: int | None = None) -> dict:
    import numpy as np

    import lmispr
    from lmispr.certify.loop import certify_loop
    from lmispr.design.convex_ritz import design_convex_ritz_scp
    from lmispr.design.fe import dense_reference_h2, full_model_h2
    from lmispr.plants import SecondOrderModel, from_second_order, modal_model

    extra: dict = {"structure": structure}
    model = _model(structure, dof, nc=stage == "refute_nc")
    extra["n_dof"] = model.n_dof
    extra["model"] = model.name
    ctrl = None
    if stage.startswith("j2_"):
        ctrl = _controller(model, dof, structure)
    cache = Path(tempfile.gettempdir()) / f"lmispr_fe_scale_ctrl_{structure}_{model.n_dof}.npz"
    if stage in ("verify_loop", "loop"):
        if stage == "loop" and cache.exists():               # the controller of this run's design stage
            z = np.load(cache)
            ctrl = (z["Ac"], z["Bc"], z["Cc"], z["Kp"] if z["Kp"].size else None)
            extra["controller"] = "design stage"
        else:
            try:
                plant = from_second_order(model, n_modes=8)
            except ValueError as exc:
                if stage != "loop" or "did not resolve" not in str(exc):
                    raise
                # the slender 10^5 beam: its modes are unresolved in double precision, so the controller is
                # designed on the 10^4-DOF discretization of the same structure and certified on this one
                plant = from_second_order(_model(structure, 10000), n_modes=8)
                extra["controller"] = "designed on the 10^4-DOF discretization (modes unresolved here)"
            res = design_convex_ritz_scp(plant)
            ctrl = (res.Ac, res.Bc, res.Cc, res.Kp)
    base = _rss_mb()

    def run() -> dict:
        out: dict = {}
        if stage == "validate":
            SecondOrderModel(model.M, model.D, model.K, model.B)
        elif stage in ("certify", "refute_nc"):
            c = lmispr.certify_pr(model)
            out = {"verdict": c.verdict.value, "reason": c.reason, "verified": bool(c.verify()),
                   "factor_nnz": {k: v.get("factor_nnz") for k, v in c.evidence.get("tests", {}).items()}}
        elif stage == "reduce":
            mm = modal_model(model, 8)
            out = {"w1": float(mm.frequencies[0]), "eig_residual": float(mm.residual_rel)}
        elif stage == "design":
            r = design_convex_ritz_scp(from_second_order(model, n_modes=8))
            out = {"J2_design": float(r.J2), "verdict": r.verdict}
            np.savez(cache, Ac=r.Ac, Bc=r.Bc, Cc=r.Cc, Kp=np.zeros(0) if r.Kp is None else np.asarray(r.Kp))
        elif stage == "loop":
            loop = certify_loop(model, ctrl[:3], ctrl[3])
            ev = loop.evidence
            out = {"loop": loop.verdict.value, "loop_reason": loop.reason,
                   "certify_seconds": ev.get("certify_seconds"), "verify_seconds": ev.get("verify_seconds"),
                   "precision": ev.get("precision"), "test_seconds": ev.get("test_seconds"),
                   "factor_nnz": ev.get("factor_nnz")}
        elif stage == "verify_loop":
            t0 = time.perf_counter()
            loop = certify_loop(model, ctrl[:3], ctrl[3])
            t1 = time.perf_counter()
            j2 = full_model_h2(model, ctrl[:3], Kp=ctrl[3])
            out = {"loop": loop.verdict.value, "loop_reason": loop.reason, "loop_seconds": t1 - t0,
                   "J2_full": j2.J2, "J2_error": j2.error, "J2_evaluations": j2.evaluations,
                   "J2_seconds": j2.seconds, "J2_method": j2.method}
        elif stage in ("j2_adi", "j2_quad", "j2_split"):
            j2 = full_model_h2(model, ctrl[:3], Kp=ctrl[3],
                               method={"j2_adi": "adi", "j2_quad": "quadrature", "j2_split": "split"}[stage],
                               split_options=None if split_k is None else {"k": int(split_k)})
            out = {"J2_full": j2.J2, "J2_error": j2.error, "J2_evaluations": j2.evaluations,
                   "J2_message": j2.message}
            if split_k is not None and stage == "j2_split":
                out["split_k"] = int(split_k)
        elif stage == "j2_dense":
            out = {"J2_full": dense_reference_h2(model, ctrl[:3], Kp=ctrl[3], max_dof=2000)}
        return out

    times = []
    n = repeat if stage in ("validate", "certify", "reduce") else 1
    info: dict = {}
    for _ in range(n):
        t0 = time.perf_counter()
        info = run()
        times.append(time.perf_counter() - t0)
    return {"stage": stage, "dof": dof if structure == "beam" else model.n_dof, "seconds": float(np.median(times)),
            "runs": n,
            "peak_mb": max(_rss_mb() - base, 0.0), "rss_after_mb": _rss_mb(), **info, **extra}


def _run_child(stage: str, dof: int, repeat: int, cap: float, structure: str = "beam",
               threads: int | None = None, split_k: int | None = None) -> dict:
    la0 = os.getloadavg()[0]
    cmd = [sys.executable, str(Path(__file__).resolve()), "--point", stage, str(dof), "--repeat", str(repeat),
           "--structure", structure] + ([] if split_k is None else ["--split-k", str(split_k)])
    env = {**os.environ, "PYTHONPATH": str(HERE.parent) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    if threads:
        env.update(OPENBLAS_NUM_THREADS=str(threads), OMP_NUM_THREADS=str(threads))
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=cap, env=env, check=False)
        if p.returncode != 0:
            row = {"stage": stage, "dof": dof, "structure": structure,
                   "error": p.stderr.strip().splitlines()[-1:] or ["?"]}
        else:
            row = json.loads(p.stdout.strip().splitlines()[-1])
    except subprocess.TimeoutExpired:
        row = {"stage": stage, "dof": dof, "structure": structure, "error": f"timeout after {cap} s"}
    row["wall_child"] = time.perf_counter() - t0
    row["load_before"] = la0
    row["load_after"] = os.getloadavg()[0]
    row["structure"] = structure
    row["blas_threads"] = threads
    return row


def _structure(row: dict) -> str:
    """The structure of a result row (older rows call it ``kind``)."""
    return row.get("structure", row.get("kind", "beam"))


def _slope(xs: list[float], ys: list[float]) -> float:
    import numpy as np

    if len(xs) < 2:
        return math.nan
    return float(np.polyfit(np.log10(xs), np.log10(ys), 1)[0])


def _plot(rows: list[dict], figure: Path) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    slopes = {}
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for st in STAGES:
        pts = sorted((r["dof"], r["seconds"], r.get("peak_mb", math.nan)) for r in rows
                     if r.get("stage") == st and "seconds" in r and _structure(r) == "beam"
                     and not (isinstance(r.get("J2_error"), float) and math.isinf(r["J2_error"])))
        if not pts:
            continue
        x = [p[0] for p in pts]
        t = [max(p[1], 1e-4) for p in pts]
        mem = [max(p[2], 0.1) for p in pts]
        s = _slope(x, t)
        slopes[st] = s
        ax[0].loglog(x, t, "o-", label=f"{st} (slope {s:.2f})")
        ax[1].loglog(x, mem, "o-", label=st)
    ax[0].set_xlabel("DOF")
    ax[0].set_ylabel("wall time (s)")
    ax[0].set_title("time per stage (fe_beam, 2 shared cores)")
    ax[1].set_xlabel("DOF")
    ax[1].set_ylabel("peak RSS increase (MB)")
    ax[1].set_title("peak memory per stage")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(figure, dpi=120)
    return slopes


def _table(rows: list[dict], slopes: dict) -> str:
    lines = ["| stage | DOF | seconds | peak MB | result | load (before/after) |", "|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (_structure(r),
                                         STAGES.index(r["stage"]) if r.get("stage") in STAGES else 99, r["dof"])):
        if _structure(r) != "beam":
            r = {**r, "stage": f"{r['stage']} ({_structure(r)})"}
        if "error" in r:
            res = f"error: {r['error']}"
            lines.append(f"| {r['stage']} | {r['dof']} | - | - | {res} | {r['load_before']:.1f}/{r['load_after']:.1f} |")
            continue
        bits = []
        for k in ("verdict", "reason", "verified", "w1", "eig_residual", "loop", "loop_reason", "certify_seconds",
                  "verify_seconds", "J2_full", "J2_error", "J2_design", "J2_seconds", "J2_method", "J2_evaluations",
                  "loop_seconds"):
            if k in r:
                v = r[k]
                bits.append(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}")
        lines.append(f"| {r['stage']} | {r['dof']} | {r['seconds']:.3g} | {r.get('peak_mb', math.nan):.0f} | "
                     f"{', '.join(bits)} | {r['load_before']:.1f}/{r['load_after']:.1f} |")
    lines.append("")
    lines.append("Fitted slopes of log(time) against log(DOF): "
                 + ", ".join(f"{k} {v:.2f}" for k, v in slopes.items()))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dof", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--stages", nargs="+", default=list(STAGES), choices=STAGES)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cap", type=float, default=1200.0)
    ap.add_argument("--out", default=str(HERE / "results" / "fe_scale.jsonl"))
    ap.add_argument("--figure", default=None,
                    help="default: docs/figures/fe_scale.png for the default --out, else the --out path with .png")
    ap.add_argument("--plot-only", action="store_true")
    ap.add_argument("--point", nargs=2, metavar=("STAGE", "DOF"))
    ap.add_argument("--structure", "--model", dest="structure", default="beam", choices=STRUCTURES,
                    help="beam (fe_beam, default), truss (fe_truss) or plate (fe_plate, well-conditioned at 10^5)")
    ap.add_argument("--blas-threads", type=int, default=None)
    ap.add_argument("--split-k", type=int, default=None, help="modes of the j2_split stage (default: split_h2's 32)")
    a = ap.parse_args(argv)
    if a.point:
        print(json.dumps(_point(a.point[0], int(a.point[1]), a.repeat, a.structure, a.split_k)))
        return 0
    out = Path(a.out)
    if not a.plot_only:
        out.parent.mkdir(parents=True, exist_ok=True)
        rows = []
        for dof in a.dof:
            for st in a.stages:
                row = _run_child(st, dof, a.repeat, a.cap, a.structure, a.blas_threads, a.split_k)
                print(json.dumps(row), flush=True)
                rows.append(row)
                with out.open("a") as f:
                    f.write(json.dumps(row) + "\n")
    rows = [json.loads(x) for x in out.read_text().splitlines() if x.strip()]
    latest: dict = {}
    for r in rows:
        latest[(r["stage"], r["dof"], _structure(r))] = r
    rows = list(latest.values())
    default_out = Path(a.out).resolve() == (HERE / "results" / "fe_scale.jsonl").resolve()
    figure = Path(a.figure) if a.figure else (HERE.parent / "docs" / "figures" / "fe_scale.png" if default_out
                                              else out.with_suffix(".png"))
    slopes = _plot(rows, figure)
    print(_table(rows, slopes))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
