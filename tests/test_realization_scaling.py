"""Rank decisions on badly scaled models: the minimal realization and the PBH test of a structure in physical
coordinates (spectrum over 4 to 5 decades, input in other units) keep its modes.

Before the balancing in ``minimal_realization`` every FE beam in physical coordinates was reduced to one state
(the Krylov ranks were decided against ``||A||`` of the raw data, ``omega_max^2``), and the PBH test called the
slowest mode of a 400-state beam uncontrollable and unobservable (its ``lambda I - A`` has several singular
values at the level of the threshold)."""

from __future__ import annotations

import numpy as np
import pytest

from lmispr.certify import certify_pr, certify_spr
from lmispr.certify.numerics.realization import hidden_mode_test, minimal_realization, scale_realization
from lmispr.systems import as_statespace_data
from tests.structures import fe_beam


def _G(A, B, C, D, w):
    return C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D


@pytest.mark.parametrize("n_states, units", [(96, 1.0), (200, 1e5)])
def test_minimal_realization_of_a_physical_beam_keeps_its_modes(n_states, units):
    A, B, C, D, w = fe_beam(n_states, coords="physical", omega1=7.0, zeta=1e-7)
    Am, Bm, Cm, Dm, _ = fe_beam(n_states, coords="modal", omega1=7.0, zeta=1e-7)      # the same transfer function
    mini = minimal_realization((A, B * units, C, D))
    assert mini.nstates >= n_states - 2
    for k in (0, 3, 10):                       # between resonances, where the modal form is accurate
        wk = float(np.sqrt(w[k] * w[k + 1]))
        ref = units * _G(Am, Bm, Cm, Dm, wk)
        assert abs(_G(mini.A, mini.B, mini.C, mini.D, wk) - ref).max() <= 1e-6 * abs(ref).max()


def test_pbh_of_the_slowest_mode_and_of_a_truly_hidden_one():
    A, B, C, D, w = fe_beam(400, coords="physical", omega1=1.0, zeta=1e-7)
    gs, sc = scale_realization(as_statespace_data((A, B, C, D)))
    lam = np.linalg.eigvals(gs.A)
    slow = lam[np.argmin(np.abs(lam - 1j * w[0] / sc.c))]
    assert hidden_mode_test(gs.A, gs.B, gs.C, slow) == {"controllable": True, "observable": True}
    # a decoupled mode at -3 that the input does not reach (and the output sees) stays hidden
    n = A.shape[0]
    Ah = np.block([[A, np.zeros((n, 1))], [np.zeros((1, n)), -3.0 * np.ones((1, 1))]])
    Bh = np.vstack([B, [[0.0]]])
    Ch = np.hstack([C, [[1.0]]])
    hs, hsc = scale_realization(as_statespace_data((Ah, Bh, Ch, D)))
    assert hidden_mode_test(hs.A, hs.B, hs.C, -3.0 / hsc.c) == {"controllable": False, "observable": True}
    small = minimal_realization((np.diag([-1.0, -3.0]), [[1.0], [0.0]], [[1.0, 1.0]], [[0.0]]))
    assert small.nstates == 1 and float(small.A[0, 0]) == pytest.approx(-1.0)


def test_a_beam_with_feedthrough_is_not_said_to_have_a_hidden_mode():
    """SPR needs every mode resolvably stable; a 1e-7-damped slow mode next to ``omega_max = 4e4 omega_1`` in
    physical coordinates is not (the verdict follows the documented ``hurwitz_tol``). Whatever the verdict, the
    evidence must not call the mode hidden nor point to a one-state "minimal realization"."""
    A, B, C, D, w = fe_beam(200, coords="physical", omega1=7.0, zeta=1e-7)
    c = certify_spr((A, B, C, np.array([[0.05]])))
    assert c.verdict.value in ("refuted", "inconclusive", "certified") and c.verify() is not False
    assert not c.evidence.get("hidden") and "minimal_nstates" not in c.evidence


def test_the_auto_lmi_fallback_is_time_bounded(monkeypatch):
    """``method="auto"`` gives the LMI fallback at most ``auto_lmi_seconds`` per solver (and never more than
    ``time_limit``); ``method="lmi"`` keeps ``time_limit``."""
    from lmispr.certify.continuous import routes

    seen = []

    def fake_solve(*args, **kwargs):
        seen.append(kwargs["time_limit"])
        raise RuntimeError("stop here")

    monkeypatch.setattr(routes, "solve_kyp_lmi", fake_solve)
    from lmispr.certify import api

    # the exact route gives no certificate: the LMI is the fallback (it runs its own necessary conditions)
    monkeypatch.setattr(api, "exact_route", lambda data, strict, tols: (None, _NoAnalysis(), {}))
    sys_ = ([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    for kw, want in (({}, 20.0), ({"auto_lmi_seconds": 3.0}, 3.0), ({"time_limit": 2.0}, 2.0)):
        with pytest.raises(RuntimeError, match="stop here"):
            certify_spr(sys_, **kw)
        assert seen[-1] == want
    with pytest.raises(RuntimeError, match="stop here"):
        certify_spr(sys_, method="lmi")
    assert seen[-1] == 600.0


class _NoAnalysis:
    holds = False


def _noncollocated_beam(n_states, cond):
    """Tip force to tip *displacement* of the physical-coordinate beam (phase -180 degrees above the first
    resonance: plainly not PR), input in other units, optionally moved by a dense similarity."""
    from tests.invariance_corpus import dense_similarity, transform

    A, B, C, D, w = fe_beam(n_states, coords="physical", omega1=7.0, zeta=1e-4)
    nd = n_states // 2
    s = (A, B * 1e3, np.hstack([C[:, nd:], np.zeros((1, nd))]), D)
    if cond > 1:
        T, Ti = dense_similarity(n_states, cond, np.random.default_rng(5))
        s = transform(s, T, Ti)
    return s, w


def test_refined_response_against_an_exact_evaluation():
    """The residual-corrected ``G(jw)`` of a badly scaled model (``||A|| = 6e11``) is within its a-posteriori bound
    of ``G`` solved in 256-bit ball arithmetic, and that bound is far below the a-priori one."""
    flint = pytest.importorskip("flint")
    from lmispr.certify.numerics.frequency import bounded_response, refined_response

    (A, B, C, D), w = _noncollocated_beam(96, 13.0)
    wk = float(np.sqrt(w[2] * w[3]))
    ref = refined_response(A, B, C, D, 1j * wk)
    if ref is None:
        pytest.skip("numpy.longdouble has no extended precision here")
    G, _, E = ref
    _, _, E0 = bounded_response(A, B, C, D, 1j * wk)
    old = flint.ctx.prec
    flint.ctx.prec = 256
    try:
        n = A.shape[0]
        M = flint.acb_mat([[flint.acb(-float(A[i, j]), wk if i == j else 0.0) for j in range(n)] for i in range(n)])
        X = M.solve(flint.acb_mat([[flint.acb(float(b))] for b in B[:, 0]]))
        Ge = sum((flint.acb(float(C[0, j])) * X[j, 0] for j in range(n)), flint.acb(float(D[0, 0])))
        exact = complex(float(Ge.real.mid()), float(Ge.imag.mid()))
    finally:
        flint.ctx.prec = old
    assert abs(G[0, 0] - exact) <= E[0, 0]
    assert E[0, 0] < 1e-3 * E0[0, 0]


@pytest.mark.parametrize("n_states, cond", [(96, 13.0), (200, 1.0)])
def test_a_plain_violation_of_a_badly_scaled_beam_is_refuted(n_states, cond):
    """With the a-priori bound alone these were inconclusive (the LMI then ran) or took 22 s; the witness is
    decided in the given coordinates by the residual-corrected evaluation, and verified."""
    s, _ = _noncollocated_beam(n_states, cond)
    spr = certify_spr(s)                                      # C B = 0 already refutes SPR
    assert spr.verdict.value == "refuted" and spr.verify()
    c = certify_pr(s)
    assert c.verdict.value == "refuted" and c.reason == "hermitian_part_negative" and c.verify()
    A, B, C, D = s
    w = c.evidence["omega"]
    G = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
    assert G[0, 0].real < 0                                   # numpy agrees on the sign of the witness


def test_scs_is_not_started_when_its_setup_cannot_finish_in_time():
    """SCS's setup (cvxpy's compilation, its factorisation) ignores the time limit: at 131 dense states it took
    27 s. A solve whose setup estimate exceeds the limit is refused at once (``too_slow``); a sparse (modal)
    ``A`` of the same size is not refused."""
    import time

    from lmispr.certify.continuous.lmi import lmi_resource_estimate, solve_kyp_lmi

    rng = np.random.default_rng(3)
    n = 131
    A = -np.eye(n) + 0.1 * rng.standard_normal((n, n)) / np.sqrt(n)
    B = rng.standard_normal((n, 1))
    t = time.perf_counter()
    res = solve_kyp_lmi(A, B, B.T, None, solver="SCS", time_limit=5.0)
    assert res.status == "too_slow" and time.perf_counter() - t < 1.0
    a = res.attempts[0]
    assert a["status"] == "too_slow" and a["time_estimate"] > a["time_limit"] == 5.0
    assert lmi_resource_estimate(n, 0, "SCS", density=2.0 / n)["seconds"] < 5.0
