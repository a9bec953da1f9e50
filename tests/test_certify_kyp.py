"""lmispr.certify.checks.kyp and lmispr.certify.continuous.lmi: the numpy check, the cvxpy constraints (reused by convex design), the LMI solve."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from lmispr.certify.checks.kyp import check_kyp_certificate
from lmispr.certify.continuous.lmi import (DEFAULT_SOLVERS, check_solver, pr_kyp_constraints, sdp_solvers, solve_kyp_lmi,
                                spr_kyp_constraints)
from lmispr.certify.numerics.reduction import feedthrough_split, kyp_matrix, symmetric_correction

from test_certify_corpus import numpy_kyp_check, spr_by_construction


def test_kyp_matrix_blocks():
    rng = np.random.default_rng(0)
    A, B, C = rng.standard_normal((3, 3)), rng.standard_normal((3, 2)), rng.standard_normal((2, 3))
    D = rng.standard_normal((2, 2))
    P = rng.standard_normal((3, 3))
    P = P + P.T
    M = kyp_matrix(P, A, B, C, D)
    np.testing.assert_allclose(M[:3, :3], P @ A + A.T @ P, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(M[:3, 3:], P @ B - C.T, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(M[3:, 3:], -(D + D.T), rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(M, M.T)


def test_feedthrough_split():
    sp = feedthrough_split(np.zeros((3, 3)))
    assert sp.null_dim == 3 and sp.W1.shape == (3, 0)
    sp = feedthrough_split(np.eye(2))
    assert sp.null_dim == 0
    D = np.diag([2.0, 0.0, 1e-14])
    sp = feedthrough_split(D)
    assert sp.null_dim == 2
    assert feedthrough_split(D, null_dim=1).null_dim == 1


def test_symmetric_correction_enforces_equality():
    rng = np.random.default_rng(3)
    (A, B, C, D), P = spr_by_construction(rng, 6, 2, "zero", return_P=True)
    Pn = P + 1e-6 * rng.standard_normal((6, 6))
    Pn = 0.5 * (Pn + Pn.T)
    Pc = symmetric_correction(Pn, B, C)
    np.testing.assert_allclose(Pc @ B, C.T, rtol=1e-12, atol=1e-12 * np.abs(C).max())
    np.testing.assert_array_equal(Pc, Pc.T)
    assert np.linalg.norm(Pc - Pn) <= 2 * np.linalg.norm(P - Pn)     # near-minimal change
    # on a subspace only
    W2 = np.array([[1.0], [0.0]])
    Pw = symmetric_correction(Pn, B, C, W2)
    np.testing.assert_allclose(Pw @ B @ W2, C.T @ W2, rtol=1e-12, atol=1e-12 * np.abs(C).max())


def test_symmetric_correction_with_more_channels_than_states():
    """B of 2 states and 3 inputs (D = 0): the equality is overdetermined; an SVD, not a square QR, solves it.

    A pH system G = G_p' Q (s I - J Q)^-1 G_p with n = 2 < m = 3 is PR with P = Q: certify_pr used to raise
    LinAlgError in the polish of P B = C' (a 2 x 3 triangular factor is not square)."""
    rng = np.random.default_rng(23)
    Y = rng.standard_normal((2, 2))
    Q = Y @ Y.T + 0.5 * np.eye(2)
    J = np.array([[0.0, 1.3], [-1.3, 0.0]])
    R = np.array([[0.4, 0.0], [0.0, 0.0]])
    Gp = rng.standard_normal((2, 3))
    A, B, C, D = (J - R) @ Q, Gp, Gp.T @ Q, np.zeros((3, 3))
    Pc = symmetric_correction(Q + 1e-7 * np.array([[1.0, 0.5], [0.5, -2.0]]), B, C)
    np.testing.assert_allclose(Pc @ B, C.T, rtol=1e-12, atol=1e-12 * np.abs(C).max())   # consistent: P = Q
    np.testing.assert_allclose(Pc, Q, rtol=1e-11, atol=1e-11 * np.abs(Q).max())
    from lmispr.certify import certify_pr
    c = certify_pr((A, B, C, D))
    assert c.verdict.value == "certified" and c.verify(), (c.reason, c.evidence)
    assert numpy_kyp_check(A, B, C, D, c.P, strict=False)


@pytest.mark.parametrize("feed", ["zero", "pd", "mixed"])
def test_check_accepts_the_constructing_certificate(feed):
    rng = np.random.default_rng(11)
    for _ in range(5):
        (A, B, C, D), P = spr_by_construction(rng, 5, 3, feed, return_P=True)
        chk = check_kyp_certificate(A, B, C, D, P)
        assert chk.ok, chk.failures
        assert chk.margins["P_min_eig_rel"] > 0 and chk.margins["kyp_min_eig_scaled"] > 0
        assert check_kyp_certificate(A, B, C, D, P, strict=False).ok
        # wrong sign, wrong scale, wrong shape, not symmetric
        assert not check_kyp_certificate(A, B, C, D, -P).ok
        if feed == "zero":
            assert not check_kyp_certificate(A, B, C, D, 1.5 * P).ok         # P B = C' fails
        assert not check_kyp_certificate(A, B, C, D, P[:-1, :-1]).ok
        Pa = P.copy()
        Pa[0, 1] += 1e-3 * abs(P).max()
        assert not check_kyp_certificate(A, B, C, D, Pa).ok


def test_check_is_invariant_under_diagonal_scaling():
    rng = np.random.default_rng(5)
    (A, B, C, D), P = spr_by_construction(rng, 6, 1, "zero", return_P=True)
    t = 10.0 ** rng.uniform(-4, 4, 6)
    At, Bt, Ct = (A * t[None, :]) / t[:, None], B / t[:, None], C * t[None, :]
    Pt = P * t[:, None] * t[None, :]
    m0 = check_kyp_certificate(A, B, C, D, P).margins
    m1 = check_kyp_certificate(At, Bt, Ct, D, Pt).margins
    for key in ("P_min_eig_scaled", "kyp_min_eig_scaled"):
        np.testing.assert_allclose(m1[key], m0[key], rtol=1e-6)
    assert check_kyp_certificate(At, Bt, Ct, D, Pt).ok


def test_check_static_gain():
    e = np.zeros((0, 0))
    assert check_kyp_certificate(e, np.zeros((0, 1)), np.zeros((1, 0)), [[1.0]], e).ok
    assert not check_kyp_certificate(e, np.zeros((0, 1)), np.zeros((1, 0)), [[0.0]], e).ok
    assert check_kyp_certificate(e, np.zeros((0, 1)), np.zeros((1, 0)), [[0.0]], e, strict=False).ok


def test_check_rejects_negative_feedthrough_on_the_null_space():
    A, B, C = np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]])
    assert check_kyp_certificate(A, B, C, [[0.0]], [[1.0]]).ok
    assert not check_kyp_certificate(A, B, C, [[-1e-9]], [[1.0]], null_dim=1).ok


def test_constraints_for_a_convex_design():
    """With A, B fixed, C is a design variable: the LMI is affine in (P, C) jointly."""
    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    B = np.array([[0.0], [1.0]])
    P = cp.Variable((2, 2), symmetric=True)
    C = cp.Variable((1, 2))
    t = cp.Variable()
    cons = spr_kyp_constraints(P, A, B, C, margin=t) + [cp.trace(P) <= 2]
    prob = cp.Problem(cp.Maximize(t), cons)
    prob.solve(solver="CLARABEL")
    assert prob.status == "optimal" and t.value > 1e-3
    Pv = symmetric_correction(P.value, B, C.value)
    chk = check_kyp_certificate(A, B, C.value, np.zeros((1, 1)), Pv)
    assert chk.ok, chk.failures
    assert numpy_kyp_check(A, B, C.value, np.zeros((1, 1)), Pv)


def test_constraints_with_feedthrough_expression():
    A, B = np.array([[-1.0]]), np.array([[1.0]])
    P = cp.Variable((1, 1), symmetric=True)
    d = cp.Variable((1, 1))
    cons = spr_kyp_constraints(P, A, B, np.array([[3.0]]), d, margin=1e-3)
    prob = cp.Problem(cp.Minimize(cp.sum(d)), cons)
    prob.solve(solver="CLARABEL")
    # with a feedthrough expression the full strict LMI is used, which needs d + d' > 0:
    # the smallest admissible d is a small positive number set by the margin
    assert prob.status == "optimal" and 0 < d.value[0, 0] < 0.1


def test_pr_constraints_accept_lossless():
    A = np.array([[0.0, 1.0], [-4.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[0.0, 1.0]])            # s/(s^2 + 4)
    P = cp.Variable((2, 2), symmetric=True)
    prob = cp.Problem(cp.Maximize(cp.lambda_min(P)), pr_kyp_constraints(P, A, B, C) + [cp.trace(P) <= 10])
    prob.solve(solver="CLARABEL")
    assert prob.status == "optimal"
    Pc = symmetric_correction(P.value, B, C)
    assert check_kyp_certificate(A, B, C, np.zeros((1, 1)), Pc, strict=False).ok
    assert numpy_kyp_check(A, B, C, np.zeros((1, 1)), Pc, strict=False)
    P2 = cp.Variable((2, 2), symmetric=True)
    prob2 = cp.Problem(cp.Minimize(0), spr_kyp_constraints(P2, A, B, C, margin=1e-3))
    prob2.solve(solver="CLARABEL")
    assert prob2.status == "infeasible"


def test_solve_kyp_lmi():
    rng = np.random.default_rng(2)
    for feed in ("zero", "pd", "mixed"):
        A, B, C, D = spr_by_construction(rng, 4, 2, feed)
        res = solve_kyp_lmi(A, B, C, None if feed == "zero" else D)
        assert res.status == "optimal" and res.t > 1e-6
        P = symmetric_correction(res.P, B, C, feedthrough_split(D).W2)
        assert check_kyp_certificate(A, B, C, D, P).ok
        assert numpy_kyp_check(A, B, C, D, P)
        assert res.attempts[0]["solver"] == "CLARABEL"
    bad = solve_kyp_lmi(np.array([[-1.0]]), np.array([[1.0]]), np.array([[-1.0]]))
    assert bad.t <= 1e-9


def test_solver_checks():
    assert DEFAULT_SOLVERS == ("CLARABEL", "SCS")
    assert set(sdp_solvers()) <= set(cp.installed_solvers())
    assert check_solver(None)[0] == "CLARABEL"
    assert check_solver(["scs", "clarabel"]) == ("SCS", "CLARABEL")
    with pytest.raises(ValueError, match="installed: CLARABEL"):
        check_solver("GUROBI_X")
    with pytest.raises(ValueError, match="not an installed SDP solver"):
        check_solver("OSQP")           # installed or not, it does not do SDPs
    with pytest.raises(TypeError):
        check_solver([1])


def test_exact_rational_definiteness():
    from fractions import Fraction

    from lmispr.certify.checks.kyp import _exact_positive_definite

    n = 12
    hilbert = [[Fraction(1, i + j + 1) for j in range(n)] for i in range(n)]
    assert _exact_positive_definite(hilbert)          # PD, although cond ~ 1e16
    assert not _exact_positive_definite([[-x for x in row] for row in hilbert])
    assert not _exact_positive_definite([[Fraction(1)] * 3 for _ in range(3)])


def test_check_certificate_decides_in_the_given_coordinates_when_the_working_realization_is_off():
    """A working realization that is not similar to rounding level cannot carry a certificate, but a P that
    passes the check on the given data alone (with the given data's own tolerances) is a certificate."""
    from lmispr.certify.api import DEFAULT_TOLERANCES
    from lmispr.certify.checks.kyp import check_certificate
    from lmispr.systems import StateSpaceData

    rng = np.random.default_rng(5)
    (A, B, C, D), P = spr_by_construction(rng, 6, 2, "pd", return_P=True)
    sys = StateSpaceData(A, B, C, D)
    T = rng.standard_normal((6, 6)) + 3 * np.eye(6)
    Ti = np.linalg.inv(T)
    work = StateSpaceData(Ti @ A @ T + 1e-6 * np.abs(A).max() * np.eye(6), Ti @ B, C @ T, D)   # off by 1e-6
    Pw = T.T @ P @ T
    ok, margins, info = check_certificate(sys, P, True, 0, DEFAULT_TOLERANCES, working=work, T=T, P_working=Pw)
    assert ok and info["decided_in"] == "given" and info["P_checked_in_given"]
    assert any("not similar" in f for f in info["working_check_failures"])
    assert numpy_kyp_check(A, B, C, D, P, strict=True)
    # a P that fails on the given data is rejected, whatever the working realization
    Pbad = P - 1.01 * np.linalg.eigvalsh(P)[0] * np.eye(6)          # not positive definite
    ok, _, info = check_certificate(sys, Pbad, True, 0, DEFAULT_TOLERANCES, working=work, T=T, P_working=Pw)
    assert not ok and info["failures"]
