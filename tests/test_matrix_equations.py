"""solve_care and SylvesterSolver against scipy's solvers and against the equations themselves."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from numpy.testing import assert_allclose

import lmispr
import lmispr.matrix_equations as me
from lmispr.matrix_equations import SylvesterSolver, care_residual, solve_care


def _random_problem(rng, n, m, cross):
    A = rng.standard_normal((n, n)) * rng.uniform(0.2, 3.0)
    B = rng.standard_normal((n, m))
    F = rng.standard_normal((n, n))
    Q = F @ F.T / n
    G = rng.standard_normal((m, m))
    R = G @ G.T + 0.5 * np.eye(m)
    S = 0.1 * rng.standard_normal((n, m)) if cross else None
    if S is not None:
        Q = Q + S @ np.linalg.solve(R, S.T)      # keeps [[Q, S], [S', R]] >= 0
    return A, B, Q, R, S


@pytest.mark.parametrize("seed", range(12))
def test_solve_care_matches_scipy_and_stabilises(seed):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 25)), int(rng.integers(1, 4))
    A, B, Q, R, S = _random_problem(rng, n, m, cross=bool(seed % 2))
    X = solve_care(A, B, Q, R, S, min_states=0)
    Xs = sla.solve_continuous_are(A, B, Q, R, s=S)
    assert_allclose(X, X.T, rtol=0, atol=0)
    assert_allclose(X, Xs, rtol=1e-7, atol=1e-9 * np.linalg.norm(Xs))
    assert care_residual(A, B, Q, R, X, S) <= max(1e-10, 10 * care_residual(A, B, Q, R, Xs, S))
    K = np.linalg.solve(R, B.T @ X + (0 if S is None else S.T))
    assert np.max(np.linalg.eigvals(A - B @ K).real) < 0


@pytest.mark.parametrize("n_modes", [5, 25, 60])
def test_solve_care_on_the_beam_is_more_accurate_than_scipy(n_modes):
    p = lmispr.plants.pinned_beam(example=1, n_modes=n_modes)
    args = (p.A, p.B2, p.C1.T @ p.C1, p.D12.T @ p.D12)
    assert me._hamiltonian_care(*args, np.zeros_like(p.B2), me.CARE_RTOL) is not None     # the fast path is taken
    X, Xs = solve_care(*args, min_states=0), sla.solve_continuous_are(*args)
    assert care_residual(*args, X) <= care_residual(*args, Xs)
    assert_allclose(X, Xs, rtol=1e-8, atol=1e-10 * np.linalg.norm(Xs))


def test_solve_care_falls_back_to_scipy(monkeypatch):
    # An indefinite R (an H-infinity-type equation): no Cholesky factor, so scipy solves it.
    # -2X + X^2/4 + 1 = 0 has the stabilising root X = 4 - sqrt(12) (closed loop -1 + X/4 < 0).
    A, B, Q, R = np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[-4.0]])
    assert me._hamiltonian_care(A, B, Q, R, np.zeros((1, 1)), me.CARE_RTOL) is None
    assert_allclose(solve_care(A, B, Q, R, min_states=0), [[4.0 - np.sqrt(12.0)]], rtol=1e-12)
    # When the fast path declines, scipy's answer is what comes back, unchanged.
    monkeypatch.setattr(me, "_hamiltonian_care", lambda *a: None)
    b = lmispr.plants.pinned_beam(example=2)
    Xs = sla.solve_continuous_are(b.A, b.B2, b.C1.T @ b.C1, b.D12.T @ b.D12)
    assert_allclose(solve_care(b.A, b.B2, b.C1.T @ b.C1, b.D12.T @ b.D12, min_states=0), 0.5 * (Xs + Xs.T),
                    rtol=0, atol=0)


def test_solve_care_on_the_prewrapped_two_link_arm():
    # Entries over eleven decades: balancing plus one Newton step make the fast path as accurate as scipy.
    p = lmispr.plants.two_link().prewrap(1.0)
    args = (p.A, p.B2, p.C1.T @ p.C1, p.D12.T @ p.D12)
    S = p.C1.T @ p.D12
    X, Xs = solve_care(*args, S, min_states=0), sla.solve_continuous_are(*args, s=S)
    assert care_residual(*args, X, S) <= max(1e-10, care_residual(*args, Xs, S))
    assert_allclose(X, Xs, rtol=1e-6, atol=1e-9 * np.linalg.norm(Xs))


def test_small_problems_take_scipys_solution_exactly():
    # the study's plants (n <= 30): bit for bit what scipy returns, so the SQP designs are unchanged
    p = lmispr.plants.two_link().prewrap(3.0)
    args = (p.A, p.B2, p.C1.T @ p.C1, p.D12.T @ p.D12)
    S = p.C1.T @ p.D12
    Xs = sla.solve_continuous_are(*args, s=S)
    assert_allclose(solve_care(*args, S), 0.5 * (Xs + Xs.T), rtol=0, atol=0)
    big = lmispr.plants.pinned_beam(example=1, n_modes=16)       # 32 states: the fast path
    args = (big.A, big.B2, big.C1.T @ big.C1, big.D12.T @ big.D12)
    assert not np.array_equal(solve_care(*args), sla.solve_continuous_are(*args))


def test_solve_care_without_a_stabilising_solution_raises():
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])          # the unstable mode is not controllable
    for min_states in (0, 30):
        with pytest.raises((np.linalg.LinAlgError, ValueError)):
            solve_care(A, B, np.eye(2), np.eye(1), min_states=min_states)


@pytest.mark.parametrize("seed", range(5))
def test_sylvester_solver_matches_scipy(seed):
    rng = np.random.default_rng(100 + seed)
    k = int(rng.integers(3, 30))
    B = rng.standard_normal((k, k)) - 4 * np.eye(k)
    solver = SylvesterSolver(B)
    for _ in range(3):
        n = int(rng.integers(1, 8))
        A = rng.standard_normal((n, n)) - 4 * np.eye(n)
        C = rng.standard_normal((n, k))
        X = solver.solve(A, C)
        assert_allclose(A @ X + X @ B, C, atol=1e-11 * np.linalg.norm(C))
        assert_allclose(X, sla.solve_sylvester(A, B, C), rtol=1e-9, atol=1e-12)


def test_sylvester_solver_checks_shapes():
    solver = SylvesterSolver(np.eye(3))
    with pytest.raises(ValueError, match="C must be 2 x 3"):
        solver.solve(np.eye(2), np.ones((2, 2)))
    with pytest.raises(ValueError, match="B must be a square matrix"):
        SylvesterSolver(np.ones((2, 3)))
