"""lmispr.discretize: which maps keep strict positive realness, checked against independent computations."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.linalg as sla

from lmispr import Verdict, certify_pr, discretize
from lmispr.discretize import METHODS, SPR_METHOD

from test_certify_corpus import spr_by_construction

SEED = 20240620


def G_c(sys, s):
    A, B, C, D = sys
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


def G_d(d, theta):
    A, B, C, D = d.matrices
    return C @ np.linalg.solve(np.exp(1j * theta) * np.eye(A.shape[0]) - A, B) + D


def spr_controllers(rng, count=6):
    out = []
    for i in range(count):
        n = int(rng.integers(1, 7))
        m = int(rng.integers(1, 3))
        out.append(spr_by_construction(rng, n, m, "zero" if i % 2 == 0 else "pd"))
    return out


def test_tustin_is_the_bilinear_substitution_and_keeps_pr_not_strictness():
    rng = np.random.default_rng(SEED)
    for sys in spr_controllers(rng):
        dt = 0.5 / max(float(np.abs(np.linalg.eigvals(sys[0])).max()), 1e-3)
        d = discretize(sys, dt, "tustin")
        for theta in (0.1, 1.0, 2.5):
            np.testing.assert_allclose(G_d(d, theta), G_c(sys, 1j * (2 / dt) * math.tan(theta / 2)), rtol=1e-9,
                                       atol=1e-12)
        assert certify_pr(d.system).verdict is Verdict.CERTIFIED
        strictly_proper = not np.any(sys[3])
        if strictly_proper:          # G_d(-1) = G(infinity) = 0
            assert d.verdict == "refuted" and abs(d.certificate.evidence["theta"] - math.pi) < 1e-9
            assert d.certificate.verify()
        else:                        # D + D' > 0: strongly SPR, and so is its image
            assert d.verdict == "certified" and d.certificate.verify()


def test_tustin_prewarp_matches_the_response_at_the_prewarp_frequency():
    g = control.tf([3.0, 1.0], [1.0, 2.0, 5.0])
    sys = control.tf2ss(g)
    mats = (sys.A, sys.B, sys.C, sys.D)
    dt, w0 = 0.2, 4.0                       # far from dt -> 0, so prewarping matters
    plain = discretize(g, dt, "tustin")
    warped = discretize(g, dt, "tustin", prewarp_frequency=w0)
    exact = G_c(mats, 1j * w0)
    assert abs(G_d(warped, w0 * dt) - exact).max() < 1e-10
    assert abs(G_d(plain, w0 * dt) - exact).max() > 1e-3


def test_tustin_feedthrough_is_the_smallest_certified_rung():
    rng = np.random.default_rng(SEED + 1)
    for sys in spr_controllers(rng, 4):
        dt = 0.3 / max(float(np.abs(np.linalg.eigvals(sys[0])).max()), 1e-3)
        d = discretize(sys, dt, "tustin-feedthrough")
        assert d.verdict == "certified" and d.certificate.verify()
        ladder = d.details["ladder"]
        assert ladder[-1]["verdict"] == "certified" and all(r["verdict"] != "certified" for r in ladder[:-1])
        assert d.feedthrough == ladder[-1]["delta"] and d.feedthrough <= 1e-3 * d.details["gain"]
        plain = discretize(sys, dt, "tustin")
        np.testing.assert_allclose(d.matrices[3], plain.matrices[3] + d.feedthrough * np.eye(sys[3].shape[0]))
        # Tustin is PR, so the margin is at least the feedthrough everywhere on the circle
        for theta in np.linspace(0, math.pi, 41):
            G = G_d(d, theta)
            assert np.linalg.eigvalsh(G + G.conj().T)[0] >= 2 * d.feedthrough * (1 - 1e-6) - 1e-12


@pytest.mark.parametrize("alpha", [0.6, 0.75, 1.0])
def test_gbt_maps_spr_to_discrete_spr(alpha):
    """The theorem of lmispr.discretize: alpha > 1/2 keeps SPR, also for strictly proper MIMO controllers."""
    rng = np.random.default_rng(SEED + 2)
    for sys in spr_controllers(rng, 6):
        lam = np.linalg.eigvals(sys[0])
        for dt in (0.1 / np.abs(lam).max(), 3.0 / np.abs(lam).max()):
            d = discretize(sys, dt, "gbt", alpha=alpha)
            assert d.verdict == "certified" and d.certificate.verify(), (d, d.certificate)
            # poles: z = (1 + (1 - alpha) lambda dt) / (1 - alpha lambda dt)
            z = (1 + (1 - alpha) * lam * dt) / (1 - alpha * lam * dt)
            zd = np.linalg.eigvals(d.matrices[0])
            assert np.max(np.min(np.abs(zd[:, None] - z[None, :]), axis=0)) < 1e-8
            # theta = pi is the positive real frequency 2 / (dt (2 alpha - 1))
            np.testing.assert_allclose(G_d(d, math.pi), G_c(sys, 2 / (dt * (2 * alpha - 1))), rtol=1e-8, atol=1e-12)
    assert discretize(sys, 0.01, "backward-euler").alpha == 1.0
    assert SPR_METHOD == "backward-euler" and discretize(sys, 0.01).method == "backward-euler"


def test_zoh_is_exact_for_held_inputs_and_not_positive_real():
    rng = np.random.default_rng(SEED + 3)
    A, B, C, D = spr_by_construction(rng, 4, 1, "zero")
    dt = 0.05
    d = discretize((A, B, C, D), dt, "zoh")
    E = sla.expm(np.block([[A, B], [np.zeros((1, 5))]]) * dt)
    np.testing.assert_allclose(d.matrices[0], E[:4, :4], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(d.matrices[1], E[:4, 4:], rtol=1e-10, atol=1e-12)
    assert not np.any(d.matrices[3])
    assert d.verdict == "refuted" and d.certificate.reason == "strictly_proper" and d.certificate.verify()
    pr = certify_pr(d.system)
    assert pr.verdict is Verdict.REFUTED and pr.verify()


def test_bad_input():
    g = control.tf([1.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="method must be one of"):
        discretize(g, 0.01, "matched")
    with pytest.raises(ValueError, match="dt must be positive"):
        discretize(g, 0.0)
    with pytest.raises(ValueError, match="Nyquist"):
        discretize(g, 0.01, "tustin", prewarp_frequency=400.0)
    with pytest.raises(ValueError, match="alpha must be in"):
        discretize(g, 0.01, "gbt", alpha=0.5)
    with pytest.raises(ValueError, match="alpha applies"):
        discretize(g, 0.01, "tustin", alpha=0.7)
    with pytest.raises(ValueError, match="prewarp_frequency applies"):
        discretize(g, 0.01, "zoh", prewarp_frequency=1.0)
    with pytest.raises(NotImplementedError, match="continuous-time"):
        discretize(control.tf([1.0], [1.0, -0.5], 0.1), 0.01)
    assert set(METHODS) == {"tustin", "tustin-feedthrough", "gbt", "backward-euler", "zoh", "spr"}
