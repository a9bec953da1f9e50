"""Reduced design models: exactness of the modal truncation, the choice of the order, and designs on them.

The truncation is checked against independent constructions (the beam built
with fewer modes; the eigenvalues and invariant subspaces of ``A``; the
modal sum of the transfer function), the LQG loss against a second H2
computation, and the reduced-model designs against the full-order designs
of the same plant. The reported ``J2`` is always recomputed on the full plant.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from numpy.testing import assert_allclose

import lmispr
from lmispr.design.reduction import (AUTO_STATES, DesignModel, choose_design_model, mode_groups, modal_truncation,
                                     resolve_design_model)


def _freqresp(A, B, C, w):
    n = A.shape[0]
    return np.stack([C @ np.linalg.solve(1j * x * np.eye(n) - A, B) for x in w])


def _j2_by_lyapunov(plant, ctrl, Kp=None):
    """J2 from the closed loop with scipy's Lyapunov solver (independent of lmispr.h2)."""
    Ac, Bc, Cc = (np.asarray(M, float) for M in ctrl)
    A, C1 = plant.A, plant.C1
    if Kp is not None:
        KCp = np.atleast_2d(Kp) @ plant.Cp
        A, C1 = A - plant.B2 @ KCp, C1 - plant.D12 @ KCp
    Acl = np.block([[A, -plant.B2 @ Cc], [Bc @ plant.C2, Ac]])
    Bcl = np.vstack([plant.B1, Bc @ plant.D21])
    Ccl = np.hstack([C1, -plant.D12 @ Cc])
    P = sla.solve_continuous_lyapunov(Acl.T, -Ccl.T @ Ccl)
    return float(np.sqrt(np.trace(Bcl.T @ P @ Bcl)))


@pytest.mark.parametrize("example", [1, 2, 3, 4])
def test_truncated_beam_is_the_beam_with_fewer_modes(example):
    full = lmispr.plants.pinned_beam(example=example, n_modes=30)
    dm = modal_truncation(full, 6)
    six = lmispr.plants.pinned_beam(example=example, n_modes=6)
    assert (dm.modes, dm.states, dm.full_states) == (6, 12, 60)
    assert_allclose(dm.W @ dm.V, np.eye(12), atol=1e-12)
    w = np.logspace(-1, 2, 40)
    red = dm.plant
    for B, C, B6, C6 in ((red.B1, red.C1, six.B1, six.C1), (red.B2, red.C2, six.B2, six.C2),
                         (red.B2, red.C1, six.B2, six.C1), (red.B1, red.C2, six.B1, six.C2)):
        G, G6 = _freqresp(red.A, B, C, w), _freqresp(six.A, B6, C6, w)
        assert_allclose(G, G6, rtol=1e-9, atol=1e-11 * np.abs(G6).max())
    # the Section 4 assumptions still hold (the constructor checks them), D12 and D21 are unchanged
    assert np.linalg.norm(red.D12.T @ red.C1) < 1e-12 and np.linalg.norm(red.D21 @ red.B1.T) < 1e-12


def test_truncation_of_a_defective_unstable_plant_is_a_spectral_projection():
    rng = np.random.default_rng(3)
    # a Jordan block at 0 (a rigid-body mode), an unstable pair, then stable modes, in random coordinates
    J = sla.block_diag([[0.0, 1.0], [0.0, 0.0]], [[0.5, 3.0], [-3.0, 0.5]], [[-0.1, 2.0], [-2.0, -0.1]],
                       [[-1.0, 20.0], [-20.0, -1.0]], [[-3.0, 80.0], [-80.0, -3.0]], -200.0)
    T = rng.standard_normal((11, 11))
    A = T @ J @ np.linalg.inv(T)
    B1, B2 = rng.standard_normal((11, 2)), rng.standard_normal((11, 1))
    C1 = np.vstack([rng.standard_normal((1, 11)), np.zeros((1, 11))])
    plant = lmispr.GeneralizedPlant(A=A, B1=np.hstack([B1, np.zeros((11, 1))]), B2=B2, C1=C1, D12=[[0.0], [1.0]],
                                    C2=rng.standard_normal((1, 11)), D21=[[0.0, 0.0, 1.0]])
    groups = mode_groups(A)
    assert [s for _, s in groups] == [2, 2, 2, 2, 2, 1]           # unstable pair, Jordan block, then by modulus
    dm = modal_truncation(plant, 3)                                # unstable + rigid + the slowest stable pair
    kept = np.sort_complex(np.linalg.eigvals(dm.plant.A))
    assert_allclose(kept, np.sort_complex(np.array([0, 0, 0.5 + 3j, 0.5 - 3j, -0.1 + 2j, -0.1 - 2j])), atol=1e-6)
    assert_allclose(A @ dm.V, dm.V @ dm.plant.A, atol=1e-9 * np.linalg.norm(A))       # right invariant subspace
    assert_allclose(dm.W @ A, dm.plant.A @ dm.W, atol=1e-9 * np.linalg.norm(A))       # left invariant subspace
    # the transfer function is the full one minus the discarded modes' part
    rest = np.eye(11) - dm.V @ dm.W
    w = np.array([0.3, 7.0, 50.0])
    Gf = _freqresp(A, plant.B2, plant.C2, w)
    Gr = _freqresp(dm.plant.A, dm.plant.B2, dm.plant.C2, w)
    Gd = np.stack([plant.C2 @ rest @ np.linalg.solve(1j * x * np.eye(11) - A, rest @ plant.B2) for x in w])
    assert_allclose(Gr + Gd, Gf, rtol=1e-8)


def test_mode_groups_keep_rigid_body_modes_of_a_stiff_arm_together():
    # two_link with 10 modes per link: ||A||_1 ~ 4e11, the rigid-body block is two Jordan blocks at 0
    groups = mode_groups(lmispr.plants.two_link(n_modes_per_link=10).A)
    assert groups[0] == (0.0, 4) and all(s == 2 for _, s in groups[1:]) and len(groups) == 21
    assert groups[1][0] == pytest.approx(223.393, rel=1e-4)


def test_lqg_loss_is_the_full_plant_h2_excess():
    full = lmispr.plants.pinned_beam(example=3, n_modes=15)
    dm = choose_design_model(full, tol=1e-4)
    assert dm.tol_met and dm.loss <= 1e-4 and dm.states < full.n
    sol = lmispr.design.lqg.lqg(dm.plant)
    J_full_opt = lmispr.design.lqg.lqg(full).J2
    loss = _j2_by_lyapunov(full, (sol.Ac, sol.Bc, sol.Cc)) / J_full_opt - 1
    assert loss == pytest.approx(dm.loss, rel=1e-6, abs=1e-12)
    # the first candidate that meets tol is returned: every smaller one misses it
    smaller = [x for k, _, x in dm.trace if k < dm.modes]
    assert smaller and all(x > 1e-4 for x in smaller)


def test_resolve_design_model():
    small = lmispr.plants.pinned_beam(example=1)
    big = lmispr.plants.pinned_beam(example=1, n_modes=20)
    assert small.n <= AUTO_STATES < big.n
    assert resolve_design_model(small) is None and resolve_design_model(big, "full") is None
    dm = resolve_design_model(big, "auto", tol=1e-4)
    assert isinstance(dm, DesignModel) and dm.states == 10
    assert resolve_design_model(big, dm) is dm
    # a "reduced" model that needs every state is the full plant
    assert resolve_design_model(lmispr.plants.pinned_beam(example=3, n_modes=4), "reduced", tol=1e-12) is None
    assert resolve_design_model(big, 3).states == 6
    with pytest.raises(ValueError, match="design_model must be"):
        resolve_design_model(big, "half")
    with pytest.raises(ValueError, match="built for a plant of 40 states"):
        resolve_design_model(small, dm)
    with pytest.raises(ValueError, match="modes must be an integer from 1 to 20"):
        modal_truncation(big, 21)


def test_auto_on_an_undamped_arm_whose_truncations_destabilise_it_is_full_order():
    arm = lmispr.plants.two_link(n_modes_per_link=10)
    assert arm.n > AUTO_STATES
    dm = choose_design_model(arm, tol=1e-4, max_states=16)
    assert not dm.tol_met and dm.loss == np.inf and dm.states == 16
    assert len(dm.trace) == 1                                        # only the largest candidate was tried
    assert resolve_design_model(arm, "auto", tol=1e-4, max_states=16) is None


# ------------------------------------------------------------------------------------ designs
def _check_packaged(r, plant, states):
    ctrl = (r.Ac, r.Bc, r.Cc)
    assert r.J2 == pytest.approx(lmispr.h2_norm(plant, ctrl, r.Kp), rel=1e-12)     # the full plant's J2
    assert r.J2 == pytest.approx(_j2_by_lyapunov(plant, ctrl, r.Kp), rel=1e-8)
    assert r.verdict == "certified" and r.certificate.verify()
    dm = r.info["design_model"]
    assert dm["states"] == states and dm["full_states"] == plant.n and "on the full plant" in r.message
    assert dm["J2_on_design_model"] != pytest.approx(r.J2, rel=1e-9)      # it really is another plant
    assert r.info["J2_h2_at_kp"] == pytest.approx(lmispr.design.lqg.lqg(plant, r.Kp).J2, rel=1e-12)


def test_convex_ritz_approx_on_a_design_model_agrees_with_the_full_order_design():
    from lmispr.design.convex_ritz import design_convex_ritz_approx

    plant = lmispr.plants.pinned_beam(example=1, n_modes=12)
    full = design_convex_ritz_approx(plant, N=3, quick=True, design_model="full")
    red = design_convex_ritz_approx(plant, N=3, quick=True, design_model=6)
    _check_packaged(red, plant, 12)
    assert "design_model" not in full.info
    assert red.J2 == pytest.approx(full.J2, rel=2e-3)
    # auto on a small plant is the full-order route exactly
    auto = design_convex_ritz_approx(lmispr.plants.pinned_beam(example=1), N=3, quick=True)
    ref = design_convex_ritz_approx(lmispr.plants.pinned_beam(example=1), N=3, quick=True, design_model="full")
    assert np.array_equal(auto.Cc, ref.Cc) and auto.J2 == ref.J2


def test_auto_design_model_on_a_40_state_beam():
    from lmispr.design.convex_ritz import design_convex_ritz_approx

    plant = lmispr.plants.pinned_beam(example=1, n_modes=20)
    r = design_convex_ritz_approx(plant, N=3, quick=True)          # design_model="auto", design_tol 1e-5
    _check_packaged(r, plant, 16)
    assert r.info["design_model"]["tol"] == 1e-5 and r.info["design_model"]["lqg_loss"] <= 1e-5


def test_geromel_gapski_on_a_design_model_agrees_with_the_full_order_design():
    from baselines.geromel_gapski import design_geromel_gapski

    plant = lmispr.plants.pinned_beam(example=1, n_modes=7)
    full = design_geromel_gapski(plant, design_model="full", alpha=1.0)
    red = design_geromel_gapski(plant, design_model=5, alpha=1.0)
    _check_packaged(red, plant, 10)
    assert red.J2 == pytest.approx(full.J2, rel=5e-3)
    assert red.info["ratio_to_h2"] == pytest.approx(red.J2 / lmispr.design.lqg.lqg(plant).J2, rel=1e-12)
    assert "ratio_to_h2" in red.info["design_model"]["values_on_design_model"]


def test_paper_state_space_on_a_design_model():
    from lmispr.design.sqp import design_state_space

    plant = lmispr.plants.pinned_beam(example=2, n_modes=9)
    full = design_state_space(plant, quick=True, design_model="full")
    red = design_state_space(plant, quick=True, design_model=5)
    _check_packaged(red, plant, 10)
    assert red.order == 10 and full.order == 18
    assert red.J2 == pytest.approx(full.J2, rel=5e-3)


def test_design_model_with_a_full_plant_argument_is_refused():
    from baselines.dissipative_lqg import design_dissipative_lqg

    plant = lmispr.plants.pinned_beam(example=2, n_modes=20)
    with pytest.raises(ValueError, match="plant_kyp refer"):
        design_dissipative_lqg(plant, plant_kyp=np.eye(40), design_model="reduced")


@pytest.mark.slow
@pytest.mark.parametrize("method", ["dissipative-lqg", "shimomura-pullen", "convex-ritz-scp"])
def test_slow_methods_on_a_design_model_agree_with_the_full_order_design(method):
    from studies.registry import default_registry

    fn = default_registry().methods[method].resolve()
    plant = lmispr.plants.pinned_beam(example=1, n_modes=8)
    kw = {"quick": True}
    full = fn(plant, design_model="full", **kw)
    red = fn(plant, design_model=5, **kw)
    _check_packaged(red, plant, 10)
    assert red.J2 == pytest.approx(full.J2, rel=5e-3)
    if method == "convex-ritz-scp":
        for e in red.info["evolution"]:
            assert "J2_design_model" in e and np.isfinite(e["J2"])
