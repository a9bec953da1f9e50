"""The stable Hamiltonian subspace from its eigenvalues (``lmispr.certify.continuous.subspace``).

Above :data:`EIGENVECTOR_MIN_STATES` a modal working realization gets the
basis of the Riccati certificate from the eigenvalues of ``H`` instead of the
ordered Schur form. Here the threshold is lowered to 0, so that the whole
default invariance corpus goes through the new construction; every verdict
must still match its label and every certificate must pass the independent
checks, and the bases must agree with the ordered Schur form.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from lmispr.certify import Verdict, certify_spr
from lmispr.certify.continuous import riccati, routes, subspace
from lmispr.certify.continuous.exact import _spr_analysis
from lmispr.certify.continuous.subspace import modal_blocks, stable_subspace_from_eigenvalues

from invariance_corpus import corpus, kyp_system, structure_modal
from test_certify_invariance import _expect

DEFAULT = corpus("default")


@pytest.fixture
def always(monkeypatch):
    monkeypatch.setattr(subspace, "EIGENVECTOR_MIN_STATES", 0)


@pytest.mark.parametrize("case", DEFAULT, ids=lambda c: c.name)
def test_corpus_through_the_eigenvalue_subspace(always, case):
    cert = certify_spr(case.sys)
    _expect(cert, case.spr, True)
    if cert.verdict is Verdict.CERTIFIED and cert.working is not None and cert.evidence.get("null_dim") is not None:
        assert cert.evidence.get("stable_subspace") in ("eigenvalues", "ordered Schur", None)


def _riccati_X(Z, N):
    return np.linalg.solve(Z[:N, :N].T, Z[N:, :N].T).T


@pytest.mark.parametrize("m,feedthrough", [(1, False), (2, False), (3, True), (2, True)])
def test_basis_agrees_with_the_ordered_schur_form(m, feedthrough):
    rng = np.random.default_rng(40 + m)
    sys = kyp_system(40, m, rng, feedthrough=feedthrough)
    an = _spr_analysis(sys, {}, want_schur=False)
    assert an.holds is True and an.work.kind == "modal"
    H = an.ham
    T11, Z, N = stable_subspace_from_eigenvalues(an, np.linalg.eigvals(H))
    assert Z.shape == (2 * N, N)
    # an invariant subspace, with the stable eigenvalues on the block diagonal
    assert np.linalg.norm(H @ Z - Z @ T11) <= 1e-9 * np.linalg.norm(H)
    ev = np.sort_complex(np.linalg.eigvals(T11))
    lam = np.linalg.eigvals(H)
    assert np.allclose(ev, np.sort_complex(lam[lam.real < 0]), atol=1e-10 * np.linalg.norm(H))
    _, Zs, sdim = sla.schur(H, output="real", sort="lhp")
    assert sdim == N
    X, Xs = _riccati_X(Z, N), _riccati_X(Zs, N)
    assert np.linalg.norm(X - Xs) <= 1e-8 * np.linalg.norm(Xs)


def test_lightly_damped_structure_basis():
    sys = structure_modal(12, 2, np.random.default_rng(5))
    an = _spr_analysis(sys, {}, want_schur=False)
    assert an.holds is True
    T11, Z, N = stable_subspace_from_eigenvalues(an, np.linalg.eigvals(an.ham))
    _, Zs, _ = sla.schur(an.ham, output="real", sort="lhp")
    X, Xs = _riccati_X(Z, N), _riccati_X(Zs, N)
    assert np.linalg.norm(X - Xs) <= 1e-6 * np.linalg.norm(Xs)


def test_not_block_diagonal_is_refused():
    A = np.array([[-1.0, 1.0], [0.0, -2.0]])
    assert modal_blocks(A, ((0, 1), (1, 1))) is None
    assert modal_blocks(A, ((0, 2),)) == ((0, 2),)
    assert modal_blocks(A, ((0, 1),)) is None          # blocks that do not cover A


def test_wrong_eigenvalue_count_is_refused():
    an = _spr_analysis(kyp_system(10, 1, np.random.default_rng(3)), {}, want_schur=False)
    lam = np.linalg.eigvals(an.ham)
    assert stable_subspace_from_eigenvalues(an, lam) is not None
    assert stable_subspace_from_eigenvalues(an, np.abs(lam.real) + 1j * lam.imag) is None   # none stable


def test_large_modal_system_uses_the_eigenvalues():
    rng = np.random.default_rng(7)
    sys = kyp_system(subspace.EIGENVECTOR_MIN_STATES + 10, 2, rng)
    cert = certify_spr(sys)
    assert cert.verdict is Verdict.CERTIFIED and cert.verify()
    assert cert.evidence["stable_subspace"] == "eigenvalues"


def test_a_failed_check_falls_back_to_the_ordered_schur_form(always, monkeypatch):
    """A certificate from the eigenvalue basis that fails the check is rebuilt from the ordered Schur form."""
    real = routes._certified

    def failing(an, P_w, strict, tols, ev, solver):
        if an.evidence.get("stable_subspace") == "eigenvalues":
            return None, ["forced failure"]
        return real(an, P_w, strict, tols, ev, solver)

    monkeypatch.setattr(routes, "_certified", failing)
    cert = certify_spr(kyp_system(20, 2, np.random.default_rng(11)))
    assert cert.verdict is Verdict.CERTIFIED and cert.verify()
    assert cert.evidence["stable_subspace"] == "ordered Schur"
    assert cert.evidence["eigenvalue_subspace_failures"] == ["forced failure"]


def test_a_failed_construction_falls_back(always, monkeypatch):
    monkeypatch.setattr(riccati, "stable_subspace_from_eigenvalues", lambda an, lam: None)
    cert = certify_spr(kyp_system(20, 2, np.random.default_rng(12)))
    assert cert.verdict is Verdict.CERTIFIED and cert.verify()
    assert cert.evidence["stable_subspace"] == "ordered Schur"
