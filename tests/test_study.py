"""The comparative study end to end: registry, jobs, ranking, outputs, figures, CLI.

The quick study runs end to end into a temporary directory, on every
registered plant and method that exists in this build (the CI run), plus
test-only fake methods defined here at module level (so that spawned worker
processes can import them): a first-order rate feedback, a Ritz-like method
with an order evolution, one that raises, one that is not applicable, one
that kills its worker process, and a registered method whose module does not
exist. The checks on the real methods are structural (a real method that
fails is a ranking row with verdict "error", which the study must survive);
the numerical checks (J2 recomputed from the files, tip-mass boundaries,
ordering) apply to every design.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import lmispr
from lmispr.design.result import NotApplicable, make_result
from lmispr.parameterizations.ritz import ritz_realization
from studies import cli
from studies.registry import Registry, Unavailable, default_registry, resolve_target
from studies.jobs import Job, certification_available, run_job
from studies.ranking import rank
from studies.results import RANKING_COLUMNS, JobOutcome
from studies.robustness import RobustnessSettings, closed_loop_h2, stability_interval
from studies.run import run_study

REPO = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- fake methods
def _rate_parameters(plant):
    if plant.has_prewrap:  # the paper's Table 2 first-order controller
        return 67.5816, 147.0903, 2.1565
    return 10.0, 5.0, None


def design_fake_rate(plant, *, quick=False, seed=0):
    """First-order rate feedback g(s) = k / (s + a) on every channel (SPR for a, k > 0)."""
    a, k, Kp = _rate_parameters(plant)
    m = plant.m
    # certify=False: the study must certify the design itself
    return make_result("fake-rate", plant, (-a * np.eye(m), np.eye(m), k * np.eye(m)), Kp, family="baseline",
                       message=f"quick={quick} seed={seed}", certify=False)


def design_fake_ritz(plant, *, quick=False, seed=0):
    """A Ritz controller grown from n = 1 to 3 with fixed numbers, reporting its evolution."""
    if not plant.is_siso:
        raise NotApplicable("the fake Ritz method is SISO only")
    a, k, Kp = _rate_parameters(plant)
    evolution, ctrl = [], None
    for n in (1, 2, 3):
        h = np.array([k, 0.1 * k, 0.05 * k][:n])
        Ac, Bc = ritz_realization(a, n)
        ctrl = (Ac, Bc, h[None, :])
        evolution.append({"n": n, "J2": lmispr.h2_norm(plant, ctrl, Kp), "Kp": Kp, "a": a, "h": h.tolist()})
    return make_result("fake-ritz", plant, ctrl, Kp, family="paper", info={"evolution": evolution}, certify=False)


def design_fake_fails(plant, *, quick=False, seed=0):
    raise RuntimeError("boom: the fake method always fails")


def design_fake_not_applicable(plant, *, quick=False, seed=0):
    raise NotApplicable("the fake method needs a plant it never gets")


def design_fake_crash(plant, *, quick=False, seed=0):
    os._exit(3)  # kills the worker process outright


def design_fake_hangs(plant, *, quick=False, seed=0):
    """Never returns, and swallows every Exception on the way (as a careless optimiser loop would)."""
    while True:
        try:
            time.sleep(0.01)
        except Exception:  # noqa: BLE001 - the time limit must get through this
            pass


def _registry() -> Registry:
    reg = default_registry()
    reg.register_method("fake-rate", design_fake_rate, family="baseline")
    reg.register_method("fake-ritz", design_fake_ritz, family="paper")
    reg.register_method("fake-fails", design_fake_fails, family="convex")
    reg.register_method("fake-na", design_fake_not_applicable, family="baseline")
    reg.register_method("fake-crash", design_fake_crash, family="baseline")
    reg.register_method("fake-hangs", design_fake_hangs, family="baseline")
    reg.register_method("not-yet", "lmispr.design.module_not_written_yet:design", family="paper")
    return reg


FAKES = ["fake-rate", "fake-ritz", "fake-fails", "fake-na", "not-yet"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The quick study of every available plant and method, plus the fakes."""
    reg = _registry()
    out = tmp_path_factory.mktemp("study")
    methods = [m for m in reg.methods if m not in ("fake-crash", "fake-hangs")]
    # the nonlinear two-link step has its own test below (it would double the run time here)
    res = run_study(None, methods, out, quick=True, jobs=2, seed=7, registry=reg, progress=False, nonlinear=False,
                    command="pytest quick study")
    return res


def _recompute_J2(plant_file: Path, ctrl_file: Path) -> tuple[float, float]:
    """J2 from the two JSON files alone, with the closed-loop conventions of lmispr.h2 (numpy/scipy only).

    ``u = -Kp Cp x - Cc xc`` and ``z`` penalises the total command: ``A <- A - B2 Kp Cp``,
    ``C1 <- C1 - D12 Kp Cp``. Returns J2 and the relative tolerance to which a second
    Lyapunov solver can be held.
    """
    P = json.loads(plant_file.read_text())
    C = json.loads(ctrl_file.read_text())
    A, B1, B2, C1, D12, C2, D21 = (np.array(P[k], float) for k in ("A", "B1", "B2", "C1", "D12", "C2", "D21"))
    n, m, p = A.shape[0], B2.shape[1], C2.shape[0]
    nc = C["order"]
    Ac = np.array(C["Ac"], float).reshape(nc, nc)
    Bc = np.array(C["Bc"], float).reshape(nc, p)
    Cc = np.array(C["Cc"], float).reshape(m, nc)
    if C["Kp"] is not None:
        K = np.array(C["Kp"], float) * (np.eye(m) if np.ndim(C["Kp"]) == 0 else 1.0)
        KCp = K @ np.array(P["Cp"], float)
        A, C1 = A - B2 @ KCp, C1 - D12 @ KCp
    Azw = np.block([[A, -B2 @ Cc], [Bc @ C2, Ac]])
    Bzw = np.vstack([B1, Bc @ D21])
    Czw = np.hstack([C1, -D12 @ Cc])
    if np.max(np.linalg.eigvals(Azw).real) >= 0:
        return math.inf, 0.0
    Pg = sla.solve_continuous_lyapunov(Azw.T, -Czw.T @ Czw)
    # A different Lyapunov solver agrees to ~1e-12 on a well-scaled loop; a
    # loop with ||Azw|| ~ 1e7 (h2-optimal on the single-link arm drives Kp to
    # 1e4) is ill-conditioned, and the two solvers then agree to ~1e-5.
    rtol = 1e-8 if np.linalg.norm(Azw, 1) < 1e4 else 1e-4
    return float(np.sqrt(np.trace(Bzw.T @ Pg @ Bzw))), rtol


# --------------------------------------------------------------------------- the quick study
def test_every_output_file_exists(study):
    out = study.out
    for f in ("ranking.csv", "ranking.md", "report.md", "ritz_evolution.csv", "robustness.csv", "study.log"):
        assert (out / f).is_file(), f
    plants = list(study.plants)
    assert sorted(p.stem for p in (out / "plants").glob("*.json")) == sorted(plants)
    ok = {(o.plant, o.method) for o in study.outcomes if o.status == "ok"}
    assert {tuple(p.stem.split("__")) for p in (out / "controllers").glob("*.json")} == ok
    figs = {p.name for p in (out / "figures").glob("*.png")}
    assert {"ranking.png", "ritz_evolution.png"} <= figs
    for p in plants:
        model = study.plants[p]
        if model.is_siso:
            assert f"{p}_bode.png" in figs
            assert f"{p}_fake-ritz_evolution_bode.png" in figs
        else:
            assert f"{p}_sigma_hermitian.png" in figs
        if study.plant_specs[p].manipulator:
            assert f"{p}_robustness.png" in figs
    if "single-link" in plants:
        for m in ("h2-optimal", "fake-rate", "fake-ritz"):
            assert f"single-link_response_{m}.png" in figs
    for f in (out / "figures").glob("*.png"):
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 5000


def test_ranking_columns_rows_and_order(study):
    df = pd.read_csv(study.out / "ranking.csv")
    assert tuple(df.columns) == RANKING_COLUMNS
    plants = list(study.plants)
    assert list(dict.fromkeys(df["plant"])) == plants
    ran = {(o.plant, o.method) for o in study.outcomes if o.status in ("ok", "error")}
    assert set(zip(df["plant"], df["method"])) == ran and len(df) == len(ran)
    for p in plants:
        g = df[df["plant"] == p].reset_index(drop=True)
        # not-applicable and unavailable methods are left out; failures are rows with verdict "error"
        expected = {"h2-optimal", "fake-rate", "fake-fails"} | ({"fake-ritz"} if study.plants[p].is_siso else set())
        assert expected <= set(g["method"]) and not {"fake-na", "not-yet"} & set(g["method"])
        assert g.loc[0, "verdict"] != "error", "the reference row must not fail"
        assert g.loc[0, "method"] == "h2-optimal" and g.loc[0, "J2_over_H2"] == pytest.approx(1.0)
        err = g[g["method"] == "fake-fails"].iloc[0]
        assert err["verdict"] == "error" and math.isnan(err["J2"]) and err["family"] == "convex"
        n_err = int((g["verdict"] == "error").sum())
        assert (g["verdict"].iloc[len(g) - n_err:] == "error").all()  # errors last
        rest = g.iloc[1:len(g) - n_err]
        cert = (rest["verdict"] == "certified").to_numpy()
        assert not np.any(np.diff(cert.astype(int)) > 0), "certified designs come first"
        for block in (rest[cert], rest[~cert]):
            assert np.all(np.diff(block["J2"].to_numpy()) >= 0), "sorted by J2 within a block"
        ref = g.loc[0, "J2"]
        assert_allclose(g["J2_over_H2"].dropna(), g["J2"].dropna() / ref, rtol=1e-12)
        robust = g[["stable_tip_mass_min", "stable_tip_mass_max", "J2_tip_mass_1.5"]]
        if study.plant_specs[p].manipulator:
            ok = g[(g["verdict"] != "error") & np.isfinite(g["J2"])]
            assert np.all(ok["stable_tip_mass_min"] <= 1.0) and np.all(ok["stable_tip_mass_max"] >= 1.0)
            assert np.all(ok["stable_tip_mass_min"] >= 0.1) and np.all(ok["stable_tip_mass_max"] <= 10.0)
        else:
            assert robust.isna().all().all(), "the robustness columns are empty for the beams"
    assert set(df["family"]) <= {"paper", "convex", "baseline"}
    if certification_available():
        assert "not-checked" not in set(df["verdict"]), "the study certifies designs the method left unchecked"


def test_ranking_md_has_exactly_the_columns_per_plant(study):
    text = (study.out / "ranking.md").read_text()
    header = "| " + " | ".join(RANKING_COLUMNS) + " |"
    assert text.count(header) == len(study.plants)
    for p in study.plants:
        assert f"## {p}" in text


def test_J2_is_recomputable_from_the_json_files_alone(study):
    out = study.out
    df = pd.read_csv(out / "ranking.csv")
    n = 0
    for f in sorted((out / "controllers").glob("*.json")):
        rec = json.loads(f.read_text())
        for k in ("Ac", "Bc", "Cc", "Kp", "J2", "order", "verdict", "P", "seconds"):
            assert k in rec, (f.name, k)
        plant_file = (f.parent / rec["plant_file"]).resolve()
        assert plant_file == (out / "plants" / f"{rec['plant']}.json").resolve()
        J2, rtol = _recompute_J2(plant_file, f)
        stored = math.inf if rec["J2"] is None else rec["J2"]
        assert_allclose(J2, stored, rtol=rtol)
        # and exactly with the library's own H2 norm on the reloaded plant
        model = lmispr.GeneralizedPlant.from_dict(json.loads(plant_file.read_text()))
        assert_allclose(lmispr.h2_norm(model, (np.array(rec["Ac"]).reshape(rec["order"], -1),
                                               np.array(rec["Bc"]).reshape(rec["order"], model.p),
                                               np.array(rec["Cc"]).reshape(model.m, rec["order"])), rec["Kp"]),
                        stored, rtol=1e-12)
        row = df[(df["plant"] == rec["plant"]) & (df["method"] == rec["method"])].iloc[0]
        assert_allclose(row["J2"], stored, rtol=1e-12)
        assert row["verdict"] == rec["verdict"] and row["order"] == rec["order"]
        n += 1
    assert n >= 3 * len(study.plants) - sum(not m.is_siso for m in study.plants.values())


def test_plant_files_follow_the_architecture_format(study):
    for name, model in study.plants.items():
        d = json.loads((study.out / "plants" / f"{name}.json").read_text())
        assert set(d) == {"A", "B1", "B2", "C1", "D12", "C2", "D21", "Cp", "name", "metadata"}
        assert d["name"] == name
        assert (d["Cp"] is None) == (not model.has_prewrap)
        assert_allclose(np.array(d["A"]), model.A, rtol=0, atol=0)
        assert "study_constructor" in d["metadata"]


def test_methods_receive_quick_and_seed(study):
    rec = json.loads((study.out / "controllers" / f"{next(iter(study.plants))}__fake-rate.json").read_text())
    assert rec["message"] == "quick=True seed=7"


def test_ritz_evolution_csv(study):
    ev = pd.read_csv(study.out / "ritz_evolution.csv")
    assert list(ev.columns[:6]) == ["plant", "n", "J2", "Kp", "a", "h1"] and ev.columns[-1] == "method"
    siso = [p for p, m in study.plants.items() if m.is_siso]
    assert set(siso) <= set(ev["plant"])
    for p in siso:
        g = ev[(ev["plant"] == p) & (ev["method"] == "fake-ritz")]
        assert g["n"].tolist() == [1, 2, 3]
        assert g["h1"].notna().all() and g["h3"].notna().sum() == 1
        plant = study.plants[p]
        row = g.iloc[1]  # n = 2: recompute from the table alone
        Ac, Bc = ritz_realization(float(row["a"]), 2)
        Kp = None if pd.isna(row["Kp"]) else float(row["Kp"])
        assert_allclose(lmispr.h2_norm(plant, (Ac, Bc, [[row["h1"], row["h2"]]]), Kp), row["J2"], rtol=1e-10)


def test_tip_mass_boundaries_are_real_boundaries(study):
    rob = pd.read_csv(study.out / "robustness.csv")
    assert list(rob.columns) == ["plant", "method", "tip_mass_factor", "stable", "J2"]
    spec = study.plant_specs.get("single-link")
    if spec is None:
        pytest.skip("single-link plant not available")
    o = next(o for o in study.outcomes if o.plant == "single-link" and o.method == "fake-rate")
    r = o.robustness
    ctrl = (np.array(o.result["Ac"]), np.array(o.result["Bc"]), np.array(o.result["Cc"]))
    rtol = RobustnessSettings.quick().rtol
    Kp = o.result["Kp"]

    def abscissa(f):  # an independent stability test: the eigenvalues of the closed loop
        return np.max(np.linalg.eigvals(lmispr.closed_loop(spec.build_with_tip_mass(f), ctrl, Kp).Azw).real)

    for end, flag, beyond in ((r["stable_tip_mass_min"], r["min_at_grid_end"], 1 / (1 + 2 * rtol)),
                              (r["stable_tip_mass_max"], r["max_at_grid_end"], 1 + 2 * rtol)):
        assert closed_loop_h2(spec.build_with_tip_mass(end), ctrl, Kp)[1] and abscissa(end) < 0
        if not flag:
            assert not closed_loop_h2(spec.build_with_tip_mass(end * beyond), ctrl, Kp)[1]
            assert abscissa(end * beyond) > -1e-6
    J15 = lmispr.h2_norm(spec.build_with_tip_mass(1.5), ctrl, Kp)
    assert_allclose(r["J2_tip_mass_1.5"], J15, rtol=1e-9)
    g = rob[(rob["plant"] == "single-link") & (rob["method"] == "fake-rate")]
    assert len(g) == len(RobustnessSettings.quick().grid())


def test_failures_are_logged_and_reported(study):
    log = (study.out / "study.log").read_text()
    assert "boom: the fake method always fails" in log and "Traceback" in log
    assert "not-yet is unavailable" in log and "module_not_written_yet" in log
    report = (study.out / "report.md").read_text()
    assert "## Skipped" in report and "method not-yet" in report
    jobs = [o for o in study.outcomes if o.method == "fake-na"]
    assert jobs and all(o.status == "not-applicable" for o in jobs)


def test_report_ties_everything_together(study):
    report = (study.out / "report.md").read_text()
    assert "## Ranking" in report and "| " + " | ".join(RANKING_COLUMNS) + " |" in report
    for link in __import__("re").findall(r"!\[[^\]]*\]\(([^)]+)\)", report):
        assert (study.out / link).is_file(), link
    assert "ranking.png" in report
    assert "**Weights**" in report and "**Model parameters**" in report
    if "single-link" in study.plants:
        from studies.report import format_value

        for k, v in study.plants["single-link"].metadata["weights"].items():  # the manipulator weights
            assert f"| {k} | {format_value(float(v), 6)} |" in report
        assert "single-link_response_fake-rate.png" in report
    assert "d12" in report  # the beam weights
    assert "wall time" in report


def test_certify_cli_on_a_controller_file(study, capsys, tmp_path):
    f = study.out / "controllers" / f"{next(iter(study.plants))}__fake-rate.json"
    code = cli.main(["certify", str(f)])
    text = capsys.readouterr().out
    assert "match" in text and "MISMATCH" not in text
    if certification_available():
        assert code == 0 and "verdict: certified" in text  # k/(s+a) with k, a > 0 is SPR
    else:
        assert code == 1 and "certification unavailable" in text
    # a tampered J2 fails the check
    rec = json.loads(f.read_text())
    rec["J2"] *= 1.01
    (study.out / "controllers" / "tampered__x.json").write_text(json.dumps(rec))
    try:
        assert cli.main(["certify", str(study.out / "controllers" / "tampered__x.json")]) == 1
        assert "MISMATCH" in capsys.readouterr().out
    finally:
        (study.out / "controllers" / "tampered__x.json").unlink()
    with pytest.raises(SystemExit) as exc:
        cli.main(["certify", str(tmp_path / "missing.json")])
    assert exc.value.code == 2


# --------------------------------------------------------------------------- units
def test_registry_is_lazy_and_reports_unavailable_methods():
    reg = Registry()
    reg.register_method("later", "lmispr.design.module_not_written_yet:design", family="paper")
    reg.register_method("missing-attr", "baselines.lqg:design_not_there", family="baseline")
    reg.register_method("h2-optimal", "baselines.lqg:design_h2_optimal", family="baseline")
    ok, missing = reg.available_methods()
    assert [m.name for m in ok] == ["h2-optimal"]
    assert "module_not_written_yet" in missing["later"] and "design_not_there" in missing["missing-attr"]
    with pytest.raises(ValueError, match="already registered"):
        reg.register_method("later", "x.y:z", family="paper")
    with pytest.raises(ValueError, match="family"):
        reg.register_method("bad", "x.y:z", family="heuristic")
    with pytest.raises(KeyError, match="registered methods: later, missing-attr, h2-optimal"):
        reg.select_methods(["nope"])
    with pytest.raises(Unavailable, match="is a module"):
        resolve_target("lmispr:plants")
    with pytest.raises(ValueError, match="module-level"):
        reg.register_method("lambda", lambda p: p, family="paper")


def test_default_registry_has_the_study_ids():
    reg = default_registry()
    assert list(reg.plants) == ["single-link", "two-link", "beam1", "beam2", "beam3", "beam4"]
    for name in ("h2-optimal", "paper-third-order", "paper-ritz", "paper-state-space", "convex-ritz-approx",
                 "convex-ritz-scp", "dissipative-lqg", "geromel-gapski", "shimomura-pullen", "published-table2"):
        assert name in reg.methods
    assert reg.methods["published-table2"].plants == ("single-link",)
    assert {m.family for m in reg.methods.values()} == {"paper", "convex", "baseline"}


def test_rank_orders_reference_certified_uncertified_errors():
    def mk(m, J2, v, status="ok"):
        res = None if status != "ok" else {"J2": J2, "order": 2, "verdict": v, "seconds": 0.5}
        return JobOutcome("p", m, "paper", status, result=res, wall_seconds=1.0)

    df = rank([mk("e", None, None, "error"), mk("u2", 1.9, "refuted"), mk("c2", 3.0, "certified"),
               mk("h2-optimal", 1.5, "refuted"), mk("u1", math.inf, "inconclusive"), mk("c1", 2.0, "certified"),
               JobOutcome("p", "na", "paper", "not-applicable")])
    assert df["method"].tolist() == ["h2-optimal", "c1", "c2", "u2", "u1", "e"]
    assert tuple(df.columns) == RANKING_COLUMNS
    assert df.loc[5, "verdict"] == "error" and df.loc[5, "seconds"] == 1.0
    assert df.loc[4, "J2"] == math.inf and df.loc[4, "J2_over_H2"] == math.inf
    assert df[["stable_tip_mass_min", "stable_tip_mass_max", "J2_tip_mass_1.5"]].isna().all().all()
    # without a reference row the ratio is empty
    assert rank([mk("c1", 2.0, "certified")])["J2_over_H2"].isna().all()


@settings(max_examples=60, deadline=None, derandomize=True)
@given(lo=st.floats(0.02, 0.99), hi=st.floats(1.01, 50.0), n=st.integers(2, 30))
def test_stability_interval_finds_the_boundaries(lo, hi, n):
    grid = np.logspace(-1, 1, n)
    rtol = 1e-4
    f_lo, f_hi, lo_end, hi_end = stability_interval(lambda f: lo < f < hi, grid, 1.0, rtol)
    if lo < grid[0]:
        assert lo_end and f_lo == pytest.approx(min(grid[0], 1.0))
    elif lo_end:  # no grid point between lo and 1: the boundary is not seen
        assert not np.any((grid < 1.0) & (grid <= lo))
    else:
        assert lo < f_lo <= lo * (1 + rtol) ** 2
    if hi > grid[-1]:
        assert hi_end and f_hi == pytest.approx(max(grid[-1], 1.0))
    elif not hi_end:
        assert hi / (1 + rtol) ** 2 <= f_hi < hi


def test_closed_loop_h2_is_invariant_under_a_badly_scaled_realization():
    plant = lmispr.plants.single_link()
    g = ([[-67.5816]], [[1.0]], [[147.0903]])
    J2 = lmispr.h2_norm(plant, g, 2.1565)
    assert_allclose(closed_loop_h2(plant, g, 2.1565), (J2, True), rtol=1e-10)
    # the same controller with its state scaled by 1e12: same transfer function, same J2, but
    # ||Azw||_1 ~ 1e12 puts the unbalanced margin -1e-12 ||Azw||_1 below the abscissa (about -0.6)
    bad = ([[-67.5816]], [[1e12]], [[147.0903e-12]])
    assert lmispr.h2_norm(plant, bad, 2.1565) == np.inf
    J2b, stable = closed_loop_h2(plant, bad, 2.1565)
    assert stable and J2b == pytest.approx(J2, rel=1e-9)
    unstable = ([[-5.0]], [[1.0]], [[-50.0]])
    assert closed_loop_h2(plant, unstable, 2.1565) == (np.inf, False)


def test_stability_interval_of_an_unstable_nominal_is_nan():
    lo, hi, a, b = stability_interval(lambda f: f > 2.0, [0.1, 1.0, 10.0])
    assert math.isnan(lo) and math.isnan(hi) and not a and not b


def test_run_job_never_raises():
    reg = _registry()
    beam = reg.plants["beam1"]
    out = run_job(Job(beam, reg.methods["fake-fails"]))
    assert out.status == "error" and "boom" in out.message and "RuntimeError" in out.traceback
    out = run_job(Job(beam, reg.methods["not-yet"]))
    assert out.status == "error" and "unavailable" in out.message
    out = run_job(Job(beam, reg.methods["fake-na"]))
    assert out.status == "not-applicable" and "never gets" in out.message


def test_unknown_ids_are_clear_errors(tmp_path, capsys):
    with pytest.raises(ValueError, match="unknown method 'nope'"):
        run_study(["beam1"], ["nope"], tmp_path, progress=False)
    with pytest.raises(SystemExit) as exc:
        cli.main(["study", "--plants", "beam9", "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert "unknown plant(s) beam9" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["study", "--jobs", "0"])


def test_a_dying_worker_process_does_not_kill_the_study(tmp_path):
    reg = _registry()
    res = run_study(["beam1"], ["h2-optimal", "fake-crash", "fake-rate"], tmp_path, quick=True, jobs=2,
                    registry=reg, figures=False, progress=False)
    v = dict(zip(res.ranking["method"], res.ranking["verdict"]))
    assert v["fake-crash"] == "error"
    assert v["h2-optimal"] != "error" and v["fake-rate"] != "error"
    assert "worker process died" in next(o.message for o in res.outcomes if o.method == "fake-crash")


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_hanging_method_is_stopped_by_the_per_job_time_limit(tmp_path, jobs):
    reg = _registry()
    t0 = time.perf_counter()
    res = run_study(["beam1"], ["h2-optimal", "fake-hangs", "fake-rate"], tmp_path, quick=True, jobs=jobs,
                    registry=reg, figures=False, progress=False, timeout=1.5)
    assert time.perf_counter() - t0 < 60
    v = dict(zip(res.ranking["method"], res.ranking["verdict"]))
    assert v["fake-hangs"] == "error" and v["h2-optimal"] != "error" and v["fake-rate"] == "certified"
    hung = next(o for o in res.outcomes if o.method == "fake-hangs")
    assert "timed out after 1.5 s" in hung.message and 1.4 < hung.wall_seconds < 20
    assert res.settings["timeout"] == 1.5
    assert "timed out" in (tmp_path / "report.md").read_text()


def test_time_limit_arguments(tmp_path, capsys):
    from studies.jobs import JobTimeout, time_limit

    with time_limit(None) as armed:
        assert not armed
    with time_limit(5.0) as armed:
        assert armed                      # pytest runs tests in the main thread
    time.sleep(0.01)                      # the timer was cancelled on exit: no late JobTimeout
    with pytest.raises(JobTimeout):
        with time_limit(0.05):
            sum(1 for _ in iter(int, 1))  # a busy pure-Python loop is interrupted too
    with pytest.raises(ValueError, match="timeout must be a positive number"):
        run_study(["beam1"], ["h2-optimal"], tmp_path, timeout=0, progress=False)
    with pytest.raises(SystemExit):
        cli.main(["study", "--timeout", "-1"])
    assert "expected a number of seconds" in capsys.readouterr().err


def test_dask_local_cluster_gives_the_serial_ranking(tmp_path):
    distributed = pytest.importorskip("distributed")
    reg = _registry()
    methods = ["h2-optimal", "fake-rate", "fake-fails"]
    serial = run_study(["beam1"], methods, tmp_path / "serial", quick=True, jobs=1, registry=reg, figures=False,
                       progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cl:
        res = run_study(["beam1"], methods, tmp_path / "dask", quick=True, dask_scheduler=cl.scheduler_address,
                        registry=reg, figures=False, progress=False)
    pd.testing.assert_frame_equal(res.ranking.drop(columns="seconds"), serial.ranking.drop(columns="seconds"))
    assert "Dask scheduler" in (tmp_path / "dask" / "report.md").read_text()


def test_python_dash_m_studies(tmp_path):
    out = tmp_path / "res"
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, "-m", "studies", "--plants", "beam2", "beam3", "--methods", "h2-optimal",
                           "--quick", "--jobs", "2", "--no-progress", "--out", str(out)],
                          capture_output=True, text=True, cwd=REPO, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "study finished" in proc.stdout
    df = pd.read_csv(out / "ranking.csv")
    assert df["method"].tolist() == ["h2-optimal"] * 2 and df["plant"].tolist() == ["beam2", "beam3"]
    assert (out / "figures" / "beam2_bode.png").is_file()
    assert "2 worker processes" in proc.stderr


def design_fake_needs_missing_module(plant, *, quick=False, seed=0):
    import lmispr.module_not_landed_yet  # noqa: F401 - a project module that does not exist


def test_a_method_whose_project_dependency_has_not_landed_is_skipped(tmp_path):
    reg = _registry()
    reg.register_method("fake-needs", design_fake_needs_missing_module, family="convex")
    res = run_study(["beam1"], ["h2-optimal", "fake-needs"], tmp_path, quick=True, jobs=1, registry=reg,
                    figures=False, progress=False)
    assert res.ranking["method"].tolist() == ["h2-optimal"]
    o = next(o for o in res.outcomes if o.method == "fake-needs")
    assert o.status == "unavailable" and "lmispr.module_not_landed_yet" in o.message
    report = (tmp_path / "report.md").read_text()
    assert "method fake-needs on beam1: needs lmispr.module_not_landed_yet" in report


class _ForgedCertificate:
    """A certificate that claims CERTIFIED but fails its own independent check."""

    class verdict:  # noqa: N801 - mimics the Verdict enum member
        value = "certified"

    P = None
    is_spr = True

    def verify(self):
        return False

    def to_dict(self):
        return {"verdict": "certified", "forged": True}


def design_fake_forged_certificate(plant, *, quick=False, seed=0):
    from dataclasses import replace

    r = design_fake_rate(plant, quick=quick, seed=seed)
    return replace(r, method="fake-forged", certificate=_ForgedCertificate())


def test_a_certificate_that_fails_its_independent_check_is_not_ranked_certified(tmp_path):
    reg = _registry()
    reg.register_method("fake-forged", design_fake_forged_certificate, family="baseline")
    res = run_study(["beam1"], ["h2-optimal", "fake-forged"], tmp_path, quick=True, jobs=1, registry=reg,
                    figures=False, progress=False)
    row = res.ranking[res.ranking["method"] == "fake-forged"].iloc[0]
    assert row["verdict"] == "inconclusive"
    rec = json.loads((tmp_path / "controllers" / "beam1__fake-forged.json").read_text())
    assert rec["verified"] is False and "failed its independent check" in rec["message"]


def test_every_certified_design_carries_a_verifiable_certificate(study):
    if not certification_available():
        pytest.skip("lmispr.certify is not in this build")
    from lmispr.certify import Certificate

    n = 0
    for f in (study.out / "controllers").glob("*.json"):
        rec = json.loads(f.read_text())
        if rec["verdict"] == "certified":
            assert rec["verified"] is True and rec["P"] is not None
            assert Certificate.from_dict(rec["certificate"]).verify(), f.name
            n += 1
    assert n > 0


def test_the_two_link_designs_are_simulated_on_the_nonlinear_arm(tmp_path):
    nonlinear = pytest.importorskip("studies.nonlinear")
    reg = _registry()
    if "two-link" not in [p.name for p in reg.available_plants(["two-link"])[0]]:
        pytest.skip("two-link plant not available")
    # fake-rate only: its slow controller integrates in seconds (h2-optimal's fast poles take ~1 min)
    res = run_study(["two-link"], ["fake-rate", "fake-fails"], tmp_path, quick=True, jobs=2, registry=reg,
                    progress=False)
    df = pd.read_csv(tmp_path / "nonlinear.csv")
    assert tuple(df.columns) == tuple(nonlinear.NONLINEAR_COLUMNS)
    assert sorted(zip(df["method"], df["payload_factor"])) == [("fake-rate", 1.0), ("fake-rate", 1.5)]
    assert (tmp_path / "figures" / "two-link_nonlinear_fake-rate.png").is_file()
    report = (tmp_path / "report.md").read_text()
    assert "## Nonlinear two-link tracking" in report and "two-link_nonlinear_fake-rate.png" in report
    assert res.nonlinear is not None and len(res.nonlinear) == 2
