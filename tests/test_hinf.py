"""The verified closed-loop H-infinity norm: bracket, peak, instability and the gradient at the peak."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import minimize_scalar

import lmispr
from lmispr.h2 import closed_loop
from lmispr.hinf import hinf_norm, hinf_norm_and_gradient, loop_response, system_hinf_norm


def _grid_norm(A, B, C, n=8000):
    """An independent reference: a dense log grid (python-control's frequency response), refined locally."""
    import control

    sys = control.ss(A, B, C, np.zeros((C.shape[0], B.shape[1])))
    lam = np.abs(np.linalg.eigvals(A))
    w = [[0.0], np.geomspace(1e-3 * lam.min(), 1e3 * lam.max(), n)]
    for z in np.linalg.eigvals(A):      # and 200 points across every resonance
        w.append(abs(z.imag) + abs(z.real) * np.linspace(-20, 20, 200))
    w = np.unique(np.concatenate(w))
    w = w[w >= 0]

    def smax(x):
        return float(np.linalg.norm(np.asarray(sys(1j * x)).reshape(C.shape[0], B.shape[1]), 2))

    G = np.moveaxis(np.asarray(sys(1j * w)).reshape(C.shape[0], B.shape[1], w.size), 2, 0)
    s = np.linalg.norm(G, 2, axis=(1, 2))
    best, w_best = float(s.max()), float(w[int(np.argmax(s))])
    for i in np.argsort(s)[-5:]:
        lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
        r = minimize_scalar(lambda x: -smax(x), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12 * hi})
        if -r.fun > best:
            best, w_best = -float(r.fun), float(r.x)
    return best, w_best


def _random_stable(rng, n, m, p, damping=0.02):
    """A lightly damped stable system with random modal frequencies."""
    A = np.zeros((n, n))
    for k in range(n // 2):
        w = rng.uniform(0.5, 20.0)
        A[2 * k:2 * k + 2, 2 * k:2 * k + 2] = [[0.0, 1.0], [-w * w, -2 * damping * w]]
    if n % 2:
        A[-1, -1] = -rng.uniform(0.1, 5.0)
    S = rng.standard_normal((n, n))
    S = np.eye(n) + 0.3 * S / np.linalg.norm(S, 2)
    A = np.linalg.solve(S, A @ S)
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n))




@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_bracket_contains_the_refined_grid_maximum(seed):
    rng = np.random.default_rng(seed)
    A, B, C = _random_stable(rng, 7, 2, 3)
    r = system_hinf_norm(A, B, C)
    ref, w_ref = _grid_norm(A, B, C)
    assert r.stable and r.lower <= r.value <= r.upper
    assert r.upper / r.lower - 1 <= 2.1e-7
    # the grid can only find points below the certified upper bound, and our attained peak is not below the grid's
    assert ref <= r.upper * (1 + 1e-12)
    assert r.lower >= ref * (1 - 1e-9)
    assert_allclose(r.omega, w_ref, rtol=1e-4)
    assert r.axis_margin > r.axis_tol


@pytest.mark.parametrize("example", [1, 2, 3, 4])
def test_h2_optimal_loops_of_the_beams_match_grid_and_linfnorm(example):
    from baselines.lqg import h2_optimal

    plant = lmispr.plants.pinned_beam(example=example)
    K = h2_optimal(plant, certify=False)
    r = hinf_norm(plant, (K.Ac, K.Bc, K.Cc))
    A, B, C = closed_loop(plant, (K.Ac, K.Bc, K.Cc))
    ref, _ = _grid_norm(A, B, C)
    assert r.lower >= ref * (1 - 1e-9) and ref <= r.upper * (1 + 1e-12)
    # the independent sweep: 4.00, 2.51, 5.56, 5.89
    assert round(r.value, 2) == {1: 4.00, 2: 2.51, 3: 5.56, 4: 5.89}[example]
    pytest.importorskip("slycot")
    import control

    gpeak, fpeak = control.linfnorm(control.ss(A, B, C, np.zeros((C.shape[0], B.shape[1]))))
    assert_allclose(r.value, float(gpeak), rtol=1e-7)
    assert_allclose(r.omega, float(fpeak), rtol=1e-5)


def test_arm_with_prewrap_matches_grid():
    plant = lmispr.plants.single_link()
    ctrl = (-30.0 * np.eye(1), np.eye(1), 30.0 * np.eye(1))
    r = hinf_norm(plant, ctrl, 2.0)
    A, B, C = closed_loop(plant, ctrl, 2.0)
    ref, _ = _grid_norm(A, B, C)
    assert r.stable and ref <= r.upper * (1 + 1e-12) and r.lower >= ref * (1 - 1e-9)


def test_unstable_loop_is_infinite():
    plant = lmispr.plants.pinned_beam(example=1)
    r = hinf_norm(plant, ([[1.0]], [[1.0]], [[1.0]]))       # an unstable controller pole
    assert not r.stable and r.value == np.inf and np.isnan(r.omega)
    _, g = hinf_norm_and_gradient(plant, ([[1.0]], [[1.0]], [[1.0]]))
    assert g is None


def test_bad_input_names_the_argument():
    plant = lmispr.plants.pinned_beam(example=1)
    with pytest.raises(ValueError, match="rtol"):
        hinf_norm(plant, ([[-1.0]], [[1.0]], [[1.0]]), rtol=0.5)
    with pytest.raises(ValueError, match="Bc"):
        hinf_norm(plant, ([[-1.0]], [[1.0, 2.0]], [[1.0]]))


def test_loop_response_derivative_matches_finite_differences():
    rng = np.random.default_rng(7)
    plant = lmispr.plants.two_link()
    nc, m = 4, plant.m
    Ac = -np.diag(rng.uniform(5, 50, nc))
    Bc, Cc = rng.standard_normal((nc, m)), rng.standard_normal((m, nc))
    Kp = np.array([[3.0, 0.2], [0.2, 2.0]])
    w = np.array([0.0, 3.0, 17.0])
    base = loop_response(plant, (Ac, Bc, Cc), w, Kp)
    d = [rng.standard_normal(X.shape) for X in (Ac, Bc, Cc, Kp)]
    d[3] = d[3] + d[3].T
    h = 1e-4      # the loop has a slow mode (abscissa -4e-4, cond(Azw) 2e8): smaller steps lose to rounding
    Tp = loop_response(plant, (Ac + h * d[0], Bc + h * d[1], Cc + h * d[2]), w, Kp + h * d[3]).T
    Tm = loop_response(plant, (Ac - h * d[0], Bc - h * d[1], Cc - h * d[2]), w, Kp - h * d[3]).T
    fd = (Tp - Tm) / (2 * h)
    assert_allclose(base.derivative(*d), fd, rtol=1e-6, atol=1e-7 * np.abs(fd).max())


@pytest.mark.parametrize("which", ["beam1", "single-link"])
def test_gradient_at_the_peak_matches_finite_differences_of_the_norm(which):
    from baselines.lqg import h2_optimal

    if which == "beam1":
        plant = lmispr.plants.pinned_beam(example=1)
        K = h2_optimal(plant, certify=False)
        ctrl, Kp = (K.Ac, K.Bc, K.Cc), None
    else:
        plant = lmispr.plants.single_link()
        ctrl, Kp = (-30.0 * np.eye(1), np.eye(1), 30.0 * np.eye(1)), np.array([[2.0]])
    r, g = hinf_norm_and_gradient(plant, ctrl, Kp)
    assert g.gap > 1e-3             # a simple top singular value: the norm is differentiable here
    rng = np.random.default_rng(11)
    mats = list(ctrl) + ([Kp] if Kp is not None else [])
    grads = [g.Ac, g.Bc, g.Cc] + ([g.Kp] if Kp is not None else [])
    for _ in range(3):
        d = [rng.standard_normal(X.shape) * (1e-3 * max(1.0, np.abs(X).max())) for X in mats]
        if Kp is not None:
            d[3] = d[3] + d[3].T
        h = 1e-3

        def val(t):
            M = [X + t * D for X, D in zip(mats, d)]
            return hinf_norm(plant, tuple(M[:3]), M[3] if Kp is not None else None).value

        fd = (val(h) - val(-h)) / (2 * h)
        an = sum(float(np.sum(G * D)) for G, D in zip(grads, d))
        assert_allclose(an, fd, rtol=2e-4, atol=1e-9 * r.value)
