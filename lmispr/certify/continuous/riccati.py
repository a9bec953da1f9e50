"""KYP certificates without semidefinite programming: Riccati solutions from the Hamiltonian.

``P_r`` is built without semidefinite programming: the stabilizing solution
``X`` of the Riccati equation ``X F + F' X - X G X - C_r' R_r^-1 C_r = 0``
(from the ordered real Schur form of the Hamiltonian or, for a modal working
realization of at least :data:`~lmispr.certify.continuous.subspace.EIGENVECTOR_MIN_STATES`
states, from its eigenvalues, see :mod:`lmispr.certify.continuous.subspace`) gives ``P_0 = -X``,
which makes the Schur complement of the KYP matrix zero; then
``P_r = P_0 + delta Delta`` with ``F_cl' Delta + Delta F_cl = -I``
(``F_cl = F - G X`` Hurwitz) makes it ``-delta I + delta^2 Delta G Delta``,
negative definite for ``0 < delta < 1 / ||Delta G Delta||``.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np
import scipy.linalg as sla

from ...systems import symmetrize
from ..numerics.analysis import AxisTest, _Analysis, _result
from .exact import _spr_analysis
from ..numerics.reduction import polish_equality
from .subspace import stable_subspace_from_eigenvalues

__all__ = [
    "spr_riccati",
    "strict_working_certificate",
    "certificate_to_given",
]


def _riccati_Pr(an: _Analysis) -> tuple[np.ndarray | None, str]:
    red = an.reduction
    assert red is not None
    N = red.A_r.shape[0]
    if N == 0:
        return np.zeros((0, 0)), "ok"
    if an.schur is None and an.ham_eigenvalues is not None:
        basis = stable_subspace_from_eigenvalues(an, an.ham_eigenvalues)
        if basis is not None:
            Pr, msg = _riccati_from_basis(an, *basis)
            if Pr is not None:
                an.evidence["stable_subspace"] = "eigenvalues"
                return Pr, msg
        an.ham_eigenvalues = None                 # the ordered Schur form decides instead
    an.evidence["stable_subspace"] = "ordered Schur"
    if an.schur is None:
        try:
            T, Z, sdim = sla.schur(an.ham, output="real", sort="lhp")
        except (np.linalg.LinAlgError, ValueError) as exc:
            return None, f"ordered Schur form: {exc}"
    else:
        T, Z, sdim = an.schur
    return _riccati_from_basis(an, T, Z, sdim)


def _riccati_from_basis(an: _Analysis, T: np.ndarray, Z: np.ndarray, sdim: int) -> tuple[np.ndarray | None, str]:
    """``P_r`` from a basis ``Z[:, :N]`` of the stable subspace of ``an.ham`` with ``H Z = Z T`` there."""
    red = an.reduction
    N = red.A_r.shape[0]
    if sdim != N:
        return None, f"the Hamiltonian has {sdim} stable eigenvalues, expected {N}"
    U1, U2 = Z[:N, :N], Z[N:, :N]
    try:
        with warnings.catch_warnings():       # a singular U1 is reported by the condition estimate below
            warnings.simplefilter("ignore", sla.LinAlgWarning)
            lu = sla.lu_factor(U1)
        rcond = float(sla.lapack.dgecon(lu[0], float(np.abs(U1).sum(axis=0).max()), norm="1")[0])
        if not rcond > 1e-12:
            return None, f"ill-conditioned stable subspace (1-norm condition estimate {1.0 / max(rcond, 1e-300):.3g})"
        X = symmetrize(sla.lu_solve(lu, U2.T, trans=1).T)             # X = U2 U1^-1
    except (np.linalg.LinAlgError, ValueError) as exc:
        return None, f"stable subspace: {exc}"
    # F_cl = F - G X = U1 T11 U1^-1 (T11: the stable block of the ordered Schur form, or block diagonal), so
    # F_cl' Delta + Delta F_cl = -I is T11' Y + Y T11 = -U1' U1 with Delta = U1^-T Y U1^-1:
    # a quasi-triangular Sylvester solve, no second Schur decomposition
    Delta = _closed_loop_lyapunov(T[:N, :N], lu, U1)
    if Delta is None:
        return None, "Lyapunov solve of the Riccati closed loop failed"
    if not np.all(np.isfinite(Delta)) or np.any(np.diag(Delta) <= 0):
        return None, "the Riccati closed loop is not Hurwitz"
    P0 = -X
    Ar, Br, Cr, Dr = red.A_r, red.B_r, red.C_r, red.D_r
    Rr = Dr + Dr.T
    # Delta G Delta with G = B_r R_r^-1 B_r' (the Hamiltonian's G), from the n x m factor
    DB = Delta @ Br
    NG = symmetrize(DB @ np.linalg.solve(Rr, DB.T))
    nN = float(np.linalg.norm(NG))
    nD = max(float(np.linalg.norm(Delta)), 1e-300)
    base = 1.0 / nN if nN > 0 else max(float(np.linalg.norm(P0)), 1.0) / nD
    # choose delta by the margin of the reduced KYP matrix (congruent to the full one)
    P0A, DA = P0 @ Ar, Delta @ Ar
    P0B = P0 @ Br - Cr.T
    best, best_m = None, -np.inf
    for theta in (0.5, 0.15, 0.03):
        d = theta * base
        Pr = P0 + d * Delta
        E = P0B + d * DB
        L = P0A + d * DA
        Mr = np.block([[symmetrize(L + L.T), E], [E.T, -Rr]])
        lam = np.linalg.eigvalsh(-Mr)
        mm = float(lam[0] / max(float(np.max(np.abs(lam))), 1e-300))
        if mm > best_m:
            best, best_m = Pr, mm
    if not best_m > 0:
        return None, "no delta gave a negative definite reduced KYP matrix"
    return best, "ok"


def _closed_loop_lyapunov(T11: np.ndarray, lu: Any, U1: np.ndarray) -> np.ndarray | None:
    """``Delta`` with ``F_cl' Delta + Delta F_cl = -I``, ``F_cl = U1 T11 U1^-1``, by LAPACK ``trsyl``.

    A block-diagonal ``T11`` (from :mod:`lmispr.certify.continuous.subspace`)
    is solved entrywise instead (:func:`_diagonal_lyapunov`).
    """
    W = U1.T @ U1
    Y = _diagonal_lyapunov(T11, W)
    if Y is None:
        Y, scale, info = sla.lapack.dtrsyl(T11, T11, -W, trana="T", tranb="N")
        if info < 0 or not scale > 0 or not np.all(np.isfinite(Y)):
            return None
        Y = Y / scale
    elif not np.all(np.isfinite(Y)):
        return None
    W = sla.lu_solve(lu, Y, trans=1)                   # U1^-T Y
    return symmetrize(sla.lu_solve(lu, W.T, trans=1).T)   # (U1^-T Y) U1^-1


def _diagonal_lyapunov(T: np.ndarray, W: np.ndarray) -> np.ndarray | None:
    """``Y`` with ``T' Y + Y T = -W`` for a block-diagonal ``T`` in Schur canonical form, else None.

    ``T = S Lambda S^H`` with ``S`` unitary and block diagonal (``[[1, 1], [i, -i]] / sqrt 2`` per
    pair ``[[a, b], [-b, a]]``), so ``Y = S Yt S^H`` with
    ``Yt_ij = -(S^H W S)_ij / (conj(lambda_i) + lambda_j)``: ``O(N^2)``.
    """
    sub, sup = np.diag(T, -1), np.diag(T, 1)
    p = np.flatnonzero(sub)
    if np.any(np.triu(T, 2)) or np.any((sup != 0) & (sub == 0)) or np.any(np.diff(p) < 2) \
            or np.any(T[p, p] != T[p + 1, p + 1]) or np.any(sup[p] != -sub[p]):
        return None
    lam = np.diag(T).astype(complex)
    lam[p] += 1j * sup[p]
    lam[p + 1] -= 1j * sup[p]
    r = np.sqrt(0.5)
    M = W.astype(complex)
    a, b = M[p].copy(), M[p + 1].copy()
    M[p], M[p + 1] = r * (a - 1j * b), r * (a + 1j * b)                 # S^H W
    a, b = M[:, p].copy(), M[:, p + 1].copy()
    M[:, p], M[:, p + 1] = r * (a + 1j * b), r * (a - 1j * b)           # (S^H W) S
    den = lam.conj()[:, None] + lam[None, :]
    if np.any(den == 0):
        return None
    M = -M / den
    a, b = M[p].copy(), M[p + 1].copy()
    M[p], M[p + 1] = r * (a + b), r * 1j * (a - b)                      # S Yt
    a, b = M[:, p].copy(), M[:, p + 1].copy()
    M[:, p], M[:, p + 1] = r * (a + b), r * 1j * (b - a)                # (S Yt) S^H
    return M.real


def _finish_P(an: _Analysis, Ps: np.ndarray, null_dim: int) -> np.ndarray:
    """Map a scaled certificate to the working realization and polish ``(P B - C') W2 = 0`` there."""
    return polish_equality(an.scaling.P_to_original(Ps), an.data, null_dim)


def strict_working_certificate(an: _Analysis) -> tuple[np.ndarray | None, str]:
    """The strict KYP matrix of the working realization ``an.data`` (after a strict test that holds).

    Returns ``(P_w, message)``; ``P_w`` is None when the construction fails.

    Examples
    --------
    >>> from lmispr.certify.continuous.exact import _spr_analysis
    >>> an = _spr_analysis(([[-1.0]], [[1.0]], [[2.0]]), {}, want_schur=True)
    >>> P, msg = strict_working_certificate(an)
    >>> msg, P.shape
    ('ok', (1, 1))
    """
    if an.data.nstates == 0:
        return np.zeros((0, 0)), "static"
    Pr, msg = _riccati_Pr(an)
    if Pr is None:
        return None, msg
    return _finish_P(an, an.reduction.lift(Pr), an.null_dim), msg


def certificate_to_given(an: _Analysis, P_w: np.ndarray) -> np.ndarray:
    """``T^-T P_w T^-1``, polished so that ``(P B - C') W2 = 0`` holds in the given coordinates too.

    Examples
    --------
    >>> from lmispr.certify.continuous.exact import _spr_analysis
    >>> an = _spr_analysis(([[-1.0]], [[1.0]], [[2.0]]), {}, want_schur=True)
    >>> float(certificate_to_given(an, strict_working_certificate(an)[0])[0, 0])
    2.0
    """
    P = an.work.P_to_given(P_w)
    return P if an.work.identity else polish_equality(P, an.given, an.null_dim)


def spr_riccati(sys: Any, **tolerances: float) -> tuple[AxisTest, np.ndarray | None]:
    """Exact SPR test and, when it holds, a KYP certificate from a Riccati equation.

    The Riccati equation is solved on the working realization
    (:mod:`lmispr.certify.numerics.working`) and the certificate mapped to the
    realization passed in (after :func:`lmispr.systems.as_statespace_data`);
    it is *not* checked here (use
    :func:`lmispr.certify.checks.kyp.check_kyp_certificate`, or
    :func:`lmispr.certify.certify_spr`, which checks it). ``P`` is None when
    the test does not hold or the construction fails; the reason is then in
    ``evidence["riccati"]``.

    Examples
    --------
    >>> from lmispr.certify.continuous.riccati import spr_riccati
    >>> res, P = spr_riccati(([[-1.0, 0.0], [0.0, -3.0]], [[1.0], [1.0]], [[1.0, 2.0]]))
    >>> res.holds, P.shape
    (True, (2, 2))
    """
    t0 = time.perf_counter()
    an = _spr_analysis(sys, tolerances, want_schur=True)
    P = None
    if an.holds is True:
        P_w, msg = strict_working_certificate(an)
        an.evidence["riccati"] = msg
        if P_w is not None:
            P = certificate_to_given(an, P_w)
    return _result(an, t0), P
