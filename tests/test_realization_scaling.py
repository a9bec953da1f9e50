"""Rank decisions on badly scaled models: the minimal realization and the PBH test of a structure in physical
coordinates (spectrum over 4 to 5 decades, input in other units) keep its modes.

Before the balancing in ``minimal_realization`` every FE beam in physical coordinates was reduced to one state
(the Krylov ranks were decided against ``||A||`` of the raw data, ``omega_max^2``), and the PBH test called the
slowest mode of a 400-state beam uncontrollable and unobservable (its ``lambda I - A`` has several singular
values at the level of the threshold)."""

from __future__ import annotations

import numpy as np
import pytest

from lmispr.certify import certify_spr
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
