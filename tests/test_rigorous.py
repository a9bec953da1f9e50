"""``Certificate.verify(rigorous=True)``: KYP certificates proved in ball arithmetic (python-flint).

Independent checks: the proved statements are re-checked with numpy in
extended care (eigenvalues of the corrected ``P~`` and of the KYP matrix, far
from zero), tampered certificates are rejected, and disproofs come with
counterexamples that numpy confirms.
"""

from __future__ import annotations

import builtins
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from invariance_corpus import dense_similarity, kyp_system, transform  # noqa: E402

from lmispr.certify import certify_pr, certify_spr  # noqa: E402
from lmispr.certify.checks.rigorous import rigorous_kyp_check  # noqa: E402

flint = pytest.importorskip("flint")

RLC = Path("/work/shared/real-systems/mpimd_rlc_serkan200.npz")
if not RLC.exists():
    RLC = Path(__file__).resolve().parents[2] / "shared" / "real-systems" / "mpimd_rlc_serkan200.npz"


def _numpy_kyp_margin(A, B, C, D, P):
    """``(lambda_min(P), lambda_max of the KYP matrix)`` in numpy (D + D' > 0: the full matrix)."""
    P = 0.5 * (P + P.T)
    L = P @ A + A.T @ P
    if np.all(D == 0):
        return np.linalg.eigvalsh(P)[0], np.linalg.eigvalsh(L)[-1]
    E = P @ B - C.T
    M = np.block([[L, E], [E.T, -(D + D.T)]])
    return np.linalg.eigvalsh(P)[0], np.linalg.eigvalsh(M)[-1]


@pytest.mark.parametrize("m,feedthrough", [(1, False), (1, True), (2, True), (3, True)])
def test_corpus_certificates_are_proved(m, feedthrough):
    rng = np.random.default_rng(40 + m + 10 * feedthrough)
    base = kyp_system(12, m, rng, feedthrough=feedthrough)
    T, Ti = dense_similarity(12, 1e2, rng)
    s = transform(base, T, Ti)
    c = certify_spr(s)
    assert c.verdict.value == "certified" and c.verify()
    assert c.verify(rigorous=True) is True
    lamP, lamM = _numpy_kyp_margin(*s, c.P)            # independent: numpy agrees with a clear margin
    assert lamP > 0 and lamM < 0


def test_mimo_D0_with_exactly_symmetric_CB_is_proved_through_the_correction():
    # C = B'P0 with P0 diagonal of powers of two and B of small integers: C B exactly symmetric
    rng = np.random.default_rng(7)
    n, m = 6, 2
    P0 = np.diag(2.0 ** np.arange(n))
    Q = np.diag(np.arange(1.0, n + 1))
    S = rng.integers(-3, 4, (n, n)).astype(float)
    S = S - S.T
    A = np.linalg.solve(P0, S - 0.5 * Q)
    B = rng.integers(-2, 3, (n, m)).astype(float)
    B[0, 0] = B[1, 1] = 3.0
    C = B.T @ P0
    D = np.zeros((m, m))
    CB = C @ B
    assert np.array_equal(CB, CB.T)
    Pn = P0 * (1.0 + 1e-12 * rng.standard_normal((n, n)))     # off by rounding-level noise: P B != C'
    Pn = 0.5 * (Pn + Pn.T)
    assert np.linalg.norm(Pn @ B - C.T) > 0
    r = rigorous_kyp_check(A, B, C, D, Pn)
    assert r.proved is True, r
    assert r.details["correction"]["relative_to_P"] < 1e-10
    # independent: the exact certificate P0 (P0 B = C' exactly) is what the correction converges to
    assert np.linalg.eigvalsh(P0 @ A + A.T @ P0)[-1] < 0


def test_similarity_moved_mimo_D0_is_disproved_by_its_rounded_CB():
    # the floats of C T and T^-1 B no longer have C B exactly symmetric: the stored data are not SPR
    rng = np.random.default_rng(3)
    s = transform(kyp_system(8, 2, rng), *dense_similarity(8, 10.0, rng))
    CB = s[2] @ s[1]
    c = certify_spr(s)
    assert c.verdict.value == "certified"
    if not np.array_equal(CB, CB.T):
        assert c.verify(rigorous=True) is False


def test_cb_not_exactly_symmetric_is_disproved():
    A = -np.eye(2)
    B = np.eye(2)
    C = np.array([[1.0, 0.1], [0.2, 1.0]])
    assert not np.array_equal(C @ B, (C @ B).T)           # independent: no symmetric P has P B = C'
    r = rigorous_kyp_check(A, B, C, np.zeros((2, 2)), np.eye(2))
    assert r.proved is False and r.reason == "cb_not_exactly_symmetric"


@pytest.mark.parametrize("feedthrough", [False, True])
def test_tampered_certificates_are_rejected(feedthrough):
    rng = np.random.default_rng(11 + feedthrough)
    m = 2 if feedthrough else 1          # D = 0 and m > 1 after a similarity: C B is asymmetric by rounding
    s = transform(kyp_system(10, m, rng, feedthrough=feedthrough), *dense_similarity(10, 10.0, rng))
    c = certify_spr(s)
    assert c.verify(rigorous=True) is True
    P = c.P
    w, V = np.linalg.eigh(P)
    bad = P - 1.5 * w[0] * np.outer(V[:, 0], V[:, 0])        # P loses definiteness along one direction
    assert np.linalg.eigvalsh(bad)[0] < 0                     # independent: numpy sees it
    r = rigorous_kyp_check(*s, bad)
    assert r.proved is False
    r = rigorous_kyp_check(*s, -P)
    assert r.proved is False
    r = rigorous_kyp_check(*s, 0.5 * P)                       # P B = C' broken (D = 0), or KYP broken
    assert r.proved is not True


def test_indefinite_kyp_matrix_is_disproved_with_a_vector():
    # G = 1/(s + 1) + 0.1 with P = 1: the KYP matrix [[-2, 0], [0, -0.2]] is fine; P = 10 breaks it
    A, B, C, D = [[-1.0]], [[1.0]], [[1.0]], [[0.1]]
    assert rigorous_kyp_check(A, B, C, D, [[1.0]]).proved is True
    r = rigorous_kyp_check(A, B, C, D, [[10.0]])
    M = np.array([[-20.0, 9.0], [9.0, -0.2]])                 # independent: lambda_max > 0
    assert np.linalg.eigvalsh(M)[-1] > 0
    assert r.proved is False and r.reason == "kyp_not_negative_definite"


def test_discrete_certificate_is_proved():
    c = certify_spr(([[0.5]], [[1.0]], [[1.0]], [[1.0]]), dt=0.1)
    assert c.verdict.value == "certified"
    assert c.verify(rigorous=True) is True
    r = rigorous_kyp_check([[0.5]], [[1.0]], [[1.0]], [[1.0]], -np.asarray(c.P), discrete=True)
    assert r.proved is False


def test_refutation_by_frequency_is_proved():
    import control

    c = certify_spr(control.tf([1, 3], [1, 2, 5]))            # Re g(jw) < 0 for w > sqrt(15)
    assert c.verdict.value == "refuted"
    assert c.verify(rigorous=True) is True
    w = float(c.evidence["omega"])
    g = complex(control.tf([1, 3], [1, 2, 5])(1j * w))       # independent evaluation
    assert g.real < 0


def test_lossless_pr_certificate_is_undecided_not_false():
    c = certify_pr(([[0.0]], [[1.0]], [[1.0]]))             # 1/s: P = 1, PA + A'P = 0 exactly
    assert c.verdict.value == "certified"
    assert c.verify(rigorous=True) is None


def test_missing_flint_names_the_extra(monkeypatch):
    real_import = builtins.__import__

    def blocked(name, *args, **kwargs):
        if name == "flint" or name.startswith("flint."):
            raise ImportError("no flint")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", blocked)
    monkeypatch.delitem(sys.modules, "flint", raising=False)
    c = certify_spr(([[-1.0]], [[1.0]], [[2.0]]))
    with pytest.raises(ImportError, match=r"lmispr\[rigorous\]"):
        c.verify(rigorous=True)


@pytest.mark.slow
@pytest.mark.skipif(not RLC.exists(), reason="the real-systems collection is not available")
def test_rlc_200_is_proved_and_tamper_rejected():
    d = np.load(RLC)
    s = (d["A"], d["B"], d["C"], d["D"])
    c = certify_spr(s)
    assert c.verdict.value == "certified"
    assert c.verify(rigorous=True) is True
    w, V = np.linalg.eigh(c.P)
    bad = c.P - 2.0 * w[0] * np.outer(V[:, 0], V[:, 0])
    assert rigorous_kyp_check(*s, bad).proved is False


def test_ill_conditioned_siso_certificate_is_proved_by_the_high_precision_retry():
    # condition 1e6 coordinates: the double-precision enclosure of P A + A'P is too wide for
    # Gershgorin; the 212-bit retry with a ball Cholesky decides
    rng = np.random.default_rng(5)
    s = transform(kyp_system(20, 1, rng), *dense_similarity(20, 1e6, rng))
    c = certify_spr(s, given_refine_max_states=0)                 # the first certificate, not refined
    assert c.verdict.value == "certified" and c.verify()          # independent: the numpy check
    r = rigorous_kyp_check(*s, c.P)
    assert r.proved is True and "retry" in r.details                # decided by the retry
    # at the defaults (the given-metric candidate here passes a plain check in too few summation orders to be
    # kept, so the certificate may be the first one): whatever is reported is proved
    c2 = certify_spr(s)
    assert c2.verify()
    assert rigorous_kyp_check(*s, c2.P).proved is True
    w, V = np.linalg.eigh(c.P)
    bad = c.P - 2.0 * w[0] * np.outer(V[:, 0], V[:, 0])
    assert rigorous_kyp_check(*s, bad).proved is not True
