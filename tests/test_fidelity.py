"""Spillover: manipulator designs closed on the arms with more modes (studies.fidelity), and the larger plant ids.

The fidelity rows are checked against closed loops built here from the
higher-fidelity plants and an independent Lyapunov solver; the study must
show that the unconstrained H2 optimum of the two-link arm loses stability
on the 6- and 10-mode arms while an SPR design does not.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import scipy.linalg as sla

import lmispr
from baselines.lqg import design_h2_optimal
from baselines.static import design_first_order_rate
from studies import cli
from studies.fidelity import fidelity_rows, fidelity_table, modes_keyword
from studies.registry import default_registry
from studies.results import JobOutcome

TABLE2 = ([[-67.5816]], [[1.0]], [[147.0903]]), 2.1565      # the paper's first-order single-link controller


def _closed_loop(plant, ctrl, Kp):
    """Stability (eigenvalues) and J2 (scipy's Lyapunov solver) of u = -Kp Cp x - G y, z on the total command."""
    Ac, Bc, Cc = (np.atleast_2d(np.asarray(M, float)) for M in ctrl)
    KCp = np.atleast_2d(Kp) @ plant.Cp
    A, C1 = plant.A - plant.B2 @ KCp, plant.C1 - plant.D12 @ KCp
    Acl = np.block([[A, -plant.B2 @ Cc], [Bc @ plant.C2, Ac]])
    if np.max(np.linalg.eigvals(Acl).real) >= 0:
        return False, math.inf
    Bcl = np.vstack([plant.B1, Bc @ plant.D21])
    Ccl = np.hstack([C1, -plant.D12 @ Cc])
    # the arm's entries span eleven decades: balance (exact power-of-two similarity) before solving
    Acl, (d, _) = sla.matrix_balance(Acl, permute=False, separate=True)
    Bcl, Ccl = Bcl / d[:, None], Ccl * d[None, :]
    P = sla.solve_continuous_lyapunov(Acl.T, -Ccl.T @ Ccl)
    return True, float(np.sqrt(np.trace(Bcl.T @ P @ Bcl)))


def test_fidelity_rows_are_the_closed_loops_on_the_larger_arms():
    spec = default_registry().plants["single-link"]
    assert modes_keyword(spec) == ("n_modes", 2)
    ctrl, Kp = TABLE2
    rows = fidelity_rows(spec, ctrl, Kp, (2, 6, 10))          # 2 = the design model itself: skipped
    assert [r["modes"] for r in rows] == [6, 10] and all(r["design_modes"] == 2 for r in rows)
    for r in rows:
        plant = lmispr.plants.single_link(n_modes=r["modes"])
        stable, J2 = _closed_loop(plant, ctrl, Kp)
        assert r["states"] == plant.n and r["stable"] == stable
        assert r["J2"] == pytest.approx(J2, rel=1e-8)
    # the higher-fidelity plants keep the inputs, outputs and weights: same B1/D21 columns, same z rows
    p2, p6 = lmispr.plants.single_link(), lmispr.plants.single_link(n_modes=6)
    assert (p6.nw, p6.nz, p6.m, p6.p) == (p2.nw, p2.nz, p2.m, p2.p)
    np.testing.assert_array_equal(p6.D12, p2.D12)
    np.testing.assert_array_equal(p6.D21, p2.D21)


def test_h2_optimal_loses_stability_on_the_larger_two_link_arms_and_spr_does_not():
    spec = default_registry().plants["two-link"]
    plant = spec.build()
    h2 = design_h2_optimal(plant, certify=False)
    spr = design_first_order_rate(plant)
    assert spr.verdict == "certified"
    bad = fidelity_rows(spec, (h2.Ac, h2.Bc, h2.Cc), h2.Kp)
    good = fidelity_rows(spec, (spr.Ac, spr.Bc, spr.Cc), spr.Kp)
    assert [r["modes"] for r in bad] == [6, 10] == [r["modes"] for r in good]
    assert not any(r["stable"] for r in bad) and all(r["J2"] == math.inf for r in bad)
    assert all(r["stable"] and math.isfinite(r["J2"]) for r in good)
    for r in bad + good:
        big = lmispr.plants.two_link(n_modes_per_link=r["modes"])
        K = h2 if r in bad else spr
        stable, J2 = _closed_loop(big, (K.Ac, K.Bc, K.Cc), K.Kp)
        # the 44-state loop has nearly undamped modes in a model whose entries span eleven decades: two
        # Lyapunov solvers (lmispr's trsyl on the balanced loop, scipy's here) agree to about 5e-5 only
        assert stable == r["stable"] and (J2 == pytest.approx(r["J2"], rel=1e-3) if stable else r["J2"] == math.inf)


def test_fidelity_table_skips_error_rows_and_keeps_the_nominal_J2():
    out = JobOutcome("two-link", "m", "paper", "ok", result={"J2": 6.0, "verdict": "certified"},
                     fidelity=[{"design_modes": 2, "modes": 6, "states": 28, "stable": False, "J2": None},
                               {"error": "boom"}])
    df = fidelity_table([out, JobOutcome("beam1", "m", "paper", "ok", result={"J2": 1.0})])
    assert df.to_dict("records") == [{"plant": "two-link", "method": "m", "family": "paper", "verdict": "certified",
                                      "design_modes": 2, "modes": 6, "states": 28, "stable": False,
                                      "J2": math.inf, "J2_nominal": 6.0}]


def test_study_on_a_larger_plant_id_and_the_spillover_outputs(tmp_path, capsys):
    out = tmp_path / "res"
    code = cli.main(["study", "--plants", "beam1-20", "two-link", "--methods", "h2-optimal", "first-order-rate",
                     "convex-ritz-approx", "--quick", "--jobs", "2", "--no-progress", "--no-nonlinear",
                     "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    rk = pd.read_csv(out / "ranking.csv")
    assert set(rk["plant"]) == {"beam1-20", "two-link"}
    # the 40-state beam: convex-ritz-approx designs on a modal model, J2 is the full plant's
    rec = json.loads((out / "controllers" / "beam1-20__convex-ritz-approx.json").read_text())
    plant = lmispr.GeneralizedPlant.from_dict(json.loads((out / "plants" / "beam1-20.json").read_text()))
    assert plant.n == 40 and rec["design_model"]["states"] < 40 and rec["verdict"] == "certified"
    ctrl = tuple(np.array(rec[k], float) for k in ("Ac", "Bc", "Cc"))
    assert rec["J2"] == pytest.approx(lmispr.h2_norm(plant, ctrl), rel=1e-9)
    # spillover: fidelity.csv, its figure and its report section; h2-optimal is shown unstable
    fid = pd.read_csv(out / "fidelity.csv")
    assert set(fid["plant"]) == {"two-link"} and sorted(set(fid["modes"])) == [6, 10]
    h2 = fid[fid["method"] == "h2-optimal"]
    assert not h2["stable"].any() and fid[fid["method"] == "first-order-rate"]["stable"].all()
    assert (out / "figures" / "fidelity.png").is_file()
    report = (out / "report.md").read_text()
    assert "## Robustness to unmodelled modes" in report and "two-link / h2-optimal (6 modes)" in report
