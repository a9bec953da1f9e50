"""The energy certificate of structures in physical and momentum coordinates (``lmispr.certify.continuous.energy``).

A beam with a discrete dashpot (non-proportional damping) in physical coordinates ``x = [q; q']`` was
INCONCLUSIVE for ``certify_pr`` (the modal terms are not PR one by one, and the reduced Riccati problem has the
damping, 3e-7, as its margin); its stored energy ``blkdiag(K, M)`` is the certificate. The tests compare the
recovered ``P`` with the FE model's own ``K`` and ``M`` (never seen by the certifier)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from lmispr.certify import certify_pr, certify_spr
from lmispr.certify.continuous.energy import momentum_form, physical_energy_certificate, physical_form
from lmispr.systems import as_statespace_data
from tests.structures import beam_matrices


def _beam(n_elements, *, dashpot=0.027, zeta=3e-7, inputs=1, coords="physical", out_dofs=None):
    M, K = beam_matrices(n_elements)
    w2, Phi = sla.eigh(K, M)
    c = 7.0 / np.sqrt(w2[0])
    K = K * c * c
    w = np.sqrt(w2) * c
    MPhi = M @ Phi
    Cd = MPhi @ np.diag(2.0 * zeta * w) @ MPhi.T
    nd = M.shape[0]
    Cd[nd // 2, nd // 2] += dashpot                            # a discrete dashpot mid-span
    F = np.zeros((nd, inputs))
    for j, dof in enumerate((nd - 2, nd // 2, nd - 1)[:inputs]):
        F[dof, j] = 1.0
    Fo = F if out_dofs is None else np.eye(nd)[:, out_dofs]
    Mi = np.linalg.inv(M)
    Z = np.zeros((nd, nd))
    if coords == "physical":
        A = np.block([[Z, np.eye(nd)], [-Mi @ K, -Mi @ Cd]])
        B = np.vstack([np.zeros((nd, inputs)), Mi @ F])
        C = np.hstack([np.zeros((inputs, nd)), Fo.T])
        P_true = sla.block_diag(K, M)
    else:                                                      # x = [q; p], p = M q'
        Mis = 0.5 * (Mi + Mi.T)
        A = np.block([[Z, Mis], [-K, -Cd @ Mis]])
        B = np.vstack([np.zeros((nd, inputs)), F])
        C = np.hstack([np.zeros((inputs, nd)), Fo.T @ Mis])
        P_true = sla.block_diag(K, Mis)
    return (A, B, C, np.zeros((inputs, inputs))), P_true


@pytest.mark.parametrize("n_elements, inputs, coords", [(37, 1, "physical"), (50, 2, "physical"),
                                                         (100, 3, "physical"), (60, 2, "momentum")])
def test_the_stored_energy_certifies_pr(n_elements, inputs, coords):
    sys_, P_true = _beam(n_elements, inputs=inputs, coords=coords)
    c = certify_pr(sys_)
    assert c.verdict.value == "certified" and c.solver["name"] == "energy" and c.verify()
    assert c.seconds < 2.0
    s = np.abs(P_true).max(axis=1)                             # compare scale-free: each row at its own scale
    assert np.max(np.abs(c.P - P_true) / np.sqrt(np.outer(s, s))) < 1e-6
    spr = certify_spr(sys_)                                    # G(0) = 0 (velocity output): not SPR
    assert spr.verdict.value == "refuted" and spr.verify()


def test_the_forms_are_recognised_exactly_and_a_wrong_model_is_not_certified():
    sys_, _ = _beam(20)
    d = as_statespace_data(sys_)
    assert physical_form(d) is not None and momentum_form(d) is None
    A, B, C, D = sys_
    nd = A.shape[0] // 2
    moved = as_statespace_data((A, B, C + 1e-3 * np.hstack([np.ones((1, nd)), np.zeros((1, nd))]), D))
    assert physical_form(moved) is None                        # a position term in the output: not this form
    # velocity measured at another DOF than the force (non-collocated): not PR, never certified by energy
    nc, _ = _beam(20, out_dofs=[nd // 2 - 4])
    assert physical_energy_certificate(as_statespace_data(nc), {"rtol": 0.0, "eq_rtol": 0.0, "pr_rtol": 1e-7,
                                                                "feedthrough_tol": 1e-12}) is None
    c = certify_pr(nc)
    assert c.verdict.value != "certified"
    # D + D' > 0 keeps the KYP matrix block diagonal: still certified; D + D' < 0 is left to the other routes
    from lmispr.certify import DEFAULT_TOLERANCES

    pos = physical_energy_certificate(as_statespace_data((A, B, C, np.array([[0.1]]))), DEFAULT_TOLERANCES)
    assert pos is not None and pos.evidence["null_dim"] == 0
    assert physical_energy_certificate(as_statespace_data((A, B, C, np.array([[-0.1]]))), {}) is None
    neg = certify_pr((A, B, C, np.array([[-0.1]])))
    assert neg.verdict.value == "refuted" and neg.verify()
