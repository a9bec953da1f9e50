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

The independent check decides after a Jacobi scaling, against a rounding
floor proportional to ``|P| |A|`` (:func:`_decision_ratio`). On a lightly
damped structure with ``D + D' > 0`` the uniform margin ``delta I`` is far
below that floor in the stiff directions, so when the first ``P_r`` does not
pass it comfortably, ``Delta_W`` with ``F_cl' Delta_W + Delta_W F_cl = -W``,
``W = diag(|P_0| |A| + (|P_0| |A|)')`` (and that plus the diagonal of
``E R^-1 E'``, ``E = P_0 B - C'``) is tried, with ``delta`` from
``lambda_max(W^-1/2 Delta_W G Delta_W W^-1/2)``, and the ``P_r`` with the
best decision ratio is kept (``evidence["riccati_weighting"]``). Measured
on the collocated FE beams of ``tests/structures.py`` with ``D = 0.01`` or
``1``: at 80 states and damping 1e-7, and at 80 to 400 states and damping
1e-4, every case is certified (before: LMI fallback, inaccurate, 20 to 48 s).
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np
import scipy.linalg as sla

from ...systems import symmetrize
from ..checks.kyp import _jacobi_min_eig, _KYPBlocks
from ..numerics.analysis import AxisTest, _Analysis, _result
from ..numerics.decisions import DECISION_FACTOR
from .exact import _spr_analysis
from ..numerics.reduction import feedthrough_split, polish_equality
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
    for k in ("riccati_weighting", "riccati_decision_ratio"):   # of an earlier attempt (the Schur retry)
        an.evidence.pop(k, None)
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
    best, best_m = _delta_step(P0, Delta, Ar, Br, Cr, Rr, np.eye(N), (0.5, 0.15, 0.03), "unscaled")
    if not best_m > 0:
        return None, "no delta gave a negative definite reduced KYP matrix"
    ratio = _decision_ratio(best, Ar, Br, Cr, Rr)
    an.evidence["riccati_weighting"] = "identity"
    if ratio < _COMFORTABLE_RATIO:
        # the check decides after a Jacobi scaling, against a rounding floor that grows with |P| |A|: on a lightly
        # damped structure the uniform margin delta I is far below that floor in the stiff directions. Weight the
        # Lyapunov right-hand side by the rounding magnitude instead, F_cl' Delta_W + Delta_W F_cl = -W,
        # W = diag(|P_0| |A| + (|P_0| |A|)') (+ the diagonal of E R^-1 E', E = P_0 B - C'), so that the margin
        # delta W of the Schur complement is uniform relative to the floor; keep whichever passes best
        E0 = P0 @ Br - Cr.T
        mag = 2.0 * np.einsum("ij,ji->i", np.abs(P0), np.abs(Ar))
        ere = np.einsum("ij,ij->i", E0, np.linalg.solve(Rr, E0.T).T)
        for name, w in (("magnitude", mag), ("magnitude + E R^-1 E'", mag + np.maximum(ere, 0.0))):
            if not (np.all(np.isfinite(w)) and np.all(w > 0)):
                continue
            Dw = _closed_loop_lyapunov(T[:N, :N], lu, U1, w)
            if Dw is None or not np.all(np.isfinite(Dw)):
                continue
            Pw, _ = _delta_step(P0, Dw, Ar, Br, Cr, Rr, np.diag(w), (0.7, 0.5, 0.3), "decision")
            if Pw is None:
                continue
            rw = _decision_ratio(Pw, Ar, Br, Cr, Rr)
            if rw > ratio:
                best, ratio = Pw, rw
                an.evidence["riccati_weighting"] = name
    an.evidence["riccati_decision_ratio"] = float(ratio)
    return best, "ok"


#: A Riccati certificate whose decision ratio (:func:`_decision_ratio`) reaches this is kept as it is.
_COMFORTABLE_RATIO = 2.0


def _decision_ratio(P: np.ndarray, A: np.ndarray, B: np.ndarray, C: np.ndarray, R: np.ndarray) -> float:
    """``lambda_min`` of the Jacobi-scaled negative KYP matrix over ``DECISION_FACTOR`` times its rounding floor.

    The quantity :func:`lmispr.certify.checks.kyp.check_kyp_certificate` compares (above 1 it passes that
    step), on the reduced realization (a diagonal scaling does not change it).
    """
    b = _KYPBlocks.build(A, B, C, 0.5 * R, symmetrize(P), feedthrough_split(0.5 * R, 0))
    lam, _, floor = _jacobi_min_eig(-b.Mc, b.Mag)
    return float(lam / max(DECISION_FACTOR * floor, 1e-300))


def _delta_step(P0: np.ndarray, Delta: np.ndarray, A: np.ndarray, B: np.ndarray, C: np.ndarray, R: np.ndarray,
                W: np.ndarray, thetas: tuple[float, ...], measure: str) -> tuple[np.ndarray | None, float]:
    """The best ``P_0 + delta Delta`` over ``delta = theta / lambda_max(W^-1/2 Delta G Delta W^-1/2)``.

    With ``F_cl' Delta + Delta F_cl = -W`` the Schur complement of the KYP matrix at ``P_0 + delta Delta`` is
    ``-delta W + delta^2 Delta G Delta`` (``G = B R^-1 B'``), negative definite for ``theta < 1``. ``measure``:
    ``"unscaled"``, ``lambda_min / max |lambda|`` of the reduced KYP matrix (with ``W = I`` the bound uses the
    Frobenius norm, as before), or ``"decision"``, :func:`_decision_ratio`.
    """
    DB = Delta @ B
    NG = symmetrize(DB @ np.linalg.solve(R, DB.T))
    if measure == "unscaled":
        nN = float(np.linalg.norm(NG))
        nD = max(float(np.linalg.norm(Delta)), 1e-300)
        base = 1.0 / nN if nN > 0 else max(float(np.linalg.norm(P0)), 1.0) / nD
    else:
        s = 1.0 / np.sqrt(np.diag(W))
        top = float(np.linalg.eigvalsh(symmetrize(s[:, None] * NG * s[None, :]))[-1])
        if not (np.isfinite(top) and top > 0):
            return None, -np.inf
        base = 1.0 / top
    P0A, DA = P0 @ A, Delta @ A
    P0B = P0 @ B - C.T
    best, best_m = None, -np.inf
    for theta in thetas:
        d = theta * base
        Pr = P0 + d * Delta
        if measure == "unscaled":
            E = P0B + d * DB
            L = P0A + d * DA
            lam = np.linalg.eigvalsh(-np.block([[symmetrize(L + L.T), E], [E.T, -R]]))
            mm = float(lam[0] / max(float(np.max(np.abs(lam))), 1e-300))
        else:
            mm = _decision_ratio(Pr, A, B, C, R)
        if mm > best_m:
            best, best_m = Pr, mm
    return best, best_m


def _closed_loop_lyapunov(T11: np.ndarray, lu: Any, U1: np.ndarray, weight: np.ndarray | None = None
                          ) -> np.ndarray | None:
    """``Delta`` with ``F_cl' Delta + Delta F_cl = -W``, ``F_cl = U1 T11 U1^-1``, by LAPACK ``trsyl``.

    ``W = I``, or ``diag(weight)``. A block-diagonal ``T11`` (from
    :mod:`lmispr.certify.continuous.subspace`) is solved entrywise instead (:func:`_diagonal_lyapunov`).
    """
    W = U1.T @ U1 if weight is None else U1.T @ (np.asarray(weight, dtype=float)[:, None] * U1)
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
