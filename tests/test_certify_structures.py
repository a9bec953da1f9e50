"""Issue 22: large lightly damped collocated structures, near-defective interconnections, hidden modes.

* FE cantilever beams (:func:`tests.structures.fe_beam`, damping ratio
  ``1e-7``, frequencies over 3.8 to 5.2 decades, ``D = 0``, modal and physical
  coordinates): PR CERTIFIED by the invariant-subspace (modal-terms)
  certificate without the LMI, SPR REFUTED by the zero at DC
  (``zero_not_in_open_lhp``), both re-checked independently.
* Series connections of the passive ``rac_P1``, ``rac_P2`` with a double pole
  (modal basis of condition ``~1e8``): the clear violation is REFUTED, with a
  witness frequency where ``Re G(j w) < 0`` by the transfer function's own
  polynomials; passive interconnections (parallel, feedback) are CERTIFIED.
* A hidden mode is named and the minimal realization's verdict reported.
"""

from __future__ import annotations

import numpy as np
import pytest

from lmispr.certify import certify_pr, certify_spr
from tests.structures import ISSUE_SERIES_DEN, ISSUE_SERIES_NUM, fe_beam, seeded_chain, series_of_passive
from tests.test_real_systems import plain_kyp_check


def _beam_case(n, coords):
    A, B, C, D, w = fe_beam(n, coords=coords, zeta=1e-7)
    sys = (A, B, C, D)
    assert w[-1] / w[0] > 10 ** 3.5                # more than three decades of resonances
    pr = certify_pr(sys)
    assert pr.verdict.value == "certified", (pr.reason, pr.evidence)
    if coords == "modal":
        assert pr.solver["name"] == "invariant" and "modal terms" in pr.evidence["riccati"]
    else:                                          # x = [q; q']: the stored energy blkdiag(K, M), tried first
        assert pr.solver["name"] == "energy"
    assert pr.verify() and plain_kyp_check(sys, pr.P, False, False)
    spr = certify_spr(sys)
    # the zero at DC; in physical coordinates (||A|| ~ 1e9) the slow mode's damping 1e-7 can lie below its
    # eigenvalue's error bound (~1e-6 at n = 160, 240), a stability refutation at tolerance level
    reasons = ("zero_not_in_open_lhp",) + (("not_hurwitz",) if coords == "physical" else ())
    assert spr.verdict.value == "refuted" and spr.reason in reasons and spr.verify(), spr.evidence
    if spr.reason == "not_hurwitz":
        assert -spr.evidence["eigenvalue_real"] < spr.evidence["eigenvalue_error_bound"]
    # independent: G(0) = -C A^-1 B is zero to rounding (velocity output), so Re G(j0) = 0 is not > 0
    g0 = float((-(C @ np.linalg.solve(A, B)) + D)[0, 0])
    assert abs(g0) <= 1e-8 * float((np.abs(C) @ np.abs(np.linalg.solve(A, B)))[0, 0])


@pytest.mark.parametrize("n", [80, 160])
@pytest.mark.parametrize("coords", ["modal", "physical"])
def test_fe_beam_pr_certified_spr_refuted(n, coords):
    _beam_case(n, coords)


@pytest.mark.slow
@pytest.mark.parametrize("n", [240, 400])
@pytest.mark.parametrize("coords", ["modal", "physical"])
def test_fe_beam_large(n, coords):
    _beam_case(n, coords)


@pytest.mark.parametrize("coords", ["modal", "physical"])
@pytest.mark.parametrize("zeta, d", [(1e-7, 1.0), (1e-7, 0.01), (1e-4, 1e-6)])
def test_fe_beam_with_feedthrough_is_spr_certified(coords, zeta, d):
    """G = d + (the collocated beam): SPR (Hurwitz, Re G(j w) >= d > 0), certified by the weighted Riccati step.

    With the uniform Lyapunov weight the certificate's margin was below the check's rounding floor in the stiff
    directions, and the LMI fallback ended inaccurate after 20 to 48 s (damping 1e-7 at 80 states).
    """
    A, B, C, D, w = fe_beam(80, coords=coords, zeta=zeta)
    sys = (A, B, C, np.array([[d]]))
    c = certify_spr(sys)
    assert c.verdict.value == "certified" and c.solver["name"] == "riccati", (c.reason, c.evidence)
    assert c.verify()
    assert c.evidence["riccati_weighting"] != "identity" and c.evidence["riccati_decision_ratio"] >= 1.0
    # the second method: Re G(j w) - d >= 0 at and between the resonances, by complex solves on the data
    # (the Hermitian part of the beam alone is the dissipation, >= 0), and the modal damping is positive
    ws = np.unique(np.concatenate([w, np.sqrt(w[:-1] * w[1:]), [0.1 * w[0], 10.0 * w[-1]]]))
    n = A.shape[0]
    re = [float((C @ np.linalg.solve(1j * x * np.eye(n) - A, B)).real[0, 0]) for x in ws]
    assert min(re) >= -1e-9 * max(abs(r) for r in re)
    if coords == "modal":
        assert np.max(np.linalg.eigvals(A).real) < 0


def test_fe_beam_with_feedthrough_below_the_floor_is_proved_in_ball_arithmetic():
    """160 states, damping 1e-7, d = 1: the best Riccati certificate's margin is 0.76 of the check's decision
    floor (10 x the a-priori rounding bound); the ball-arithmetic check proves it instead (python-flint)."""
    pytest.importorskip("flint")
    from lmispr.certify.checks.kyp import check_kyp_certificate

    A, B, C, _, w = fe_beam(160, coords="modal", zeta=1e-7)
    sys = (A, B, C, np.array([[1.0]]))
    c = certify_spr(sys)
    assert c.verdict.value == "certified" and c.margins.get("rigorous") is True, (c.reason, c.evidence)
    assert c.verify()
    # without the ball-arithmetic fallback the same P fails only by the rounding floor
    plain = check_kyp_certificate(A, B, C, np.array([[1.0]]), c.P, rigorous_max_states=0)
    assert not plain.ok and all("floor" in f for f in plain.failures)
    # and a P made indefinite (one diagonal entry negated) is rejected, by the ball-arithmetic check as well
    bad = c.P.copy()
    bad[0, 0] = -abs(bad[0, 0])
    assert not check_kyp_certificate(A, B, C, np.array([[1.0]]), bad).ok


def test_fe_beam_with_a_flipped_sensor_is_refuted():
    """Not only certificates: a non-collocated sign on one mode of the modal beam is not PR."""
    A, B, C, D, _ = fe_beam(80, coords="modal", zeta=1e-3)
    C = C.copy()
    C[0, 1] = -C[0, 1]                              # mode 1 (at omega = 1) measured with the wrong sign
    c = certify_pr((A, B, C, D))
    assert c.verdict.value == "refuted" and c.verify(), (c.reason, c.evidence)


def _re_g(num, den, w):
    s = 1j * w
    return (np.polyval(num, s) / np.polyval(den, s)).real


def test_issue_series_connection_is_refuted():
    """G = P2 * P1 of the issue (double pole at -1, modal condition ~1e8): REFUTED, not INCONCLUSIVE."""
    G = series_of_passive("series")
    for f in (certify_spr, certify_pr):
        c = f(G)
        assert c.verdict.value == "refuted", (c.reason, c.evidence)
        assert c.reason.startswith("hermitian_part") and c.verify()
        w = c.evidence["omega"]
        assert _re_g(ISSUE_SERIES_NUM, ISSUE_SERIES_DEN, w) < -0.05        # plainly negative there
    assert _re_g(ISSUE_SERIES_NUM, ISSUE_SERIES_DEN, 1.01) < -1.0            # the issue's number


@pytest.mark.parametrize("kind,label", [("series21", "not_pr"), ("series11", "not_pr"),
                                        ("parallel", "spr"), ("feedback", "spr")])
def test_interconnections_with_repeated_poles(kind, label):
    import control

    G = series_of_passive(kind)
    num, den = (np.asarray(x, dtype=float).ravel() for x in control.tfdata(control.ss2tf(G)))
    ws = np.logspace(-3, 3, 4001)
    re = _re_g(num, den, ws)
    if label == "spr":
        assert re.min() > 0                                   # independent evidence for the label
        for f in (certify_spr, certify_pr):
            c = f(G)
            assert c.verdict.value == "certified" and c.verify()
            assert plain_kyp_check((G.A, G.B, G.C, G.D), c.P, c.strict, False)
    else:
        assert re.min() < 0
        for f in (certify_spr, certify_pr):
            c = f(G)
            assert c.verdict.value == "refuted" and c.verify(), (c.reason, c.evidence)
            assert _re_g(num, den, c.evidence["omega"]) < 0


def test_hidden_mode_named_and_minimal_verdict():
    """An unobservable rigid mode at 0 next to an SPR transfer function (the double-mass motor velocity)."""
    A = np.array([[0.0, 1.0, 0.0, 0.0], [-100.0, -2.0, 100.0, 1.0], [0.0, 0.0, 0.0, 1.0], [100.0, 1.0, -100.0, -2.0]])
    B = np.array([[0.0], [1.0], [0.0], [0.0]])
    C = np.array([[0.0, 1.0, 0.0, 0.0]])
    sys = (A, B, C, np.zeros((1, 1)))
    # independent: the eigenvalue 0 with the eigenvector of equal positions is unobservable, and controllable
    x0 = np.array([1.0, 0.0, 1.0, 0.0])
    assert np.allclose(A @ x0, 0) and abs(C @ x0) < 1e-15
    c = certify_spr(sys)
    assert c.verdict.value == "refuted" and c.reason == "not_hurwitz" and c.evidence["hidden"] == "unobservable"
    assert "unobservable" in c.evidence["hidden_mode"] and c.evidence["minimal_verdict"] == "certified"
    assert abs(c.evidence["hidden_eigenvalue"]) < 1e-10 and c.evidence["minimal_nstates"] == 3
    p = certify_pr(sys)                  # no storage function x'Px with P > 0 for this realization
    assert p.verdict.value == "refuted" and p.reason == "hidden_marginal_mode" and p.verify()
    assert p.evidence["minimal_verdict"] == "certified"
    m = certify_spr(sys, minimal=True)
    assert m.verdict.value == "certified" and m.verify() and m.system.nstates == 3
    assert plain_kyp_check((m.system.A, m.system.B, m.system.C, m.system.D), m.P, True, False)
    # the minimal realization has the same transfer function
    for w in (0.0, 1.0, 14.0, 100.0):
        g = (C @ np.linalg.solve(1j * w * np.eye(4) - A + 1e-300, B))[0, 0] if w else None
        if g is not None:
            s = m.system
            gm = (s.C @ np.linalg.solve(1j * w * np.eye(3) - s.A, s.B) + s.D)[0, 0]
            assert abs(g - gm) <= 1e-9 * abs(g)
    with pytest.raises(TypeError, match="minimal"):
        certify_spr(sys, minimal="yes")


@pytest.mark.parametrize("seed", [9, 12, 13, 15, 17, 30, 34, 43, 55, 79])
def test_chains_with_a_zero_or_a_pole_at_dc_are_not_refuted_as_transfer_functions(seed):
    """G = s F' (M s^2 + C s + K)^-1 F is PR. Its Hermitian part vanishes at w = 0 (grounded: a zero at DC) or
    G has a pole there (free: a rigid-body mode, whose minimal realization has the pole at +-1e-10 in floats).
    With minimal=True these were REFUTED (hermitian_part_negative) by the rounding near w = 0: -1.1e-13 at
    w = 4.5e-9, or -7.5 at w = 4e-6 next to the rigid pole at +4.2e-10."""
    info, phys, sys = seeded_chain(seed)
    ground = info["ground"]
    c = certify_pr(sys, minimal=True)
    assert c.verdict.value != "refuted", (c.reason, c.evidence)
    if c.verdict.value == "certified":
        assert c.verify()
    if ground:
        assert certify_pr(sys).verdict.value == "certified"
    else:
        # the realization is not PR: the rigid-body position is unobservable (a Jordan block at 0), so no P > 0
        # exists; a modal working realization used to carry a P_w > 0 whose image T^-T P_w T^-1 is singular
        assert certify_pr(sys).verdict.value != "certified"
    for phys_or_dense in (phys, sys):
        if not ground:
            assert certify_pr(phys_or_dense).verdict.value != "certified"
    # the second method: Re G(j w) >= 0 on the physical model (exact structure) over the frequencies
    A, B, C, D = phys
    n = A.shape[0]
    for w in np.logspace(-3, 1.5, 60):
        g = C @ np.linalg.solve(1j * w * np.eye(n) - A, B)
        assert np.linalg.eigvalsh(g + g.conj().T)[0] >= -1e-9 * max(1.0, np.abs(g).max())
