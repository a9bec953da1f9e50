"""The observer-based SPR H2 programs (method ``geromel-gapski``)."""

import numpy as np
import pytest
import scipy.linalg as sla
from numpy.testing import assert_allclose

import lmispr
from baselines.geromel_gapski import (STRUCTURES, ObserverSPRProgram, SPRStep, check_solver,
                                      design_geromel_gapski, geromel_gapski_step, spr_gain_for_observer,
                                      spr_observer_for_gain)
from baselines.lqg import lqg
from lmispr.design.result import NotApplicable
from lmispr.h2 import h2_norm
from lmispr.plant import GeneralizedPlant
from lmispr.systems import StateSpaceData

#: Geromel and Gapski's literal program (alpha = 1, margin 1e-3) on the beam benchmark: J2 of the
#: better structure, that structure, and J2 / J2_H2. Derived by the method (see the module docstring).
GG_LITERAL = {1: (1.993549, "controllability", 1.004638), 2: (1.247438, "observability", 1.007975),
              3: (3.404887, "controllability", 1.619448), 4: (3.048687, "observability", 1.703806)}


@pytest.fixture(scope="module")
def beams():
    return {e: lmispr.plants.pinned_beam(example=e) for e in (1, 2, 3, 4)}


@pytest.fixture(scope="module")
def gg(beams):
    return {e: design_geromel_gapski(beams[e], certify=False) for e in (1, 2, 3, 4)}


@pytest.fixture(scope="module")
def gg_literal(beams):
    return {e: design_geromel_gapski(beams[e], alpha=1.0, certify=False) for e in (1, 2, 3, 4)}


def _h2syn_optimum(plant):
    """The unconstrained H2 optimum by python-control's h2syn (SLICOT), independent of lmispr."""
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    nw, nz, m, p = plant.nw, plant.nz, plant.m, plant.p
    P = control.ss(plant.A, np.hstack([plant.B1, plant.B2]), np.vstack([plant.C1, plant.C2]),
                   np.block([[np.zeros((nz, nw)), plant.D12], [plant.D21, np.zeros((p, m))]]))
    K = control.h2syn(P, p, m)      # u = K y (positive feedback), strictly proper
    # The closed loop, assembled here rather than by lmispr.closed_loop.
    Acl = np.block([[plant.A, plant.B2 @ K.C], [K.B @ plant.C2, K.A]])
    Bcl = np.vstack([plant.B1, K.B @ plant.D21])
    Ccl = np.hstack([plant.C1, plant.D12 @ K.C])
    assert np.max(np.linalg.eigvals(Acl).real) < 0
    G = sla.solve_continuous_lyapunov(Acl, -Bcl @ Bcl.T)
    return float(np.sqrt(np.trace(Ccl @ G @ Ccl.T)))


def _min_hermitian_part(step, w):
    G = StateSpaceData(step.Ac, step.Bc, step.Cc, np.zeros((step.Cc.shape[0], step.Bc.shape[1]))).freqresp(w)
    return min(float(np.linalg.eigvalsh(0.5 * (g + g.conj().T))[0]) for g in G)


def _dual(plant):
    return GeneralizedPlant(A=plant.A.T, B1=plant.C1.T, B2=plant.C2.T, C1=plant.B1.T, D12=plant.D21.T,
                            C2=plant.B2.T, D21=plant.D12.T, name=plant.name + "-dual")


@pytest.mark.parametrize("structure", STRUCTURES)
def test_lmi_solution_gives_an_spr_controller_and_a_valid_bound(beams, structure):
    plant = beams[1]
    sol = lqg(plant)
    step = geromel_gapski_step(plant, structure=structure)
    assert isinstance(step, SPRStep) and step.structure == structure
    # The KYP certificate of the controller: P > 0, P L = K' (exact by construction), P Ac + Ac'P < 0.
    assert np.linalg.eigvalsh(step.P)[0] > 0
    assert_allclose(step.P @ step.L, step.K.T, rtol=1e-9, atol=1e-12 * np.linalg.norm(step.K))
    assert step.kyp_margin > 0.5 * step.delta
    Lyap = step.P @ step.Ac + step.Ac.T @ step.P
    assert np.linalg.eigvalsh(0.5 * (Lyap + Lyap.T))[-1] < 0
    # The fixed gain is the H2-optimal one.
    fixed = step.L if structure == "controllability" else step.K
    assert_allclose(fixed, sol.L if structure == "controllability" else sol.K, rtol=1e-12)
    # Bound >= true J2 >= the unconstrained optimum; the true J2 is the closed-loop value.
    assert step.bound >= step.J2 >= sol.J2 * (1 - 1e-9)
    assert_allclose(step.J2, h2_norm(plant, (step.Ac, step.Bc, step.Cc)), rtol=1e-12)
    # Independent frequency-domain evidence of positive realness.
    w = np.concatenate([[0.0], np.logspace(-2, 3, 1500)])
    assert _min_hermitian_part(step, w) > 0
    # The H2-optimal controller is not SPR on this plant, which is what the program buys.
    lq = StateSpaceData(sol.Ac, sol.Bc, sol.Cc, np.zeros((1, 1))).freqresp(w)[:, 0, 0]
    assert lq.real.min() < 0


def test_kalman_gain_decouples_the_error_gramian_and_other_gains_do_not(beams):
    plant = beams[2]
    sol = lqg(plant)
    d = 1e-5
    exact = spr_gain_for_observer(plant, sol.L, delta=d)
    assert exact.extras["decoupled"]
    other = spr_gain_for_observer(plant, 1.3 * sol.L, delta=d)
    assert isinstance(other, SPRStep) and not other.extras["decoupled"]
    assert other.bound >= other.J2 and other.kyp_margin > 0
    assert_allclose(other.P @ other.L, other.K.T, rtol=1e-9, atol=1e-12)
    dual = spr_observer_for_gain(plant, 0.8 * sol.K, delta=d)
    assert isinstance(dual, SPRStep) and not dual.extras["decoupled"] and dual.bound >= dual.J2


def test_observability_form_is_the_controllability_form_of_the_dual_plant(beams):
    plant = beams[1]
    sol = lqg(plant)
    a = spr_observer_for_gain(plant, sol.K, delta=1e-5)
    b = spr_gain_for_observer(_dual(plant), sol.K.T, delta=1e-5)
    # The dual controller is the transpose system, so the closed-loop H2 norms agree.
    assert_allclose(a.J2, b.J2, rtol=1e-6)
    assert_allclose(a.bound, b.bound, rtol=1e-6)
    assert_allclose(a.L, b.K.T, rtol=1e-5, atol=1e-8 * np.linalg.norm(a.L))
    assert_allclose(a.P, np.linalg.inv(b.P), rtol=1e-5, atol=1e-8 * np.linalg.norm(a.P))


@pytest.mark.parametrize("alpha", [0.3, 4.0])
def test_kyp_scale_keeps_the_controller_spr(beams, alpha):
    plant = beams[3]
    prog = ObserverSPRProgram(plant, lqg(plant).L, structure="controllability", delta=1e-5)
    step = prog.solve(alpha)
    assert step.extras["alpha"] == alpha
    assert_allclose(step.P @ step.L, step.K.T, rtol=1e-9, atol=1e-12 * np.linalg.norm(step.K))
    assert step.kyp_margin > 0 and step.bound >= step.J2
    assert _min_hermitian_part(step, np.logspace(-2, 3, 800)) > 0


def test_port_scale_is_the_literal_program_with_the_measurement_in_other_units(beams):
    # The alpha-program on the plant is Geromel and Gapski's program (alpha = 1) on the same plant
    # with y measured in units y / alpha: its Kalman gain is alpha L and it returns the same controller.
    plant, alpha, d = beams[3], 4.0, 1e-5
    L = lqg(plant).L
    scaled = GeneralizedPlant(A=plant.A, B1=plant.B1, B2=plant.B2, C1=plant.C1, D12=plant.D12,
                              C2=plant.C2 / alpha, D21=plant.D21 / alpha, name="beam3-scaled")
    Ls = lqg(scaled).L
    assert_allclose(Ls, alpha * L, rtol=1e-8)
    a = ObserverSPRProgram(plant, L, structure="controllability", delta=d).solve(alpha)
    b = ObserverSPRProgram(scaled, Ls, structure="controllability", delta=d).solve(1.0)
    # The two programs are the same after a change of variables, so their optimal values agree to the
    # solver's accuracy. The minimiser itself is determined only to the interior-point accuracy:
    # Clarabel 0.11 stops this program at "optimal_inaccurate" (AlmostSolved), and the controllers then
    # agree to 1e-3 in the gains and their closed loops to 1e-6 in J2 (measured: 1.5e-4, 6e-5, 7e-8).
    assert_allclose(a.bound, b.bound, rtol=1e-7)
    assert_allclose(a.K, b.K, rtol=1e-3, atol=1e-5 * np.linalg.norm(a.K))
    assert_allclose(a.Ac, b.Ac, rtol=1e-3, atol=1e-5 * np.linalg.norm(a.Ac))
    assert_allclose(a.J2, b.J2, rtol=1e-6)
    # The controller in the scaled units (input y / alpha) is the same loop on the original plant.
    assert_allclose(h2_norm(plant, (b.Ac, b.Bc / alpha, b.Cc)), a.J2, rtol=1e-7)


@pytest.mark.parametrize("example", [1, 2, 3, 4])
def test_literal_program_values(gg_literal, example):
    r = gg_literal[example]
    J2, structure, ratio = GG_LITERAL[example]
    assert r.method == "geromel-gapski" and r.family == "baseline" and r.order == 10 and r.Kp is None
    assert r.info["structure"] == structure and r.info["alpha"] == 1.0
    assert_allclose(r.J2, J2, rtol=2e-4)
    assert_allclose(r.info["ratio_to_h2"], ratio, rtol=2e-4)
    assert r.J2 <= r.info["bound"]
    assert r.history == pytest.approx((r.J2,), rel=1e-10)
    # Both structures are reported with their bound and true J2.
    for name in STRUCTURES:
        s = r.info["structures"][name]
        assert s["bound"] >= s["J2"] > 0 and s["kyp_margin"] > 0
    assert min(r.info["structures"][k]["J2"] for k in STRUCTURES) == pytest.approx(r.J2, rel=1e-10)


@pytest.mark.parametrize("example", [1, 2, 3, 4])
def test_port_scale_search_never_loses_to_the_literal_program(gg, gg_literal, example):
    r, lit = gg[example], gg_literal[example]
    assert r.info["alpha_mode"] == "search"
    assert_allclose(r.info["J2_alpha1"], lit.J2, rtol=1e-6)
    assert r.J2 <= lit.J2 * (1 + 1e-9) and r.J2 <= r.info["bound"]
    assert r.info["kyp_margin"] > 0
    s = r.info["structures"][r.info["structure"]]
    assert s["alpha"] == r.info["alpha"] and s["J2"] == pytest.approx(r.J2, rel=1e-12)


@pytest.mark.parametrize("example", [1, 2, 3, 4])
def test_reference_check_within_one_percent_of_any_published_spr_h2_value(gg, beams, example):
    # Any published SPR-H2 controller for these plants is a stabilising controller, so its J2 is at
    # least the unconstrained H2 optimum. A design within 1 % of that optimum (computed here by
    # python-control's h2syn, independently of lmispr) therefore reproduces every published SPR-H2
    # value to 1 % or does better.
    J2_h2 = _h2syn_optimum(beams[example])
    r = gg[example]
    assert_allclose(r.info["J2_h2"], J2_h2, rtol=1e-6)
    assert J2_h2 * (1 - 1e-9) <= r.J2 <= 1.01 * J2_h2
    assert_allclose(r.J2, h2_norm(beams[example], (r.Ac, r.Bc, r.Cc)), rtol=1e-10)


def test_single_structure_and_fixed_kp_options(beams):
    r = design_geromel_gapski(beams[2], structure="controllability", certify=False)
    assert list(r.info["structures"]) == ["controllability"]
    with pytest.raises(ValueError, match="kp must be None"):
        design_geromel_gapski(beams[2], kp=3.0, certify=False)
    with pytest.raises(ValueError, match="structure must be"):
        design_geromel_gapski(beams[2], structure="both", certify=False)
    with pytest.raises(ValueError, match="not installed"):
        check_solver("NO-SUCH-SOLVER")


def test_prewrapped_toy_plant_with_fixed_and_searched_kp():
    # A rigid body and one flexible mode, collocated rate sensor, position output for the prewrap.
    A = np.zeros((4, 4)); A[0, 1] = 1; A[2, 3] = 1; A[3, 2] = -25.0; A[3, 3] = -0.05
    B2 = np.array([[0.0], [1.0], [0.0], [0.6]])
    plant = GeneralizedPlant(A=A, B1=np.hstack([0.5 * B2, np.zeros((4, 1))]), B2=B2,
                             C1=np.array([[1.0, 0, 0.6, 0], [0, 0, 0, 0]]), D12=[[0.0], [0.3]],
                             C2=B2.T, D21=[[0.0, 0.1]], Cp=np.array([[1.0, 0, 0.6, 0]]), name="toy-arm")
    fixed = design_geromel_gapski(plant, kp=2.0, certify=False)
    assert_allclose(fixed.Kp, [[2.0]]) and fixed.info["kp_strategy"] == "fixed"
    searched = design_geromel_gapski(plant, certify=False)
    assert searched.info["kp_strategy"] == "outer" and searched.Kp[0, 0] > 0
    assert searched.J2 >= lqg(plant, searched.Kp).J2
    assert searched.info["kyp_margin"] > 0
    with pytest.raises(ValueError, match="needs a prewrap gain"):
        design_geromel_gapski(plant, kp=None, certify=False)
    # The prewrapped plant has the cross term D12'C1 = -R Kp Cp: the H2-optimal gains still decouple
    # the error Gramian, and both bounds stay above the true J2.
    pw = plant.prewrap(2.0)
    assert np.linalg.norm(pw.D12.T @ pw.C1) > 0
    for structure in STRUCTURES:
        step = geromel_gapski_step(plant, 2.0, structure=structure)
        assert isinstance(step, SPRStep) and step.extras["decoupled"]
        assert step.bound >= step.J2 >= lqg(plant, 2.0).J2 and step.kyp_margin > 0
        assert_allclose(step.J2, h2_norm(pw, (step.Ac, step.Bc, step.Cc)), rtol=1e-10)


def test_not_applicable_for_a_non_square_plant():
    A = -np.eye(2)
    plant = GeneralizedPlant(A=A, B1=np.array([[1.0, 0, 0], [0, 0, 0]]), B2=np.eye(2),
                             C1=np.array([[1.0, 0], [0, 0], [0, 0]]), D12=np.array([[0.0, 0], [1, 0], [0, 1]]),
                             C2=np.array([[1.0, 1.0]]), D21=np.array([[0.0, 0, 1]]))
    with pytest.raises(NotApplicable, match="square"):
        design_geromel_gapski(plant, certify=False)


@pytest.mark.parametrize("example", [1, 3])
def test_results_are_certified(beams, example):
    pytest.importorskip("lmispr.certify")
    r = design_geromel_gapski(beams[example])
    assert r.verdict == "certified" and r.is_spr
    assert r.certificate.verify()
    with pytest.raises(ValueError, match="alpha must be"):
        design_geromel_gapski(beams[example], alpha=0.0, certify=False)
    with pytest.raises(ValueError, match="alpha must be"):
        design_geromel_gapski(beams[example], alpha="best", certify=False)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["single_link", "two_link"])
def test_manipulators(name):
    plant = getattr(lmispr.plants, name)()
    r = design_geromel_gapski(plant, certify=False)
    assert r.Kp is not None and np.all(np.linalg.eigvalsh(r.Kp) > 0)
    assert r.info["kyp_margin"] > 0 and np.isfinite(r.J2) and r.J2 <= r.info["bound"]
    assert r.J2 >= lqg(plant, r.Kp).J2 * (1 - 1e-9)
    if pytest.importorskip("lmispr.certify"):
        from lmispr.certify import certify_spr

        assert certify_spr((r.Ac, r.Bc, r.Cc)).is_spr
