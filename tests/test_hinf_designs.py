"""gamma_opt and the SPR-H-infinity, mixed and multi-plant designs (issue 17)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import lmispr
from lmispr.design.convex_ritz import (
    design_convex_ritz_hinf,
    design_convex_ritz_mixed,
    design_convex_ritz_robust,
    ritz_controller,
)
from lmispr.design.convex_ritz.scp_step import Layout
from lmispr.design.hinf_optimal import design_hinf_optimal, gamma_opt
from lmispr.h2 import h2_norm
from lmispr.hinf import hinf_norm, loop_response


@pytest.fixture(scope="module")
def beam2_gamma():
    return gamma_opt(lmispr.plants.pinned_beam(example=2))


def test_gamma_opt_bracket_is_tight_and_its_upper_bound_is_a_recomputed_norm(beam2_gamma):
    g = beam2_gamma
    assert 0 < g.lower <= g.upper and g.upper / g.lower - 1 < 5e-3
    assert "infeasible" in g.lower_status
    r = hinf_norm(lmispr.plants.pinned_beam(example=2), g.controller, g.Kp)
    assert_allclose(r.value, g.hinf.value, rtol=1e-12)
    assert g.upper == pytest.approx(r.upper, rel=1e-12)


def test_no_controller_beats_the_lower_bound(beam2_gamma):
    # python-control's hinfsyn (slycot) controller, its norm recomputed: never below the LMI lower bound
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    plant = lmispr.plants.pinned_beam(example=2)
    B = np.hstack([plant.B1, plant.B2])
    C = np.vstack([plant.C1, plant.C2])
    D = np.block([[np.zeros((plant.nz, plant.nw)), plant.D12], [plant.D21, np.zeros((plant.p, plant.m))]])
    K, _, gam_reported, _ = control.hinfsyn(control.ss(plant.A, B, C, D), plant.p, plant.m)
    Ak, Bk, Ck, Dk = (np.asarray(X) for X in (K.A, K.B, K.C, K.D))
    assert np.allclose(Dk, 0.0, atol=1e-9 * max(1.0, np.abs(Ck).max()))
    r = hinf_norm(plant, (Ak, Bk, -Ck))          # u = K y  ->  u = -G y
    assert r.stable and r.value >= beam2_gamma.lower * (1 - 1e-9)


def test_design_hinf_optimal_reports_both_bounds():
    r = design_hinf_optimal(lmispr.plants.pinned_beam(example=1), certify=False)
    assert r.info["gamma_lower"] <= r.info["gamma_upper"]
    assert r.info["gamma_upper"] == pytest.approx(hinf_norm(lmispr.plants.pinned_beam(1), (r.Ac, r.Bc, r.Cc)).upper)


def test_layout_controller_jacobian_matches_finite_differences():
    rng = np.random.default_rng(5)
    plant = lmispr.plants.two_link()
    lay = Layout(3, 2, True, True, 0.7, 2.0)
    Cc = rng.standard_normal((2, 6))
    x = lay.pack(40.0, Cc, np.array([[3.0, 0.3], [0.3, 2.0]]))
    w = np.array([0.5, 20.0])

    def T(xx):
        a, C, K = lay.unpack(xx)
        return loop_response(plant, ritz_controller(a, C), w, K).T

    a, C, K = lay.unpack(x)
    J = loop_response(plant, ritz_controller(a, C), w, K).jacobian(lay.controller_jacobian(x))
    h = 1e-6
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = h
        fd = (T(x + e) - T(x - e)) / (2 * h)
        assert_allclose(J[..., i], fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max() + 1e-12)


@pytest.fixture(scope="module")
def beam2_hinf():
    return design_convex_ritz_hinf(lmispr.plants.pinned_beam(example=2), N=3, quick=True)


def test_convex_ritz_hinf_is_certified_and_its_norm_recomputed(beam2_hinf, beam2_gamma):
    r = beam2_hinf
    plant = lmispr.plants.pinned_beam(example=2)
    assert r.is_spr and r.certificate.verify()
    assert r.info["lmi_certificate"]["verified"]
    hn = hinf_norm(plant, (r.Ac, r.Bc, r.Cc))
    assert_allclose(r.info["Hinf"], hn.value, rtol=1e-9)
    assert beam2_gamma.lower <= hn.value
    # the SCP only accepts decreases of the recomputed norm
    h = r.info["objective_history"]
    assert all(b <= a for a, b in zip(h, h[1:]))
    starts = [s["objective"] for s in r.info["starts"] if s["objective"] is not None]
    assert hn.value <= min(starts) * (1 + 1e-12)
    assert hn.value < 1.10 * beam2_gamma.upper


def test_convex_ritz_mixed_meets_the_bound_and_improves_J2(beam2_hinf):
    plant = lmispr.plants.pinned_beam(example=2)
    gamma = 1.15 * beam2_hinf.info["Hinf"]
    r = design_convex_ritz_mixed(plant, gamma=gamma, N=3, quick=True, start=beam2_hinf)
    assert r.is_spr
    assert hinf_norm(plant, (r.Ac, r.Bc, r.Cc)).upper <= gamma
    assert r.J2 <= beam2_hinf.J2 * (1 + 1e-12)
    assert r.J2 < beam2_hinf.J2 * 0.99           # the looser bound buys H2 performance


def test_convex_ritz_robust_never_worsens_a_nominal_start():
    plant = lmispr.plants.single_link()
    factors = (0.5, 1.0, 2.0)
    fam = lmispr.plants.tip_mass_family(plant, factors)
    nominal = lmispr.design.convex_ritz.design_convex_ritz_scp(plant, N=2, quick=True, certify=False)
    worst_nominal = max(h2_norm(p, (nominal.Ac, nominal.Bc, nominal.Cc), nominal.Kp) for p in fam)
    r = design_convex_ritz_robust(plant, factors=factors, N=2, quick=True, start=nominal)
    assert r.is_spr
    J2s = [h2_norm(p, (r.Ac, r.Bc, r.Cc), r.Kp) for p in fam]
    assert_allclose(r.info["J2_set"], J2s, rtol=1e-10)
    assert max(J2s) <= worst_nominal * (1 + 1e-12)
    assert r.J2 == pytest.approx(J2s[1], rel=1e-12)


def test_tip_mass_variant_is_the_constructor_with_the_factor():
    p = lmispr.plants.tip_mass_variant(lmispr.plants.two_link(), 1.5)
    q = lmispr.plants.two_link(tip_mass_factor=1.5)
    for k in ("A", "B1", "B2", "C1", "C2", "Cp"):
        assert_allclose(getattr(p, k), getattr(q, k), rtol=0, atol=0)
    with pytest.raises(ValueError, match="single_link"):
        lmispr.plants.tip_mass_variant(lmispr.plants.pinned_beam(1), 2.0)
    with pytest.raises(lmispr.NotApplicable):
        design_convex_ritz_robust(lmispr.plants.pinned_beam(1), quick=True)


@pytest.mark.parametrize("name", ["design_third_order_hinf", "design_ritz_hinf"])
def test_paper_hinf_designs_lower_the_norm_and_stay_spr(name):
    from lmispr.design import sqp

    plant = lmispr.plants.pinned_beam(example=1)
    r = getattr(sqp, name)(plant, quick=True)
    assert r.is_spr and r.certificate.verify()
    assert r.info["Hinf"] <= r.info["Hinf_start"]
    assert r.info["Hinf"] == pytest.approx(hinf_norm(plant, (r.Ac, r.Bc, r.Cc)).value, rel=1e-9)
    assert r.info["Hinf"] < 0.9 * r.info["Hinf_start"]          # 3.98 / 4.08 -> about 3.10


def test_bad_options_name_the_argument():
    beam = lmispr.plants.pinned_beam(1)
    with pytest.raises(TypeError, match="unknown options"):
        design_convex_ritz_hinf(beam, quick=True, nonsense=1)
    with pytest.raises(ValueError, match="gamma"):
        design_convex_ritz_mixed(beam, gamma=-1.0, quick=True, start={"a": 1.0, "h": [1.0]})
    with pytest.raises(ValueError, match="rtol"):
        gamma_opt(beam, rtol=0.5)
