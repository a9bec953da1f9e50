"""The paper's SQP designs: end to end on small plants, constraint satisfaction, the Ritz evolution."""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

import lmispr
from lmispr.design import sqp
from lmispr.design.sqp import bounds as sqp_bounds
from lmispr.design.sqp import driver as sqp_driver
from lmispr.design.result import DesignResult, NotApplicable
from lmispr.design.sqp import (
    PENALTY,
    SQPSettings,
    design_ritz,
    design_state_space,
    design_third_order,
    first_order_seed,
    kp_bounds,
    optimize,
    ritz_evolution_table,
)
from lmispr.h2 import h2_norm
from lmispr.parameterizations import (
    RitzParameterization,
    ThirdOrderParameterization,
    ritz_spr_minimum,
)
from lmispr.plant import GeneralizedPlant
from toy_plants import toy_arm




def has_certify():
    try:
        import lmispr.certify  # noqa: F401
    except ImportError:
        return False
    return True


def check_result(r, plant, method, order):
    assert isinstance(r, DesignResult)
    assert r.method == method and r.family == "paper" and r.plant == plant.name
    assert r.order == order
    assert np.isfinite(r.J2) and r.J2 > 0
    assert r.J2 == pytest.approx(h2_norm(plant, (r.Ac, r.Bc, r.Cc), r.Kp), rel=1e-12)
    assert r.J2 <= r.history[0] * (1 + 1e-9)
    assert r.seconds > 0
    if plant.Cp is None:
        assert r.Kp is None
    else:
        assert np.linalg.eigvalsh(r.Kp)[0] > 0
    # Every returned design is SPR: the exact test of its parameterization and an independent sweep.
    n = r.Ac.shape[0]
    assert np.max(np.linalg.eigvals(r.Ac).real) < 0
    for w in np.logspace(-3, 5, 300):
        G = r.Cc @ np.linalg.solve(1j * w * np.eye(n) - r.Ac, r.Bc)
        assert np.linalg.eigvalsh(G + G.conj().T)[0] > 0


# ---------------------------------------------------------------- optimiser
def test_optimize_decreases_j2_and_records_history():
    plant = lmispr.plants.pinned_beam(1)
    par = RitzParameterization(N=1, m=1, has_kp=False)
    run = optimize(plant, par, par.pack(a=1.0, h=[1.0]), settings=SQPSettings(tol=1e-10))
    assert run.J2 < run.J2_start
    assert run.history[0] == run.J2_start and run.history[-1] == pytest.approx(run.J2)
    assert all(np.isfinite(run.history))
    # A stationary point: the exact gradient vanishes (relative to J2^2 / |x|).
    _, g, _ = lmispr.parameterizations.j2_and_gradient(plant, par, run.x)
    assert np.linalg.norm(g * par.scales(run.x)) < 1e-4 * run.J2 ** 2


def test_unstable_evaluation_gives_finite_penalty_with_gradient():
    plant = toy_arm(1)
    par = ThirdOrderParameterization(m=1, has_kp=True)
    obj = sqp_driver._Objective(plant, par, np.ones(par.size))
    good = par.pack(a=8.0, b=40.0, c=60.0, k1=1.0, k2=3.0, k3=100.0, Kp=2.0)
    f, g, J2 = obj.evaluate(good)
    assert np.isfinite(J2) and np.all(np.isfinite(g))
    # A huge gain with slow poles destabilises nothing (SPR + passive), so force instability through
    # a non-SPR controller evaluated by a plain parameterization of negative feedback gain.
    bad = RitzParameterization(N=1, m=1, has_kp=True)
    obj2 = sqp_driver._Objective(plant, bad, np.ones(bad.size))
    x_ok = bad.pack(a=5.0, h=[3.0], Kp=2.0)
    obj2.evaluate(x_ok)
    x_bad = bad.pack(a=5.0, h=[-50.0], Kp=2.0)
    assert not np.isfinite(h2_norm(plant, bad.controller(x_bad).controller, 2.0))
    f, g, J2 = obj2.evaluate(x_bad)
    assert J2 == np.inf and np.isfinite(f) and f >= PENALTY
    d = x_bad - x_ok
    assert_allclose(g, 2 * PENALTY * d)
    # NaN input never raises.
    f, g, J2 = obj2.evaluate(np.full(bad.size, np.nan))
    assert np.isfinite(f) and J2 == np.inf


def test_optimize_rejects_an_unstable_start():
    plant = toy_arm(1)
    par = RitzParameterization(N=1, m=1, has_kp=True)
    with pytest.raises(sqp.UnstableStart, match="unstable closed loop"):
        optimize(plant, par, par.pack(a=5.0, h=[-50.0], Kp=2.0))


def test_first_order_seed_is_stable_and_sorted():
    seeds = first_order_seed(toy_arm(1))
    assert len(seeds) >= 1
    assert all(np.isfinite(s.J2) and s.a > 0 and s.h1 >= 0 and s.Kp > 0 for s in seeds)
    assert [s.J2 for s in seeds] == sorted(s.J2 for s in seeds)


def test_kp_bounds():
    par = RitzParameterization(N=2, m=2, has_kp=True)
    box = kp_bounds(par, 5.0)
    assert box[-3][1] == pytest.approx(np.log(5.0)) and box[-2][1] == pytest.approx(np.log(5.0))
    assert box[-1] == (None, None)
    with pytest.raises(ValueError, match="kp_max must be a positive finite gain"):
        kp_bounds(par, -1.0)


# ------------------------------------------------------------------ designs
@pytest.mark.parametrize("design,method,order", [
    (design_third_order, "paper-third-order", 3),
    (design_ritz, "paper-ritz", 3),
    (design_state_space, "paper-state-space", 10),
])
def test_designs_on_the_pinned_beam(design, method, order):
    plant = lmispr.plants.pinned_beam(1)
    kw = {"n_max": 3} if design is design_ritz else {}
    r = design(plant, quick=True, certify=has_certify(), **kw)
    check_result(r, plant, method, order)
    if has_certify():
        assert r.verdict == "certified", r.message


@pytest.mark.parametrize("design,method", [
    (design_third_order, "paper-third-order"),
    (design_ritz, "paper-ritz"),
    (design_state_space, "paper-state-space"),
])
def test_designs_on_a_prewrapped_toy_arm(design, method):
    plant = toy_arm(1)
    kw = {"n_max": 3} if design is design_ritz else {}
    r = design(plant, quick=True, certify=False, **kw)
    check_result(r, plant, method, {"paper-third-order": 3, "paper-ritz": 3, "paper-state-space": plant.n}[method])


def test_third_order_constraints_hold():
    plant = toy_arm(1, seed=2)
    r = design_third_order(plant, quick=True, certify=False)
    par = ThirdOrderParameterization(m=1, has_kp=True)
    u = par.unpack(np.array(r.info["x"]))
    (_, a, b, c), (k1, k2, k3) = u["den"][0], u["k"][0]
    assert a > 0 and b > 0 and c > 0 and a * b > c
    assert k1 > 0 and k3 > 0 and k2 > -2 * np.sqrt(k1 * k3)
    assert u["Kp"] > 0


def test_ritz_evolution_is_monotone_and_spr():
    plant = toy_arm(1, seed=5)
    r = design_ritz(plant, n_max=4, quick=True, certify=False)
    evo = r.info["evolution"]
    assert [e["n"] for e in evo] == [1, 2, 3, 4]
    J = [e["J2"] for e in evo]
    assert all(J[i + 1] <= J[i] * (1 + 1e-9) for i in range(len(J) - 1))     # non-increasing up to rounding
    assert J[-1] == pytest.approx(r.J2, rel=1e-10)
    for e in evo:
        assert len(e["h"]) == e["n"] and e["a"] > 0 and e["Kp"] > 0
        qmin, _ = ritz_spr_minimum(e["h"])
        assert qmin > 0
    spr = r.info["spr_constraint"]
    assert spr["points_per_decade"] == 20 and spr["n_points"] == 163
    df = ritz_evolution_table(r)
    assert list(df.columns) == ["plant", "n", "J2", "Kp", "a", "h1", "h2", "h3", "h4"]
    assert np.all(np.diff(df["J2"]) <= 1e-9 * df["J2"].iloc[0])
    assert np.isnan(df.loc[0, "h2"])


def test_ritz_active_spr_constraint_is_exact():
    """A plant whose best Ritz controller sits on the SPR boundary: the final g stays SPR between grid points."""
    plant = lmispr.plants.single_link()
    r = design_ritz(plant, n_max=3, quick=True, certify=False, points_per_decade=2)
    e = r.info["evolution"][-1]
    qmin, _ = ritz_spr_minimum(e["h"])
    assert qmin > 0


def test_mimo_ritz_table_has_z_and_kp():
    plant = toy_arm(2, seed=1)
    r = design_ritz(plant, n_max=2, quick=True, certify=False)
    check_result(r, plant, "paper-ritz", 4)
    df = ritz_evolution_table(r)
    for col in ("Z11", "Z12", "Z22", "Kp11", "Kp12", "Kp22"):
        assert col in df.columns
    assert np.all(df["Z11"] == 1.0)
    Z = np.array(r.info["evolution"][-1]["Z"])
    assert np.linalg.eigvalsh(Z)[0] > 0


def test_mimo_third_order_is_block_diagonal():
    plant = toy_arm(2, seed=1)
    r = design_third_order(plant, quick=True, certify=False)
    check_result(r, plant, "paper-third-order", 6)
    assert np.all(r.Ac[:3, 3:] == 0) and np.all(r.Bc[:3, 1] == 0) and np.all(r.Cc[0, 3:] == 0)
    assert r.info["tol"] == 1e-5


def test_controller_poles_stay_in_the_frequency_band():
    plant = lmispr.plants.pinned_beam(3)
    r = design_third_order(plant, quick=True, certify=False)
    par = ThirdOrderParameterization(m=1, has_kp=False)
    box = sqp.design_bounds(par, plant)
    x = np.array(r.info["x"])
    assert all(lo - 1e-12 <= v <= hi + 1e-12 for v, (lo, hi) in zip(x, box) if lo is not None)
    w = np.abs(np.linalg.eigvals(r.Ac))
    w_ref = sqp_bounds.plant_scales(plant)["w_ref"]
    assert np.all(w < 3e4 * w_ref) and np.all(w > 1e-4 * w_ref / 3)


def test_certification_fallback_returns_the_best_certified_optimum(monkeypatch):
    certify = pytest.importorskip("lmispr.certify")
    plant = lmispr.plants.pinned_beam(2)
    real = certify.certify_spr
    calls = []

    def first_refuted(sys, **kw):
        calls.append(sys)
        c = real(sys, **kw)
        return dataclasses.replace(c, verdict=certify.Verdict.REFUTED) if len(calls) == 1 else c

    monkeypatch.setattr(certify, "certify_spr", first_refuted)
    r = design_third_order(plant, quick=False, certify=True)
    assert len(calls) >= 2
    assert r.is_spr
    fb = r.info["certification_fallback"]
    assert len(fb) == 1 and fb[0]["verdict"] == "refuted" and fb[0]["J2"] <= r.J2
    assert "returned the best certified one" in r.message


def test_kp_max_is_respected():
    plant = toy_arm(1)
    r = design_ritz(plant, n_max=2, quick=True, certify=False, kp_max=0.5)
    assert r.Kp[0, 0] <= 0.5 * (1 + 1e-12)


def test_not_applicable_and_bad_input():
    p = toy_arm(1)
    nonsquare = GeneralizedPlant(A=p.A, B1=p.B1, B2=np.hstack([p.B2, p.B2]), C1=np.vstack([p.C1, np.zeros((1, p.n))]),
                                 D12=np.block([[p.D12, np.zeros((3, 1))], [np.zeros((1, 1)), np.ones((1, 1))]]),
                                 C2=p.C2, D21=p.D21, name="nonsquare", check_assumptions=False)
    for design in (design_third_order, design_ritz, design_state_space):
        with pytest.raises(NotApplicable, match="an SPR controller is square"):
            design(nonsquare, quick=True, certify=False)
    with pytest.raises(TypeError, match="plant must be a GeneralizedPlant"):
        design_ritz("single-link")
    with pytest.raises(ValueError, match="n_max must be an integer >= 1"):
        design_ritz(p, n_max=0)
    with pytest.raises(ValueError, match="tol must be a positive finite number"):
        SQPSettings(tol=0.0)


def test_designs_are_deterministic():
    plant = lmispr.plants.pinned_beam(2)
    r1 = design_third_order(plant, quick=True, certify=False, seed=3)
    r2 = design_third_order(plant, quick=True, certify=False, seed=3)
    assert r1.J2 == r2.J2
    assert_allclose(r1.Ac, r2.Ac)


# ------------------------------------------------------- the paper's plants (slow)
@pytest.mark.slow
def test_single_link_siso_designs_reproduce_the_papers_findings():
    plant = lmispr.plants.single_link()
    cert = has_certify()
    rs = {f.__name__: f(plant, certify=cert) for f in (design_third_order, design_ritz, design_state_space)}
    for r in rs.values():
        check_result(r, plant, r.method, r.order)
        if cert:
            assert r.is_spr, r.message
        assert r.seconds < 30
    J = [r.J2 for r in rs.values()]
    assert max(J) / min(J) < 1.1                      # finding 1: within a few percent
    evo = [e["J2"] for e in rs["design_ritz"].info["evolution"]]
    assert all(b <= a * (1 + 1e-9) for a, b in zip(evo, evo[1:]))    # finding 2 (up to rounding)
    heavy = lmispr.plants.single_link(tip_mass_factor=1.5)
    for r in rs.values():                              # finding 4: still stable with 1.5x tip mass
        Azw = lmispr.closed_loop(heavy, (r.Ac, r.Bc, r.Cc), r.Kp).Azw
        assert np.max(np.linalg.eigvals(Azw).real) < 0


@pytest.mark.slow
def test_two_link_mimo_designs():
    plant = lmispr.plants.two_link()
    cert = has_certify()
    rs = [f(plant, certify=cert) for f in (design_third_order, design_ritz, design_state_space)]
    for r, order in zip(rs, (6, 10, plant.n)):
        check_result(r, plant, r.method, order)
        if cert:
            assert r.is_spr, r.message
        assert r.seconds < 120
