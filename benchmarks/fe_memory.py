"""Benchmark: peak memory of the sparse factorizations per stored entry of L (the coefficients of the estimates).

Each point runs in a fresh subprocess and reports ``VmHWM`` (the peak resident set, C allocations included)
beyond the resident set just before the measured call (model and matrices already built):

* ``splu``: :func:`lmispr.sparse_factor.budgeted_splu` of the real matrix and one solve;
* ``splu_complex``: the same for ``K - w^2 M + j w D`` (partial pivoting);
* ``definite``: :func:`lmispr.certify.structure.definiteness.check_definite` (two factorizations and the
  rounding bound).

Usage: ``python benchmarks/fe_memory.py [--structure plate|beam|truss] [--n N ...]``; prints one JSON line per
point: nnz(L) counted, nnz(L) of SuperLU, peak bytes, bytes per nnz(L) and the coefficient in use.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _status(key: str) -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return float(line.split()[1]) * 1024.0
    return float("nan")


def _reset_hwm() -> None:
    try:                                   # "5" resets the peak RSS (Linux >= 4.0)
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass


def _model(structure: str, n: int):
    from lmispr.plants import SecondOrderModel, fe_beam, fe_plate, fe_truss

    if structure == "plate":
        return fe_plate(n)
    if structure == "truss":
        return fe_truss(n)
    if structure == "beam":
        return fe_beam(n)
    raise ValueError(f"structure must be plate, beam or truss, found {structure!r}")


def point(what: str, structure: str, n: int) -> dict:
    import numpy as np

    from lmispr.certify.structure.definiteness import DEFINITE_BYTES_PER_FILL, check_definite
    from lmispr.sparse_factor import SPLU_BYTES_PER_FILL, budgeted_splu, plan_factor

    m = _model(structure, n)
    K, M, D = m.sparse("K").tocsc(), m.sparse("M").tocsc(), m.sparse("D").tocsc()
    X = K if what != "splu_complex" else (K - 4.0 * M + 2j * D).tocsc()
    plan = plan_factor(X, "X", kind="complex" if what == "splu_complex" else "real")
    base = _status("VmRSS")
    _reset_hwm()
    t0 = time.perf_counter()
    if what == "definite":
        t = check_definite(K, "K")
        nnz_lu = t.factor_nnz
        coef = DEFINITE_BYTES_PER_FILL
    else:
        f = budgeted_splu(X, "X", plan=plan, diag_pivot_thresh=0.0 if what == "splu" else None)
        f.solve(np.ones((X.shape[0], 4), dtype=X.dtype))
        nnz_lu = int(f.lu.L.nnz + f.lu.U.nnz)
        coef = SPLU_BYTES_PER_FILL["complex" if what == "splu_complex" else "real"]
    secs = time.perf_counter() - t0
    peak = _status("VmHWM") - base
    return {"what": what, "structure": structure, "n": n, "n_dof": m.n_dof, "nnz_a": plan.nnz_a,
            "nnz_l": plan.nnz_l, "ordering": plan.ordering, "nnz_lu_superlu": nnz_lu, "peak_bytes": peak,
            "bytes_per_nnz_l": peak / plan.nnz_l, "coefficient": coef, "seconds": secs,
            "load": os.getloadavg()[0]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--structure", default="plate", choices=("plate", "beam", "truss"))
    ap.add_argument("--n", type=int, nargs="+", default=[20, 40])
    ap.add_argument("--what", nargs="+", default=["splu", "splu_complex", "definite"])
    ap.add_argument("--point", nargs=3, metavar=("WHAT", "STRUCTURE", "N"))
    a = ap.parse_args(argv)
    if a.point:
        print(json.dumps(point(a.point[0], a.point[1], int(a.point[2]))))
        return 0
    env = {**os.environ, "PYTHONPATH": str(HERE.parent) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    for n in a.n:
        for w in a.what:
            p = subprocess.run([sys.executable, __file__, "--point", w, a.structure, str(n)], capture_output=True,
                               text=True, env=env, check=False)
            print(p.stdout.strip().splitlines()[-1] if p.returncode == 0 else json.dumps(
                {"what": w, "n": n, "error": p.stderr.strip().splitlines()[-1:]}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
