"""The convex fixed-pole Ritz designs: the exact SPR set, the approximation QP and the SCP.

Every random test has a fixed seed. The frequency-domain checks are
independent of the LMI code: a dense sweep of the Hermitian part in the
normalised frequency ``nu = w / a`` (the SPR set of the Ritz coefficients does
not depend on ``a``), the pole check and the high-frequency condition
``lim w^2 (G + G^H) > 0``, and, where it is installed, ``certify_spr``.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import lmispr
from lmispr.design.convex_ritz import (
    PAPER_POLES,
    RitzSPRSet,
    design_convex_ritz_approx,
    design_convex_ritz_scp,
    pole_grid,
    ritz_controller,
)
from lmispr.design.result import NotApplicable
from lmispr.plant import GeneralizedPlant

try:  # the certification module is written in parallel; fall back to the sweep without it
    from lmispr.certify import certify_spr
except ImportError:  # pragma: no cover
    certify_spr = None

NU = np.geomspace(1e-5, 1e5, 4001)


# ------------------------------------------------------------------ independent frequency-domain SPR test
def hermitian_margin(a: float, C: np.ndarray) -> float:
    """min over nu of lambda_min((1 + nu^2) a (G + G^H)(j a nu)) / ||C||, and the two limits.

    ``G`` is evaluated from the series ``sum_n H_n (s - a)^(n-1) / (s + a)^n``
    itself (not from a realization). The factor ``(1 + nu^2) a`` makes the
    quantity finite and positive at both ends for an SPR ``G``; its limits
    are ``a (G(0) + G(0)')`` and ``lim w^2 (G + G^H) / a
    = sum_n (2n - 1) (H_n + H_n')`` (from ``phi_n(s) = 1/s - (2n - 1) a / s^2
    + ...``: the high-frequency condition). A nonzero skew part of the first
    Markov parameter ``sum_n H_n`` makes ``G + G^H`` indefinite at high
    frequency, which the sweep sees. The poles are all at ``-a < 0``.
    """
    C = np.atleast_2d(np.asarray(C, dtype=float))
    m = C.shape[0]
    N = C.shape[1] // m
    H = np.stack([C[:, n * m:(n + 1) * m] for n in range(N)])           # (N, m, m)
    s = 1j * a * NU
    phi = np.stack([(s - a) ** n / (s + a) ** (n + 1) for n in range(N)])  # (N, len(NU))
    G = np.einsum("nk,nij->kij", phi, H)
    herm = (G + np.conj(np.transpose(G, (0, 2, 1)))) * ((1 + NU ** 2) * a)[:, None, None]
    vals = np.linalg.eigvalsh(herm)[:, 0]
    G0 = sum(H[n] * (-a) ** n / a ** (n + 1) for n in range(N))
    hf = sum((2 * n + 1) * (H[n] + H[n].T) for n in range(N))
    lim = [np.linalg.eigvalsh(a * (G0 + G0.T))[0], np.linalg.eigvalsh(hf)[0]]
    return float(min(vals.min(), *lim) / np.linalg.norm(C))


def _certified(sys) -> bool | None:
    if certify_spr is None:
        return None
    c = certify_spr(sys)
    assert c.verdict.value in ("certified", "refuted"), f"certify_spr was inconclusive: {c}"
    if c.verdict.value == "certified":
        assert c.verify()
    return c.is_spr


def test_unit_realization_is_input_normal():
    # the LMIs are posed on A1 = Ac / a, whose controllability Gramian is I / 2
    for N in range(1, 9):
        S = RitzSPRSet(N)
        W = 0.5 * np.eye(N)
        assert_allclose(S.A1 @ W + W @ S.A1.T + S.B @ S.B.T, 0.0, atol=1e-13)


@pytest.mark.parametrize("N", [1, 2, 3, 4, 5])
def test_lmi_set_equals_frequency_domain_spr_set_siso(N):
    rng = np.random.default_rng(100 + N)
    S = RitzSPRSet(N)
    verdicts = []
    for _ in range(16):
        h = rng.standard_normal(N) * 0.6 ** np.arange(N)
        h[0] = abs(h[0]) + 0.3 * rng.random()
        a = float(np.exp(rng.uniform(-2, 4)))
        freq = hermitian_margin(a, h)
        kyp = S.kyp_margin(h)
        if abs(freq) < 1e-3 or abs(kyp) < 1e-7:      # too close to the boundary to call either way
            continue
        assert (kyp > 0) == (freq > 0), (h, kyp, freq)
        cert = _certified(ritz_controller(a, h))
        if cert is not None:
            assert cert == (freq > 0)
        verdicts.append(freq > 0)
    assert 3 <= sum(verdicts) <= len(verdicts) - (3 if N > 1 else 0), verdicts


@pytest.mark.parametrize("N", [1, 2, 3])
def test_lmi_set_equals_frequency_domain_spr_set_mimo(N):
    # random symmetric "P" give coefficients with a symmetric first Markov parameter; whether some
    # other P certifies them is what the LMI decides
    rng = np.random.default_rng(200 + N)
    S = RitzSPRSet(N, m=2)
    verdicts = []
    for _ in range(12):
        E = rng.standard_normal((2 * N, 2 * N))
        E = (E + E.T) / np.linalg.norm(E + E.T, 2)
        P = S.P0 + 10 ** rng.uniform(-1.5, 0.5) * E       # S.P0 certifies [I, 0, ..., 0]
        C = S.B.T @ P
        freq = hermitian_margin(5.0, C)
        kyp = S.kyp_margin(C)
        if abs(freq) < 1e-3 or abs(kyp) < 1e-7:
            continue
        assert (kyp > 0) == (freq > 0), (C, kyp, freq)
        cert = _certified(ritz_controller(5.0, C))
        if cert is not None:
            assert cert == (freq > 0)
        verdicts.append(freq > 0)
    assert any(verdicts) and not all(verdicts), verdicts
    # a skew first Markov parameter is never SPR, and the LMI says so
    C = np.hstack([np.array([[1.0, 0.5], [-0.5, 1.0]])] + [np.zeros((2, 2))] * (N - 1))
    assert hermitian_margin(5.0, C) < 0 and not S.contains(C)


def test_design_set_is_spr_and_inherited_by_the_next_order():
    import cvxpy as cp

    rng = np.random.default_rng(7)
    for N, m in ((3, 1), (2, 2)):
        S = RitzSPRSet(N, m, margin=1e-3)
        P = cp.Variable((S.size, S.size), symmetric=True)
        C = S.coefficients(P)
        target = rng.standard_normal((m, S.size))
        cp.Problem(cp.Minimize(cp.sum_squares(C - target)), S.constraints(P)).solve(solver="CLARABEL")
        Pv = P.value
        Cv = S.coefficients(Pv)
        assert S.check(Pv).ok
        # the strict certificate is a KYP matrix of the normalised realization
        Pc = S.certificate(Pv)
        assert_allclose(Pc @ S.B, Cv.T, atol=1e-12)
        assert np.linalg.eigvalsh(Pc @ S.A1 + S.A1.T @ Pc)[-1] < 0 < np.linalg.eigvalsh(Pc)[0]
        assert hermitian_margin(1.0, Cv) > 0
        # G - margin trace(P) I / (s + 1) is still positive real
        assert hermitian_margin(1.0, Cv - 1e-3 * np.trace(Pv) * S.C0) > -1e-9
        # [C, 0] is in the next order's set, certified by blkdiag(P, 0)
        S2 = RitzSPRSet(N + 1, m, margin=1e-3)
        P2 = np.block([[Pv, np.zeros((S.size, m))], [np.zeros((m, S.size + m))]])
        assert_allclose(S2.coefficients(P2), np.hstack([Cv, np.zeros((m, m))]), atol=1e-14)
        assert S2.check(P2).ok


def _toy_mimo_plant() -> GeneralizedPlant:
    """A stable, collocated 2 x 2 mechanical plant (two masses, three springs, light damping)."""
    M, K = np.diag([1.0, 2.0]), np.array([[3.0, -1.0], [-1.0, 2.0]])
    Dm = 0.02 * K
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, K), -np.linalg.solve(M, Dm)]])
    B2 = np.vstack([np.zeros((2, 2)), np.linalg.inv(M)])
    C2 = np.hstack([np.zeros((2, 2)), np.eye(2)])
    C1 = np.vstack([np.hstack([np.eye(2), np.zeros((2, 2))]), np.zeros((2, 4))])
    D12 = np.vstack([np.zeros((2, 2)), 0.5 * np.eye(2)])
    B1 = np.hstack([B2, np.zeros((4, 2))])
    D21 = np.hstack([np.zeros((2, 2)), 0.2 * np.eye(2)])
    return GeneralizedPlant(A=A, B1=B1, B2=B2, C1=C1, D12=D12, C2=C2, D21=D21, name="toy-mimo")


@pytest.mark.parametrize("weight", ["closed-loop", "none"])
@pytest.mark.parametrize("which", ["beam1", "toy-mimo"])
def test_approximation_gramian_objective_matches_frequency_grid(weight, which):
    from baselines.lqg import h2_optimal

    from lmispr.design.convex_ritz.approx_objective import ApproxObjective as _ApproxObjective
    from lmispr.design.convex_ritz.approx_objective import as_reference as _as_reference

    plant = lmispr.plants.pinned_beam(example=1) if which == "beam1" else _toy_mimo_plant()
    ref = _as_reference(h2_optimal(plant, certify=False), plant)
    exact = _ApproxObjective(plant, ref, weight, "gramian", 0)
    grid = _ApproxObjective(plant, ref, weight, "grid", 6000)
    rng = np.random.default_rng(3)
    for a, N in ((0.7, 2), (3.0, 3)):
        G1, c1, r1 = exact.quadratic(a, N)
        G2, c2, r2 = grid.quadratic(a, N)
        scale = np.linalg.norm(G1)
        assert_allclose(G2, G1, atol=2e-5 * scale)
        assert_allclose(c2, c1, atol=2e-5 * np.sqrt(scale * r1))
        assert_allclose(r2, r1, rtol=2e-5)
        Cc = rng.standard_normal((plant.m, N * plant.m))
        assert_allclose(grid.value(a, Cc), exact.value(a, Cc), rtol=1e-4)
    # the objective is the (weighted) H2 norm of the error: zero weight error at K_ref itself
    if weight == "none":
        th = rng.standard_normal(G1.shape[0])
        val = th @ G1 @ th - 2 * c1 @ th + r1
        assert val >= -1e-12 * r1


def test_approximation_weighted_objective_is_the_second_order_model_of_J2():
    # near K_ref (stationary), J2^2(K_ref + dK) - J2^2(K_ref) = ||W_o dK W_i||^2 + O(|dK|^3); here dK is
    # a scaled Ritz controller, whose weighted norm is the QP objective minus its value at G = 0
    from baselines.lqg import h2_optimal

    from lmispr.design.convex_ritz.approx_objective import ApproxObjective as _ApproxObjective
    from lmispr.design.convex_ritz.approx_objective import as_reference as _as_reference

    plant = lmispr.plants.pinned_beam(example=2)
    sol = h2_optimal(plant, certify=False)
    ref = _as_reference(sol, plant)
    obj = _ApproxObjective(plant, ref, "closed-loop", "gramian", 0)
    a, h = 2.0, np.array([[0.3, -0.1]])
    G, c, r0 = obj.quadratic(a, 2)
    th = h.ravel()
    Ar, Br, Cr = sol.Ac, sol.Bc, sol.Cc
    Ag, Bg, Cg = ritz_controller(a, h)
    for eps in (1e-3, 2e-3):
        ctrl = (np.block([[Ar, np.zeros((Ar.shape[0], 2))], [np.zeros((2, Ar.shape[0])), Ag]]),
                np.vstack([Br, Bg]), np.hstack([Cr, eps * Cg]))
        dJ = lmispr.h2_norm(plant, ctrl) ** 2 - sol.J2 ** 2
        assert_allclose(dJ, eps ** 2 * th @ G @ th, rtol=2e-2)


def test_scp_decreases_J2_monotonically_and_stays_spr():
    plant = lmispr.plants.pinned_beam(example=1)
    r = design_convex_ritz_scp(plant, N=3, quick=True, certify=certify_spr is not None)
    h = np.array(r.history)
    assert h.size >= 3 and np.all(np.diff(h) <= 1e-12 * h[:-1])
    ev = r.info["evolution"]
    assert [e["n"] for e in ev] == [1, 2, 3]
    assert all(ev[i + 1]["J2"] <= ev[i]["J2"] * (1 + 1e-12) for i in range(len(ev) - 1))
    assert r.J2 == pytest.approx(min(e["J2"] for e in ev), rel=1e-12)
    for e in ev:  # every order's result is SPR
        assert hermitian_margin(e["a"], np.array([e["h"]])) > 0
    cert = r.info["lmi_certificate"]
    assert cert["verified"] and cert["kyp_check"]["ok"]
    Ac, Bc, Cc = ritz_controller(ev[-1]["a"], np.array([ev[-1]["h"]]))
    P = np.array(cert["P"])
    assert_allclose(P @ Bc, Cc.T, rtol=1e-12, atol=1e-14 * np.abs(Cc).max())
    assert np.linalg.eigvalsh(P @ Ac + Ac.T @ P)[-1] < 0 < np.linalg.eigvalsh(P)[0]
    if certify_spr is not None:
        assert r.is_spr and r.certificate.verify()
    # the result's order and J2 are consistent with the evolution
    assert r.order == r.info["best_n"] and np.isfinite(r.J2) and r.family == "convex"


def test_scp_proximal_model_also_descends():
    plant = lmispr.plants.pinned_beam(example=2)
    r = design_convex_ritz_scp(plant, N=2, quick=True, model="proximal", approx_starts=False, certify=False)
    h = np.array(r.history)
    assert np.all(np.diff(h) <= 1e-12 * h[:-1]) and h[-1] < h[0]


def test_scp_with_fixed_pole_and_start():
    plant = lmispr.plants.pinned_beam(example=3)
    r = design_convex_ritz_scp(plant, N=2, quick=True, a=4.0, start={"a": 4.0, "h": [0.5]}, certify=False)
    assert all(e["a"] == 4.0 for e in r.info["evolution"]) and r.info["pole"] == "fixed"
    assert r.info["evolution"][0]["start"] == "given start"
    assert r.J2 < lmispr.h2_norm(plant, ritz_controller(4.0, [[0.5]]))


def test_scp_designs_kp_on_the_single_link():
    plant = lmispr.plants.single_link()
    r = design_convex_ritz_scp(plant, N=2, quick=True, approx_starts=False, certify=certify_spr is not None)
    assert r.Kp is not None and np.linalg.eigvalsh(r.Kp)[0] > 0
    # at least as good as the paper's first-order Table 2 controller on this model
    from lmispr.parameterizations.ritz import ritz_realization

    Ac, Bc = ritz_realization(67.5816, 1)
    paper = lmispr.h2_norm(plant, (Ac, Bc, np.array([[147.0903]])), 2.1565)
    assert r.J2 < paper
    assert r.info["lmi_certificate"]["verified"]
    if certify_spr is not None:
        assert r.is_spr


def test_scp_kp_bound_is_an_lmi_constraint():
    plant = lmispr.plants.single_link()
    r = design_convex_ritz_scp(plant, N=2, quick=True, approx_starts=False, kp_max=3.0, certify=False)
    assert 0 < r.Kp[0, 0] <= 3.0 * (1 + 1e-7)
    with pytest.raises(ValueError, match="has no Cp"):
        design_convex_ritz_scp(lmispr.plants.pinned_beam(example=1), quick=True, kp_max=3.0)


def test_mimo_scp_and_approx_on_a_toy_plant():
    plant = _toy_mimo_plant()
    r = design_convex_ritz_scp(plant, N=2, quick=True, certify=certify_spr is not None)
    assert r.Ac.shape == (4, 4) and len(r.info["H"]) == 2 and np.shape(r.info["H"][0]) == (2, 2)
    markov = r.Cc @ r.Bc
    assert_allclose(markov, markov.T, atol=1e-12 * np.abs(markov).max())
    assert hermitian_margin(r.info["a"], r.Cc) > 0
    h = np.array(r.history)
    assert np.all(np.diff(h) <= 1e-12 * h[:-1])
    ra = design_convex_ritz_approx(plant, N=2, quick=True, certify=certify_spr is not None)
    assert ra.info["evaluation"] == "gramian" and hermitian_margin(ra.info["a"], ra.Cc) > 0
    if certify_spr is not None:
        assert r.is_spr and ra.is_spr


def test_approx_results_are_certified_and_searched_over_the_pole():
    plant = lmispr.plants.pinned_beam(example=2)
    r = design_convex_ritz_approx(plant, N=3, quick=True, certify=certify_spr is not None)
    poles = [a for a, _ in r.info["a_search"]]
    assert any(abs(a - PAPER_POLES[0]) < 1e-9 for a in poles)
    best = min(J2 for _, J2 in r.info["a_search"])
    assert r.J2 == pytest.approx(best, rel=1e-12)
    assert r.info["lmi_certificate"]["verified"] and 0 < r.info["objective"] < 1
    assert hermitian_margin(r.info["a"], r.Cc) > 0
    if certify_spr is not None:
        assert r.is_spr and r.certificate.verify()
    # a fixed pole gives one QP
    r1 = design_convex_ritz_approx(plant, N=2, a=2.0, certify=False)
    assert r1.info["a_search"] == [(2.0, pytest.approx(r1.J2, rel=1e-12))]


def test_pole_grid_holds_the_paper_poles():
    g = pole_grid(lmispr.plants.single_link())
    for a in PAPER_POLES:
        assert np.any(np.isclose(g, a))
    assert np.all(np.diff(g) > 0)


def test_bad_input_is_rejected_with_clear_errors():
    beam = lmispr.plants.pinned_beam(example=1)
    with pytest.raises(TypeError, match="unknown options"):
        design_convex_ritz_scp(beam, quick=True, nonsense=1)
    with pytest.raises(ValueError, match="not an installed SDP solver"):
        design_convex_ritz_approx(beam, quick=True, solver="NOPE")
    with pytest.raises(ValueError, match="N must be an integer"):
        design_convex_ritz_scp(beam, N=0)
    with pytest.raises(ValueError, match="margin must be positive"):
        design_convex_ritz_approx(beam, margin=-1.0)
    with pytest.raises(ValueError, match="model must be"):
        design_convex_ritz_scp(beam, model="newton")
    with pytest.raises(TypeError, match="GeneralizedPlant"):
        design_convex_ritz_scp("beam1")
    with pytest.raises(ValueError, match="start must be a mapping"):
        design_convex_ritz_scp(beam, start={"h": [1.0]})
    with pytest.raises(ValueError, match="C must have shape"):
        RitzSPRSet(2).kyp_margin([1.0, 2.0, 3.0])
    wide = GeneralizedPlant(A=-np.eye(2), B1=np.hstack([np.eye(2), np.zeros((2, 1))]), B2=np.eye(2),
                            C1=np.vstack([np.eye(2), np.zeros((2, 2))]), D12=np.vstack([np.zeros((2, 2)), np.eye(2)]),
                            C2=np.array([[1.0, 0.0]]), D21=np.array([[0.0, 0.0, 1.0]]), name="wide")
    for design in (design_convex_ritz_scp, design_convex_ritz_approx):
        with pytest.raises(NotApplicable, match="square"):
            design(wide, quick=True)


def test_two_link_matrix_coefficient_design():
    plant = lmispr.plants.two_link()
    r = design_convex_ritz_scp(plant, N=3, quick=True)
    assert r.Ac.shape == (6, 6) and r.Kp.shape == (2, 2) and np.linalg.eigvalsh(r.Kp)[0] > 0
    assert r.info["lmi_certificate"]["verified"]
    assert hermitian_margin(r.info["a"], r.Cc) > 0
    if certify_spr is not None:
        assert r.is_spr


@pytest.mark.slow
@pytest.mark.parametrize("plant_name", ["single-link", "two-link", "beam1"])
def test_scp_is_at_least_as_good_as_the_paper_route(plant_name):
    # the target: at every order n of the paper's sweep, J2 at least as low as paper-ritz
    sqp = pytest.importorskip("lmispr.design.sqp")
    plant = {"single-link": lmispr.plants.single_link, "two-link": lmispr.plants.two_link,
             "beam1": lambda: lmispr.plants.pinned_beam(example=1)}[plant_name]()
    ours = design_convex_ritz_scp(plant, N=5, certify=False)
    paper = sqp.design_ritz(plant, n_max=5, certify=False)
    mine = {e["n"]: e["J2"] for e in ours.info["evolution"]}
    for e in paper.info["evolution"]:
        assert mine[e["n"]] <= e["J2"] * (1 + 1e-6), (e["n"], mine[e["n"]], e["J2"])
