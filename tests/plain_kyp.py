"""A plain numpy KYP check of a certificate in the given coordinates, and its own floating-point resolution.

Used by ``benchmarks/certify_invariance.py given`` and ``tests/test_plain_kyp.py``. No code of the
package: ``numpy.linalg.eigvalsh`` of ``P`` and of the KYP matrix formed in double precision.

Why a third outcome. The KYP matrix is *formed* in floating point before its eigenvalues are taken:
``fl(P A)`` differs from ``P A`` by up to ``gamma_n |P| |A|`` entrywise (``gamma_n = n u / (1 - n u)``,
``u = 2^-53``), and ``eigvalsh`` adds a backward error of order ``n u ||L||``. When a valid
certificate's margin ``-lambda_max(PA + A'P)`` is below that bound, the computed ``lambda_max`` is
rounding noise of either sign, and *no* floating-point check in those coordinates can confirm the
inequality (nor refute it). The check then answers None ("below its resolution") instead of False.
It still fails (False) whenever the computed eigenvalue is on the wrong side by more than its own
rounding bound: a tampered ``P`` or a wrong system is rejected (``tests/test_plain_kyp.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PlainCheck", "plain_kyp_check", "exact_lyapunov_lmax", "exact_lyapunov_matrix"]

U = float(np.finfo(float).eps) / 2.0


def _gamma(n: int) -> float:
    return n * U / (1.0 - n * U)


def _nrm(X: np.ndarray) -> float:
    return float(np.linalg.norm(X, 2)) if X.size else 0.0


@dataclass(frozen=True)
class PlainCheck:
    """``ok``: True (passes), False (fails beyond its rounding bound), None (below its resolution)."""

    ok: bool | None
    lmin_P: float
    bound_P: float
    lmax_kyp: float
    bound_kyp: float
    equality_residual: float
    failure: str = ""


def plain_kyp_check(A, B, C, D, P, *, eq_rtol: float = 1e-8) -> PlainCheck:
    """The strict KYP inequality of ``P`` checked the plain way, with the rounding bound of the check itself.

    ``P > 0`` and, for ``D + D' > 0``, ``M = [[PA + A'P, PB - C'], [B'P - C, -(D + D')]] < 0``; for
    ``D = 0``, ``PA + A'P < 0`` and ``||P B - C'|| <= eq_rtol (||P|| ||B|| + ||C||)`` (``P B = C'``
    holds only to the rounding of the data: a float ``P`` cannot satisfy it exactly, and for a MIMO
    system whose rounded ``C B`` is not exactly symmetric no symmetric ``P`` can). A computed
    eigenvalue on the right side passes; on the wrong side by less than the a-priori rounding bound of
    forming the matrix and of ``eigvalsh`` it is None; beyond it, False.
    """
    A, B, C, D, P = (np.asarray(X, dtype=float) for X in (A, B, C, D, P))
    n = B.shape[0]
    P = 0.5 * (P + P.T)
    lP = float(np.linalg.eigvalsh(P)[0]) if n else np.inf
    bP = (n + 1) * U * _nrm(P)
    aP = np.abs(P)
    L = P @ A + A.T @ P
    E = P @ B - C.T
    # |fl(PA + A'P) - (PA + A'P)| <= (2 gamma_n + 2u) |P| |A| entrywise, and ||X||_2 <= || |X| ||_2
    errL = (2.0 * _gamma(n) + 2.0 * U) * _nrm(aP @ np.abs(A))
    zero_D = bool(np.all(D == 0))
    if zero_D:
        M, errM = L, errL
        res = float(np.linalg.norm(E, 2)) / max(float(np.linalg.norm(P, 2) * np.linalg.norm(B, 2)
                                                      + np.linalg.norm(C, 2)), 1e-300)
    else:
        M = np.block([[L, E], [E.T, -(D + D.T)]])
        errE = _gamma(n) * _nrm(aP @ np.abs(B)) + U * _nrm(C)
        errM = errL + 2.0 * errE + 2.0 * U * _nrm(D)
        res = 0.0
    lM = float(np.linalg.eigvalsh(M)[-1]) if M.size else -np.inf
    bM = errM + (M.shape[0] + 1) * U * _nrm(M)        # eigvalsh: backward error of order n u ||M||
    out = {"lmin_P": lP, "bound_P": bP, "lmax_kyp": lM, "bound_kyp": bM, "equality_residual": res}
    if not lP > -bP:
        return PlainCheck(False, failure="P is not positive definite", **out)
    if zero_D and not res <= eq_rtol:
        return PlainCheck(False, failure=f"||PB - C'|| relative {res:.3g} > {eq_rtol:g}", **out)
    if not lM < bM:
        return PlainCheck(False, failure=f"KYP lambda_max {lM:.3g} > its rounding bound {bM:.3g}", **out)
    if lP > 0 and lM < 0:
        return PlainCheck(True, **out)
    return PlainCheck(None, failure=("lambda_min(P)" if not lP > 0 else "lambda_max of the KYP matrix")
                      + " is within the rounding bound of the check", **out)


def exact_lyapunov_matrix(A: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``P A + A' P`` formed in 256-bit ball arithmetic from the stored floats and rounded once (symmetric)."""
    import flint

    old = flint.ctx.prec
    flint.ctx.prec = 256
    try:
        Aa = flint.arb_mat([[flint.arb(float(x)) for x in row] for row in A])
        Pa = flint.arb_mat([[flint.arb(float(x)) for x in row] for row in P])
        X = Pa * Aa
        Q = X + X.transpose()
        Qf = np.array([[float(Q[i, j].mid()) for j in range(Q.ncols())] for i in range(Q.nrows())])
    finally:
        flint.ctx.prec = old
    return 0.5 * (Qf + Qf.T)


def exact_lyapunov_lmax(A: np.ndarray, P: np.ndarray) -> float:
    """``lambda_max(P A + A' P)`` with the product formed in 256-bit ball arithmetic and rounded once."""
    return float(np.linalg.eigvalsh(exact_lyapunov_matrix(A, P))[-1])
