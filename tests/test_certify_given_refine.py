"""The given-coordinates refinement of strict certificates (``lmispr.certify.continuous.given``).

A lightly damped structure moved by a dense similarity of condition 1e2 to 1e3: the certifier's first
``P`` (built in the modal working realization) is a certificate, but a plain double-precision check in
the given coordinates does not pass; the margin SDP in the given metric makes one that does. Checked
against the test suite's own plain check (``tests/plain_kyp.py``, with rounding bounds), the
certifier's independent check (``verify``) and, where python-flint is installed, 256-bit arithmetic.
"""

from __future__ import annotations

import numpy as np
import pytest

from lmispr.certify import certify_spr
from lmispr.certify.checks.plain import plain_kyp_margin, robust_plain_pass
from lmispr.certify.continuous import given as given_mod
from tests.invariance_corpus import dense_similarity, kyp_system, structure_modal, transform
from tests.plain_kyp import exact_lyapunov_lmax, exact_lyapunov_matrix, plain_kyp_check


def _moved_structure(seed: int) -> tuple:
    """The draw of the search that found these cases (7 or 8 modes, m = 2, condition 185 or 196)."""
    rng = np.random.default_rng(seed)
    nm, m = int(rng.integers(3, 9)), int(rng.integers(1, 3))
    cond, dec = float(10 ** rng.uniform(1.5, 3)), float(rng.uniform(1.5, 3))
    s = structure_modal(nm, m, rng, decades=dec)
    T, Ti = dense_similarity(s[0].shape[0], cond, rng)
    return transform(s, T, Ti)


@pytest.mark.parametrize("seed", [4, 45])
def test_refined_certificate_passes_the_plain_check_and_is_verified(seed):
    sys_ = _moved_structure(seed)
    A, B, C, D = sys_
    off = certify_spr(sys_, given_refine_max_states=0)
    assert off.verdict.value == "certified" and off.verify()
    rec0 = off.evidence["given_refinement"]
    assert rec0["plain_before"] is None and rec0["attempted"] is False       # not even the plain check ran
    assert "given_refine_max_states = 0" in rec0["not_attempted"]
    assert plain_kyp_check(*sys_, off.P).ok is not True          # the first P: below the plain check's resolution

    c = certify_spr(sys_)
    rec = c.evidence["given_refinement"]
    assert c.verdict.value == "certified" and rec["attempted"] and rec["accepted"]
    assert rec["plain_lmax_after"] < 0 < rec["plain_lmax_before"]
    chk = plain_kyp_check(*sys_, c.P)                            # the test suite's check, with its bounds
    assert chk.ok is True, chk
    assert c.verify()
    # the refined P is the refined P_working mapped by T, and P B = C' holds
    Ti = np.linalg.inv(c.T)
    Pg = Ti.T @ c.P_working @ Ti
    assert np.linalg.norm(Pg - c.P) <= 1e-6 * np.linalg.norm(c.P)
    assert np.linalg.norm(c.P @ B - C.T) <= 1e-8 * (np.linalg.norm(c.P) * np.linalg.norm(B) + np.linalg.norm(C))
    # the margin in the given coordinates, in units of the check's rounding, grew several times
    assert rec["rounding_units_after"] > 3.0 * rec["rounding_units_before"]


def test_refined_certificate_in_exact_arithmetic():
    pytest.importorskip("flint")
    sys_ = _moved_structure(4)
    A, B, C, D = sys_
    c = certify_spr(sys_)
    assert c.evidence["given_refinement"]["accepted"]
    assert exact_lyapunov_lmax(A, 0.5 * (c.P + c.P.T)) < 0
    # m = 2 and the rounded C B is not exactly symmetric: no float P satisfies P B = C' exactly, for the
    # first certificate as for the refined one (a property of the data, which the rigorous check reports)
    from lmispr.certify.checks.rigorous import rigorous_kyp_check

    assert rigorous_kyp_check(*sys_, c.P).reason == "cb_not_exactly_symmetric"


def test_plain_pass_means_no_refinement():
    rng = np.random.default_rng(3)
    base = kyp_system(12, 2, rng)
    T, Ti = dense_similarity(12, 1e2, rng)
    c = certify_spr(transform(base, T, Ti))
    rec = c.evidence["given_refinement"]
    assert c.verdict.value == "certified"
    assert rec["plain_before"] is True and rec["attempted"] is False and rec["accepted"] is False
    assert plain_kyp_margin(*transform(base, T, Ti), c.P).passes


def test_a_wrong_refinement_is_never_accepted(monkeypatch):
    """If the SDP returned a P that is not a certificate, the first (checked) certificate is kept."""
    sys_ = _moved_structure(4)
    first = certify_spr(sys_, given_refine_max_states=0)

    def tampered(work, T, P_w0, zero_D, seconds, solvers=("CLARABEL",), floor=0.0):
        bad = np.array(P_w0, dtype=float)
        bad[0, 0] *= -1.0                                         # indefinite
        return bad, {"status": "optimal", "t": 1.0}

    monkeypatch.setattr(given_mod, "_margin_sdp", tampered)
    c = certify_spr(sys_)
    rec = c.evidence["given_refinement"]
    assert rec["attempted"] and not rec["accepted"] and "rejected" in rec
    assert np.array_equal(c.P, first.P) and c.verify()


def test_solver_failure_keeps_the_first_certificate(monkeypatch):
    sys_ = _moved_structure(45)
    monkeypatch.setattr(given_mod, "_margin_sdp", lambda *a, **k: (None, {"status": "solver error: test"}))
    c = certify_spr(sys_)
    rec = c.evidence["given_refinement"]
    assert c.verdict.value == "certified" and c.verify()
    assert rec["attempted"] and not rec["accepted"] and rec["last_try"]["solver"]["status"] == "solver error: test"


def test_refinement_skipped_above_the_state_limit_and_for_pr():
    sys_ = _moved_structure(4)
    c = certify_spr(sys_, given_refine_max_states=5)
    assert "> given_refine_max_states = 5" in c.evidence["given_refinement"]["not_attempted"]
    from lmispr.certify import certify_pr

    p = certify_pr(sys_)
    rec = p.evidence.get("given_refinement", {})
    assert not rec.get("accepted", False)
    with pytest.raises((TypeError, ValueError), match="given_refine_max_states"):
        certify_spr(sys_, given_refine_max_states=float("nan"))


def test_plain_margin_rejects_tampered_and_nonfinite():
    A, B, C, D = [[-1.0]], [[1.0]], [[2.0]], [[0.0]]
    assert plain_kyp_margin(A, B, C, D, [[2.0]]).passes
    assert not plain_kyp_margin(A, B, C, D, [[-2.0]]).passes
    assert not plain_kyp_margin(A, B, C, D, [[np.nan]]).passes
    assert plain_kyp_margin(A, B, C, [[1.0]], [[2.0]]).passes      # D = 1: the full KYP block
    assert not plain_kyp_margin(A, B, C, [[0.1]], [[1.0]]).passes  # [[-2, -1], [-1, -0.2]] is indefinite


def test_refinement_never_loses_certificate_transfers(monkeypatch):
    sys_ = _moved_structure(4)
    first = certify_spr(sys_, given_refine_max_states=0)
    assert first.evidence["certificate_transfers"] is True
    real = given_mod.check_certificate

    def no_transfer(*a, **k):
        ok, margins, info = real(*a, **k)
        return ok, margins, {**info, "certificate_transfers": False}

    monkeypatch.setattr(given_mod, "check_certificate", no_transfer)
    c = certify_spr(sys_)
    rec = c.evidence["given_refinement"]
    assert not rec["accepted"] and "certificate_transfers" in rec["rejected"]
    assert np.array_equal(c.P, first.P) and c.evidence["certificate_transfers"] is True


def test_refinement_with_feedthrough_in_coordinates_of_condition_1e6():
    """``D + D' > 0`` (m = 2): the full KYP block in the given metric, coordinates of condition 6.4e5."""
    rng = np.random.default_rng(1041)
    n, m, cond = int(rng.integers(8, 21)), int(rng.integers(1, 3)), float(10 ** rng.uniform(5, 7))
    sys_ = transform(kyp_system(n, m, rng, feedthrough=True), *dense_similarity(n, cond, rng))
    A, B, C, D = sys_
    assert m == 2 and np.all(np.linalg.eigvalsh(D + D.T) > 0)
    off = certify_spr(sys_, given_refine_max_states=0)
    assert off.verdict.value == "certified" and not robust_plain_pass(*sys_, off.P).passes
    c = certify_spr(sys_)
    rec = c.evidence["given_refinement"]
    assert rec["accepted"] and c.verify()
    assert rec["plain_fraction_after"] >= 0.875                # passes in most summation orders, not by chance
    chk = plain_kyp_check(*sys_, c.P)
    assert chk.ok is True, chk


def _exact_rounding_units(A, B, C, D, P):
    """``rounding_units`` of the stored ``P`` from ``P A + A' P`` formed in 256-bit ball arithmetic (D = 0)."""
    L = exact_lyapunov_matrix(A, P)
    F = np.abs(P) @ np.abs(A)
    s = 1.0 / np.sqrt((F + F.T).sum(axis=1))
    return -np.linalg.eigvalsh(s[:, None] * L * s[None, :])[-1] / (np.finfo(float).eps / 2)


@pytest.mark.parametrize("seed", [7, 13, 45])
def test_rounding_units_agree_with_256_bit_arithmetic(seed):
    """The working-coordinate formula of ``rounding_units`` against the margin formed exactly from the stored floats."""
    pytest.importorskip("flint")
    from lmispr.certify.checks.plain import rounding_units
    from lmispr.systems import as_statespace_data

    sys_ = _moved_structure(seed)
    c = certify_spr(sys_, given_refine_max_states=0)
    rho = rounding_units(as_statespace_data(sys_), c.P, c.working, c.T, c.P_working)
    exact = _exact_rounding_units(*(np.asarray(x, float) for x in sys_), 0.5 * (c.P + c.P.T))
    assert rho is not None and 0 < rho < 1.0                    # below the resolution of a plain check
    assert abs(rho - exact) <= 0.05 * abs(exact), (rho, exact)


def test_rounding_units_of_a_well_scaled_certificate_and_of_a_wrong_one():
    from lmispr.certify.checks.plain import rounding_units
    from lmispr.systems import as_statespace_data

    g = as_statespace_data(([[-1.0, 0.0], [0.0, -3.0]], [[1.0], [1.0]], [[2.0, 1.0]], [[0.5]]))
    P = np.diag([2.0, 1.0])
    rho = rounding_units(g, P, g, np.eye(2), P)                 # D + D' > 0: the full KYP block
    M = np.block([[P @ g.A + g.A.T @ P, P @ g.B - g.C.T], [(P @ g.B - g.C.T).T, -(g.D + g.D.T)]])
    N = np.block([[2 * np.abs(P) @ np.abs(g.A), np.abs(P) @ np.abs(g.B) + np.abs(g.C.T)],
                  [(np.abs(P) @ np.abs(g.B) + np.abs(g.C.T)).T, 2 * np.abs(g.D)]])
    s = 1 / np.sqrt(N.sum(axis=1))
    expect = -np.linalg.eigvalsh(s[:, None] * M * s[None, :])[-1] / (np.finfo(float).eps / 2)
    assert rho == pytest.approx(expect, rel=1e-10) and rho > 1e14
    assert rounding_units(g, -P, g, np.eye(2), -P) is None       # not a certificate: no margin to measure
    assert rounding_units(g, P * np.nan, g, np.eye(2), P) is None


def test_refinement_above_30_states_is_solved_by_scs():
    """A 103-state structure (50 modes, 3 channels) in coordinates of condition 100: Clarabel is not used."""
    rng = np.random.default_rng(150)
    s = structure_modal(50, 3, rng)
    T, Ti = dense_similarity(s[0].shape[0], 1e2, rng)
    sys_ = transform(s, T, Ti)
    off = certify_spr(sys_, given_refine_max_states=0)
    assert off.verdict.value == "certified" and plain_kyp_check(*sys_, off.P).ok is not True
    c = certify_spr(sys_)
    rec = c.evidence["given_refinement"]
    assert rec["accepted"] and rec["solver"]["solver"] == "SCS"
    assert rec["plain_fraction_after"] >= 0.875
    assert rec["rounding_units_after"] > 10 * rec["rounding_units_before"]
    assert plain_kyp_check(*sys_, c.P).ok is True and c.verify()
    assert rec["seconds"] < given_mod.GIVEN_REFINE_SECONDS + 1.0


def test_a_lost_transfer_is_retried_with_a_working_margin_floor():
    """Seed 40 of the benchmark's draw: the unconstrained SDP loses ``certificate_transfers``, so the SDP is
    solved again with a floor on the working margin (on OpenBLAS's default, Sandybridge and Nehalem kernels
    alike); the transfer is never lost, and a floored result is kept only if it passes the plain check in most
    summation orders."""
    sys_ = _moved_structure(40)
    first = certify_spr(sys_, given_refine_max_states=0)
    assert first.evidence["certificate_transfers"] is True
    c = certify_spr(sys_)
    rec = c.evidence["given_refinement"]
    tries = rec["tries"]
    assert len(tries) >= 2 and tries[0]["floor"] == 0.0 and "certificate_transfers" in tries[0]["rejected"]
    assert all(t["floor"] > 0 for t in tries[1:])
    assert c.evidence["certificate_transfers"] is True and c.verify()
    if rec["accepted"]:
        assert tries[-1]["accepted"] and rec["plain_fraction_after"] >= 0.875
        assert c.evidence["transfer_margin"] > c.evidence["transfer_perturbation"]
    else:
        assert np.array_equal(c.P, first.P)


def test_a_certificate_that_does_not_transfer_gains_it_from_the_working_margin():
    """A 42-state structure in coordinates of condition 1e3 (corpus): the first certificate's working margin
    is below the similarity's perturbation; the working-margin SDP (SCS) raises it above (the plain check stays
    below its resolution there: the margin in the given coordinates is 5e-3 rounding units at best)."""
    from tests.invariance_corpus import corpus

    case = next(c for c in corpus("full") if c.name == "struct-modal-N20-m2-c1e+03-1")
    off = certify_spr(case.sys, given_refine_max_states=0)
    assert off.verdict.value == "certified" and off.evidence["certificate_transfers"] is False
    c = certify_spr(case.sys)
    rec = c.evidence["given_refinement"]
    assert rec["accepted"] and rec["tries"][0]["goal"] == "certificate_transfers" and rec["tries"][0]["accepted"]
    assert c.evidence["certificate_transfers"] is True
    assert c.evidence["transfer_margin"] > c.evidence["transfer_perturbation"]
    assert c.verify()
    assert plain_kyp_check(*case.sys, c.P).ok is not False
    assert rec["rounding_units_after"] > rec["rounding_units_before"]


def test_a_wrong_transfer_step_is_never_accepted(monkeypatch):
    """The transfer step does not need the plain check: the independent check alone must reject a wrong P."""
    from tests.invariance_corpus import corpus

    case = next(c for c in corpus("full") if c.name == "struct-modal-N20-m2-c1e+03-1")
    first = certify_spr(case.sys, given_refine_max_states=0)

    def tampered(work, metric, P_w0, zero_D, seconds, solvers=("CLARABEL",), floor=0.0):
        bad = np.array(P_w0, dtype=float)
        bad[0, 0] *= -1.0                                         # indefinite
        return bad, {"status": "optimal", "t": 1.0, "solver": "test"}

    monkeypatch.setattr(given_mod, "_margin_sdp", tampered)
    c = certify_spr(case.sys)
    rec = c.evidence["given_refinement"]
    assert rec["tries"][0]["goal"] == "certificate_transfers"
    assert "independent check" in rec["tries"][0]["rejected"] and not rec["accepted"]
    assert np.array_equal(c.P, first.P) and c.verify() and c.evidence["certificate_transfers"] is False


@pytest.mark.parametrize("name", ["struct-modal-N10-m1-c1e+03-1", "stiff-m1-1"])
def test_certificate_transfers_by_the_norm_of_the_product(name):
    """The product of the norms ``||P_w|| ||T^-1|| ||R_A||`` does not decide the transfer on these corpus cases;
    the norm of the product does, and it covers the perturbation formed from the residuals computed exactly
    (256-bit ball arithmetic on the stored floats)."""
    flint = pytest.importorskip("flint")
    from tests.invariance_corpus import corpus

    case = next(c for c in corpus("full") if c.name == name)
    A, B, C, D = (np.asarray(x, float) for x in case.sys)
    c = certify_spr(case.sys, given_refine_max_states=0)
    e = c.evidence
    w, T, Pw = c.working, c.T, c.P_working
    Ti = np.linalg.inv(T)
    from lmispr.certify.numerics.decisions import norm_bound

    nP, nTi = norm_bound(Pw), norm_bound(Ti)                    # the first bound of checks.kyp._transfer
    cheap = 2 * nP * nTi * np.linalg.norm(A @ T - T @ w.A) + 2 * (nP * nTi * np.linalg.norm(T @ w.B - B)
                                                                   + np.linalg.norm(C @ T - w.C))
    assert cheap > e["transfer_margin"] > e["transfer_perturbation"] and e["certificate_transfers"] is True

    def exact(X, Y, U, V):
        old = flint.ctx.prec
        flint.ctx.prec = 256
        try:
            M = [flint.arb_mat([[flint.arb(float(x)) for x in row] for row in np.atleast_2d(Q)]) for Q in (X, Y, U, V)]
            R = M[0] * M[1] - M[2] * M[3]
            return np.array([[float(R[i, j].mid()) for j in range(R.ncols())] for i in range(R.nrows())])
        finally:
            flint.ctx.prec = old

    n = A.shape[0]
    G = Pw @ Ti
    move = (2 * np.linalg.norm(G @ exact(A, T, T, w.A), 2)
            + 2 * (np.linalg.norm(G @ exact(T, w.B, np.eye(n), B), 2)
                   + np.linalg.norm(exact(C, T, np.eye(C.shape[0]), w.C), 2)))
    assert move <= e["transfer_perturbation"]
    assert c.verify()


def test_certificate_transfers_by_a_proof_on_the_given_floats():
    """Stiff 16-state systems (poles over 8 decades, rotated; seeds where the first-order transfer bound fails
    on this machine): ``cert.P`` is proved on the stored floats in ball arithmetic, so the certificate transfers
    (``transfer_basis`` "rigorous"). A second method agrees: ``P A + A' P`` formed in 256-bit arithmetic is
    negative definite and ``P B = C'`` holds to rounding. Whatever the BLAS kernel gives, a True is a proof."""
    pytest.importorskip("flint")
    from lmispr.certify.checks.rigorous import rigorous_kyp_check
    from tests.invariance_corpus import stiff_system

    gained = 0
    for seed in (2, 3, 7):
        sys_ = stiff_system(1, np.random.default_rng(seed))
        A, B, C, D = sys_
        c = certify_spr(sys_)
        off = certify_spr(sys_, rigorous_transfer_max_states=0)
        assert c.verdict.value == off.verdict.value == "certified" and c.verify()
        assert off.evidence.get("rigorous_transfer", {"attempted": False})["attempted"] is False
        e = c.evidence
        if off.evidence["certificate_transfers"]:                 # the first-order bound decided it here
            assert e["transfer_basis"] == "first_order" and "rigorous_transfer" not in e
            continue
        rt = e["rigorous_transfer"]
        assert rt["attempted"] and rt["proved"] is rigorous_kyp_check(A, B, C, D, c.P).proved
        assert e["certificate_transfers"] is (rt["proved"] is True)
        if rt["proved"]:
            gained += 1
            assert e["transfer_basis"] == "rigorous"
            assert exact_lyapunov_lmax(A, c.P) < 0
            assert np.linalg.norm(c.P @ B - C.T) <= 1e-8 * (np.linalg.norm(c.P) * np.linalg.norm(B) + np.linalg.norm(C))
            assert np.linalg.eigvalsh(c.P)[0] > 0
    assert gained >= 1


def test_rigorous_transfer_never_proves_a_wrong_certificate_and_is_skipped_when_asked(monkeypatch):
    """The fallback is decided by the ball-arithmetic check of ``P`` itself: with a tampered ``P`` it is not a
    proof. It is off above ``rigorous_transfer_max_states`` and without python-flint, and says why."""
    pytest.importorskip("flint")
    from lmispr.certify import api
    from lmispr.certify.continuous.routes import Outcome
    from lmispr.certify.numerics.verdict import Verdict
    from lmispr.systems import as_statespace_data
    from tests.invariance_corpus import stiff_system

    sys_ = stiff_system(1, np.random.default_rng(2))
    c = certify_spr(sys_)
    data = as_statespace_data(sys_)
    bad = np.array(c.P)
    bad[0, 0] -= 2.0 * np.linalg.eigvalsh(bad)[0] + 1e-3 * abs(bad[0, 0])   # no longer P B = C', nor negative
    for P in (bad, -c.P):
        out = Outcome(Verdict.CERTIFIED, P=P, working=c.working, T=c.T, P_working=c.P_working,
                      evidence={"certificate_transfers": False})
        api._rigorous_transfer(data, out, True, {"rigorous_transfer_max_states": 150})
        assert out.evidence["certificate_transfers"] is False and out.evidence["rigorous_transfer"]["proved"] is False
    out = Outcome(Verdict.CERTIFIED, P=c.P, working=c.working, T=c.T, P_working=c.P_working,
                  evidence={"certificate_transfers": False})
    api._rigorous_transfer(data, out, True, {"rigorous_transfer_max_states": 10})
    assert out.evidence["rigorous_transfer"] == {"attempted": False,
                                                 "why": "n = 16 > rigorous_transfer_max_states = 10"}
    from lmispr.certify.checks import rigorous

    def no_flint():
        raise ImportError("no flint")

    monkeypatch.setattr(rigorous, "require_flint", no_flint)
    api._rigorous_transfer(data, out, True, {"rigorous_transfer_max_states": 150})
    assert "python-flint" in out.evidence["rigorous_transfer"]["why"] and out.evidence["certificate_transfers"] is False
