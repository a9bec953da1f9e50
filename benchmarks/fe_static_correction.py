"""The static correction of the modal design model, measured (docs/guide/fe-scale.md, issue 23).

Usage::

    python benchmarks/fe_static_correction.py beam|truss DOF K1,K2,... all|tf|fixed|design OUT.jsonl

For each ``k`` with the correction off and on (``lmispr.design.fe._design_plant``):

* ``tf``: the collocated compliance of the design model against the full model (sparse solves) on
  ``[0, w_k]``: relative error at DC, relative L2 error, largest pointwise relative error;
* ``fixed``: the design model's closed-loop ``J2`` with a fixed controller (the beam: the stored
  ``benchmarks/results/fe_scale_ctrl_<DOF>.json``, which exists for DOF 1000 and 10000; the truss:
  ``(-4I, I, 3I)``);
* ``design``: ``convex-ritz-scp`` (quick, seed 0) on the design model, ``certify_loop`` and
  ``full_model_h2`` on the full model (``J2M`` environment variable: the route, default ``auto``).

One JSON line per case, with the load average before and after.
"""
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from lmispr.design.fe import _design_plant, _solve, full_model_h2
from lmispr.h2 import closed_loop
from lmispr.plants import fe_beam, fe_truss

struct, dof, ks, stage = sys.argv[1], int(sys.argv[2]), [int(x) for x in sys.argv[3].split(",")], sys.argv[4]
out = sys.argv[5]
model = fe_beam(dof // 2) if struct == "beam" else fe_truss(max(1, dof // 12))
def load():
    return os.getloadavg()[0]

def h2_plant(plant, ctrl, Kp=None):
    cl = closed_loop(plant, ctrl, Kp)
    A, B, C = cl.Azw, cl.Bzw, cl.Czw
    if np.max(np.linalg.eigvals(A).real) >= 0:
        return math.inf
    X = sla.solve_continuous_lyapunov(A, -B @ B.T)
    return float(math.sqrt(max(np.trace(C @ X @ C.T), 0)))

def tf_err(plant, k_w):
    # position output B'q from u: full vs design model; grid on [0, w_k]
    ws = np.concatenate([[0.0], np.linspace(1e-3, 1.0, 400) * k_w])
    c = {"K": model.sparse("K"), "M": model.sparse("M"), "D": model.sparse("D"), "B": model.dense("B")}
    B = model.dense("B")
    A, B2 = plant.A, plant.B2
    n = A.shape[0]
    Cpos = plant.C1[:B.shape[1]] / 1.0
    num = den = 0.0; dc = None; mx = 0.0
    for w in ws:
        Gf = B.T @ _solve(c, w)
        Gr = Cpos @ np.linalg.solve(1j * w * np.eye(n) - A, B2)
        e = np.linalg.norm(Gf - Gr); g = np.linalg.norm(Gf)
        if w == 0: dc = e / g
        num += e * e; den += g * g; mx = max(mx, e / g)
    return dc, math.sqrt(num / den), mx

def ctrl_fixed():
    if struct == "beam":
        d = json.loads((Path(__file__).parent / "results" / f"fe_scale_ctrl_{dof}.json").read_text())
        return tuple(np.array(d[x]) for x in ("Ac", "Bc", "Cc")), None
    m = model.n_inputs
    return (-4 * np.eye(m), np.eye(m), 3 * np.eye(m)), None

rec_base = {"structure": struct, "dof": model.n_dof, "m": model.n_inputs}
for k in ks:
    for sc in (False, True):
        t0 = time.perf_counter(); l0 = load()
        plant = _design_plant(model, None, k, sc)
        tr = time.perf_counter() - t0
        wk = plant.metadata["frequencies"][k - 1]
        r = dict(rec_base, k=k, static=sc, n_design_dof=plant.n // 2, reduce_s=tr,
                 static_fraction=plant.metadata.get("static_fraction"))
        if stage in ("tf", "all"):
            r["dc_err"], r["band_l2_err"], r["band_max_err"] = tf_err(plant, wk)
        if stage in ("fixed", "all"):
            ctrl, Kp = ctrl_fixed()
            r["J2_design_fixed"] = h2_plant(plant, ctrl, Kp)
        if stage in ("design",):
            from studies.registry import REGISTRY
            fn = REGISTRY.methods["convex-ritz-scp"].resolve()
            t1 = time.perf_counter()
            res = fn(plant, quick=True, seed=0)
            r["design_s"] = time.perf_counter() - t1
            r["J2_design"] = float(res.J2); r["order"] = int(res.order)
            r["spr"] = str(res.verdict)
            ctrl = (res.Ac, res.Bc, res.Cc)
            from lmispr.certify.loop import certify_loop
            lc = certify_loop(model, ctrl, res.Kp)
            r["loop"] = lc.verdict.value
            t1 = time.perf_counter()
            f = full_model_h2(model, ctrl, Kp=res.Kp, method=os.environ.get("J2M", "auto"))
            r.update(J2_full=f.J2, J2_full_err=f.error, J2_method=f.method, J2_s=time.perf_counter() - t1)
        r["load"] = (l0, load())
        print(json.dumps(r), flush=True)
        with open(out, "a") as fh:
            fh.write(json.dumps(r) + "\n")
