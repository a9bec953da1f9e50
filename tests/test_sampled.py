"""Sampled-data loops: the Van Loan integrals, J2_sd against the continuous J2 and a brute-force simulation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import quad_vec

import lmispr
from lmispr import discretize, h2_norm
from lmispr.simulate.sampled import _output_integral, gramian_integrals, sample_period_limits, sampled_h2

from toy_plants import toy_arm

SEED = 20240619
G_SL = ([[-67.5816]], [[1.0]], [[147.0903]])          # the first-order SPR rate controller of the docs
KP_SL = 2.1565


def test_gramian_integrals_against_quadrature():
    rng = np.random.default_rng(SEED)
    for A in (rng.standard_normal((4, 4)), np.array([[0.0, 1.0], [0.0, 0.0]])):   # generic and singular
        n = A.shape[0]
        B = rng.standard_normal((n, 2))
        Q = B @ B.T
        h = 0.37
        W, S = gramian_integrals(A, Q, h)
        F = lambda s: sla.expm(A * s) @ Q @ sla.expm(A.T * s)
        Wq = quad_vec(F, 0.0, h, epsabs=1e-13)[0]
        Sq = quad_vec(lambda s: (h - s) * F(s), 0.0, h, epsabs=1e-13)[0]
        np.testing.assert_allclose(W, Wq, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(S, Sq, rtol=1e-9, atol=1e-12)


def test_output_integral_against_quadrature():
    rng = np.random.default_rng(SEED + 1)
    n, m = 4, 2
    A, B2 = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    C1, D12 = rng.standard_normal((3, n)), rng.standard_normal((3, m))
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B2
    Ch = np.hstack([C1, D12])
    h = 0.2
    Zq = quad_vec(lambda t: sla.expm(M.T * t) @ Ch.T @ Ch @ sla.expm(M * t), 0.0, h, epsabs=1e-13)[0]
    np.testing.assert_allclose(_output_integral(A, B2, C1, D12, h), Zq, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("plant_name", ["single-link", "beam1"])
def test_J2_sd_tends_to_the_continuous_J2(plant_name):
    if plant_name == "single-link":
        plant, g, Kp = lmispr.plants.single_link(), G_SL, KP_SL
    else:
        plant, g, Kp = lmispr.plants.pinned_beam(example=1), ([[-2.0]], [[1.0]], [[3.0]]), None
    J2 = h2_norm(plant, g, Kp)
    errs = []
    for h in (1e-3, 1e-4, 1e-5):
        r = sampled_h2(plant, discretize(g, h, "tustin", certify=False), Kp)
        assert r.stable
        errs.append(abs(r.J2 / J2 - 1.0))
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-3, errs
    assert 4.0 < errs[1] / errs[2] < 25.0, errs        # first order in dt (the hold's half-sample delay)


def _brute_force_J2(plant, disc, Kp, n_sub=32, n_tau=8, periods=None):
    """Average power of z from impulse responses on a fine grid (trapezoid in t, midpoint in tau).

    Power = (1/h) sum_i int_0^h E_i(tau) d tau, with E_i(tau) the energy of z after an impulse in
    channel i at time tau of the period.

    Between samples the plant moves by the exact small step ``expm(A delta)`` with the held command;
    a process impulse at ``tau`` sets ``x(tau+) = B1 e_i``; a measurement impulse gives
    ``v_0 = D21 e_i / sqrt(h)`` (the square root of the covariance ``D21 D21' / h``).
    """
    A, B1, B2, C1, D12, C2, D21 = (plant.A, plant.B1, plant.B2, plant.C1, plant.D12, plant.C2, plant.D21)
    Ad, Bd, Cd, Dd = disc.matrices
    h = disc.dt
    n, m = B2.shape
    KCp = np.zeros((m, n)) if Kp is None else np.atleast_2d(Kp) * np.eye(m) @ plant.Cp
    dlt = h / n_sub
    E = sla.expm(np.block([[A, B2], [np.zeros((m, n + m))]]) * dlt)
    Pd, Gd = E[:n, :n], E[:n, n:]
    rad = sampled_h2(plant, disc, Kp).spectral_radius
    K = periods or int(np.ceil(np.log(1e-9) / np.log(rad))) + 2

    def energy(x, xi, v0, t_first):
        """Energy of z from state x at time t_first inside period 0 (sample at 0 already passed if t_first > 0)."""
        total = 0.0
        u = None
        k0 = 0
        if t_first > 0:      # the command of period 0 was computed before the impulse: zero state
            u = np.zeros(m)
            steps = int(round((h - t_first) / dlt))
            zs = []
            for _ in range(steps + 1):
                zs.append(C1 @ x + D12 @ u)
                if len(zs) <= steps:
                    x = Pd @ x + Gd @ u
            zs = np.array(zs)
            total += np.trapezoid(np.sum(zs ** 2, axis=1), dx=dlt)
            k0 = 1
        for k in range(k0, K):
            y = C2 @ x + (v0 if k == 0 else 0.0)
            u = -KCp @ x - Cd @ xi - Dd @ y
            xi = Ad @ xi + Bd @ y
            zs = np.empty((n_sub + 1, C1.shape[0]))
            for j in range(n_sub + 1):
                zs[j] = C1 @ x + D12 @ u
                if j < n_sub:
                    x = Pd @ x + Gd @ u
            total += np.trapezoid(np.sum(zs ** 2, axis=1), dx=dlt)
        return total

    nc = Ad.shape[0]
    power = 0.0
    taus = (np.arange(n_tau) + 0.5) / n_tau * h          # impulse times within (0, h)
    taus = np.round(taus / dlt) * dlt                    # on the fine grid
    for i in range(B1.shape[1]):
        if not np.any(B1[:, i]):
            continue
        # (1/h) int_0^h E(tau) d tau: the energy averaged over the impulse time
        power += np.mean([energy(B1[:, i].copy(), np.zeros(nc), np.zeros(C2.shape[0]), t) for t in taus])
    for i in range(D21.shape[1]):
        if not np.any(D21[:, i]):
            continue
        power += energy(np.zeros(n), np.zeros(nc), D21[:, i] / np.sqrt(h), 0.0) / h
    return float(np.sqrt(power))


def damped_toy_arm():
    """``toy_arm`` with velocity damping 2 /s on every coordinate, so that impulse responses decay quickly."""
    p0 = toy_arm(m=1, seed=3)
    A = np.array(p0.A)
    nq = A.shape[0] // 2
    A[nq:, nq:] -= 2.0 * np.eye(nq)
    return p0.with_weights(A=A)


@pytest.mark.parametrize("method", ["tustin", "tustin-feedthrough", "backward-euler", "zoh"])
def test_J2_sd_against_brute_force_simulation(method):
    plant = damped_toy_arm()
    g = ([[-8.0]], [[1.0]], [[6.0]])
    Kp, h = 4.0, 0.05                                  # coarse: J2_sd differs from J2 by several percent
    disc = discretize(g, h, method, certify=False)
    exact = sampled_h2(plant, disc, Kp)
    assert exact.stable
    assert abs(exact.J2 / h2_norm(plant, g, Kp) - 1.0) > 0.01
    brute = _brute_force_J2(plant, disc, Kp)
    assert abs(brute / exact.J2 - 1.0) < 2e-3, (brute, exact.J2)


def _free_response_growth(plant, disc, Kp, periods, n_sub=20):
    """||x|| after ``periods`` periods of the hybrid loop from x0 = B2, simulated on a fine grid."""
    A, B2, C2 = plant.A, plant.B2, plant.C2
    Ad, Bd, Cd, Dd = disc.matrices
    n, m = B2.shape
    KCp = np.atleast_2d(Kp) * np.eye(m) @ plant.Cp
    E = sla.expm(np.block([[A, B2], [np.zeros((m, n + m))]]) * (disc.dt / n_sub))
    Pd, Gd = E[:n, :n], E[:n, n:]
    x, xi = B2[:, 0].copy(), np.zeros(Ad.shape[0])
    x0 = np.linalg.norm(x)
    for _ in range(periods):
        y = C2 @ x
        u = -KCp @ x - Cd @ xi - Dd @ y
        xi = Ad @ xi + Bd @ y
        for _ in range(n_sub):
            x = Pd @ x + Gd @ u
    return float(np.linalg.norm(x) / x0)


def test_instability_at_long_periods_is_seen_by_simulation():
    plant = damped_toy_arm()
    g, Kp = ([[-8.0]], [[1.0]], [[6.0]]), 20.0          # unstable beyond about 0.18 s
    lim = sample_period_limits(plant, g, Kp, method="tustin", dt_lo=1e-3, dt_hi=2.0, rtol=1e-3)
    assert not lim.stable_at_grid_end and lim.evaluations < 60
    h = lim.dt_max_stable
    ok = sampled_h2(plant, discretize(g, h, "tustin", certify=False), Kp)
    bad = sampled_h2(plant, discretize(g, h * 1.01, "tustin", certify=False), Kp)
    assert ok.stable and not bad.stable
    # an independent look at the hybrid loop: the free response decays below the limit, grows above it
    assert _free_response_growth(plant, discretize(g, 0.7 * h, "tustin", certify=False), Kp, 300) < 1e-2
    assert _free_response_growth(plant, discretize(g, 1.3 * h, "tustin", certify=False), Kp, 300) > 1e2
    assert lim.dt_max_5pct < lim.dt_max_stable
    J2 = h2_norm(plant, g, Kp)
    at5 = sampled_h2(plant, discretize(g, lim.dt_max_5pct, "tustin", certify=False), Kp).J2
    above = sampled_h2(plant, discretize(g, lim.dt_max_5pct * 1.01, "tustin", certify=False), Kp).J2
    assert at5 <= 1.05 * J2 < above


def test_bad_input():
    plant = lmispr.plants.single_link()
    with pytest.raises(ValueError, match="discrete-time"):
        sampled_h2(plant, G_SL, KP_SL)
    with pytest.raises(ValueError, match="dt = 0.002 was given"):
        sampled_h2(plant, discretize(G_SL, 1e-3, "tustin", certify=False), KP_SL, dt=2e-3)
    with pytest.raises(TypeError, match="GeneralizedPlant"):
        sampled_h2("plant", discretize(G_SL, 1e-3, "tustin", certify=False))
