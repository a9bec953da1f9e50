"""The nonlinear two-link arm with a sampled controller, against the linear sampled-data loop and the continuous run."""

from __future__ import annotations

import numpy as np
import pytest

from lmispr import discretize
from lmispr.plants.two_link import THETA_B, TwoLinkArm
from lmispr.simulate import simulate_tracking
from lmispr.simulate.sampled import sampled_h2
from lmispr.simulate.sampled_tracking import simulate_sampled_tracking

G_FO = (-50.0 * np.eye(2), np.eye(2), 500.0 * np.eye(2))   # 500/(s + 50) I with Kp = 40 I (tests/test_tracking.py)
KP = 40.0


def test_small_motion_follows_the_lifted_linear_loop():
    """Held at theta_b with a 1e-8 elastic deflection, the nonlinear sampled loop is the lifted F of sampled_h2."""
    arm = TwoLinkArm()
    plant = arm.linearize(THETA_B, mu=0.8)
    N = arm.n_coordinates
    h = 1e-3
    d = discretize(G_FO, h, "spr")
    F = sampled_h2(plant, d, KP).F
    q0 = np.concatenate([np.asarray(THETA_B), 1e-8 * np.ones(N - 2)])
    r = simulate_sampled_tracking(arm, d, KP, sample_period=h, t_final=0.1, theta_a=THETA_B, theta_b=THETA_B, q0=q0,
                                  output_every=1, rtol=1e-11, atol_position=1e-18)
    assert r.completed and r.stats["discrete_verdict"] == "certified"
    x = np.concatenate([q0 - np.concatenate([THETA_B, np.zeros(N - 2)]), np.zeros(N + 2)])
    worst = 0.0
    for k in range(len(r.t)):
        xs = np.concatenate([r.theta[k] - np.asarray(THETA_B), r.q_e[k], r.theta_dot[k], r.q_e_dot[k], r.xc[k]])
        worst = max(worst, float(np.abs(xs - x).max() / np.abs(x).max()))
        x = F @ x
    assert worst < 1e-4, worst


def test_fast_sampling_approaches_the_continuous_run():
    """The joint angles and the elastic coordinates converge to the continuous run as h -> 0.

    (The tip position error, a difference of rigid and elastic parts of the undamped arm, converges
    less regularly: the staircase torque excites the undamped modes with an h-dependent phase.)
    """
    kw = dict(t_final=0.6, move_time=2.0)                     # the first 0.6 s of the default move
    cont = simulate_tracking(None, G_FO, KP, n_points=301, rtol=1e-10, atol_position=1e-11, **kw)
    assert cont.completed
    th, qe = [], []
    for h in (2e-3, 5e-4):
        r = simulate_sampled_tracking(None, G_FO, KP, sample_period=h, output_every=int(round(2e-3 / h)), rtol=1e-10,
                                      atol_position=1e-11, **kw)
        assert r.completed
        np.testing.assert_allclose(r.t, cont.t, atol=1e-12)
        th.append(float(np.abs(r.theta - cont.theta).max()))
        qe.append(float(np.abs(r.q_e - cont.q_e).max()))
    assert th[0] / th[1] > 2.5 and qe[0] / qe[1] > 2.5, (th, qe)      # about first order in h (the hold)
    assert th[1] < 1e-4 and qe[1] < 1e-5, (th, qe)


def test_two_hundred_hertz_instability_agrees_with_the_sampled_data_analysis():
    arm = TwoLinkArm()
    plant = arm.linearize(THETA_B, mu=0.8)
    lin = {h: sampled_h2(plant, discretize(G_FO, h, "spr"), KP) for h in (1e-3, 5e-3)}
    assert lin[1e-3].stable and not lin[5e-3].stable and lin[5e-3].spectral_radius > 1.2
    r = simulate_sampled_tracking(arm, G_FO, KP, sample_period=5e-3, t_final=4.0)
    assert not r.stable
    held = np.diff(r.tau[:6], axis=0)                                # the torque is held: steps only at samples
    assert r.stats["sample_period"] == 5e-3 and np.all(np.isfinite(held))


def test_bad_input():
    with pytest.raises(ValueError, match="sample_period must be positive"):
        simulate_sampled_tracking(None, G_FO, KP, sample_period=0.0)
    with pytest.raises(ValueError, match="dt = 0.001, but sample_period = 0.002"):
        simulate_sampled_tracking(None, discretize(G_FO, 1e-3), KP, sample_period=2e-3)
    with pytest.raises(ValueError, match="feedforward"):
        simulate_sampled_tracking(None, G_FO, KP, sample_period=1e-3, feedforward="magic")
