"""Riccati and Sylvester equations by real Schur forms, checked and with scipy as the fallback.

* :func:`solve_care`: the stabilising solution of the continuous algebraic
  Riccati equation (CARE) from the ordered real Schur form of its ``2n x 2n``
  Hamiltonian, after a power-of-two diagonal balancing of the state and
  followed by one Newton (Kleinman) step. On the pinned beams that is 3 to
  6 times cheaper than :func:`scipy.linalg.solve_continuous_are` (which works
  on the ``(2n + m)``-dimensional extended pencil with QZ) and has a smaller
  residual (the balancing matters: without it the residual on a 100-state
  beam is 1e-8 instead of 1e-16). The result is accepted only when the
  relative residual of the equation is below ``rtol`` and the closed loop
  is stable; otherwise scipy's solver is used (an indefinite ``R``,
  eigenvalues of the Hamiltonian on or near the imaginary axis).
* :class:`SylvesterSolver`: ``A X + X B = C`` for many ``A`` and ``C`` with
  the same ``B``, whose real Schur form is computed once (scipy's
  :func:`~scipy.linalg.solve_sylvester` recomputes both Schur forms on every
  call).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack

__all__ = ["CARE_RTOL", "FAST_CARE_MIN_STATES", "SylvesterSolver", "care_residual", "solve_care"]

#: Relative residual below which the Hamiltonian-Schur solution of :func:`solve_care` is accepted.
CARE_RTOL = 1e-10

#: :func:`solve_care` takes the Hamiltonian-Schur path only for more states than this.
FAST_CARE_MIN_STATES = 30


def care_residual(A: Any, B: Any, Q: Any, R: Any, X: Any, S: Any = None) -> float:
    """The relative residual of ``A'X + XA - (XB + S) R^-1 (B'X + S') + Q = 0``.

    The Frobenius norm of the left-hand side divided by the largest norm of
    its terms (``A'X``, ``(XB + S) R^-1 (B'X + S')``, ``Q``).

    Examples
    --------
    >>> import numpy as np
    >>> X = solve_care([[0.0]], [[1.0]], [[1.0]], [[1.0]])
    >>> float(X[0, 0]), care_residual([[0.0]], [[1.0]], [[1.0]], [[1.0]], X) < 1e-15
    (1.0, True)
    """
    A, B, Q, R, X = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Q, R, X))
    S = np.zeros_like(B) if S is None else np.atleast_2d(np.asarray(S, dtype=float))
    XBS = X @ B + S
    quad = XBS @ np.linalg.solve(R, XBS.T)
    AX = A.T @ X
    res = AX + AX.T - quad + Q
    scale = max(np.linalg.norm(AX), np.linalg.norm(quad), np.linalg.norm(Q), np.finfo(float).tiny)
    return float(np.linalg.norm(0.5 * (res + res.T)) / scale)


def _hamiltonian_care(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, S: np.ndarray,
                      rtol: float) -> np.ndarray | None:
    """The Hamiltonian-Schur solution, or None when it is not accurate or not stabilising."""
    n = A.shape[0]
    try:
        Rc = sla.cho_factor(R)
        # x = D x~ with the power-of-two balancing D of A (exact): X = D^-1 X~ D^-1.
        _, (d, _) = sla.matrix_balance(A, permute=False, separate=True)
        RiSt = sla.cho_solve(Rc, S.T)
        Abar = (A - B @ RiSt) / d[:, None] * d[None, :]
        Qbar = (Q - S @ RiSt) * d[:, None] * d[None, :]
        Bd = B / d[:, None]
        G = Bd @ sla.cho_solve(Rc, Bd.T)
        H = np.block([[Abar, -0.5 * (G + G.T)], [-0.5 * (Qbar + Qbar.T), -Abar.T]])
        _, Z, sdim = sla.schur(H, output="real", sort="lhp")
        if sdim != n:
            return None
        X = np.linalg.solve(Z[:n, :n].T, Z[n:, :n].T).T / d[:, None] / d[None, :]
        X = 0.5 * (X + X.T)
        if not np.all(np.isfinite(X)):
            return None
        # One Newton (Kleinman) step: (A - B K)' dX + dX (A - B K) = -residual; kept if it helps.
        K = sla.cho_solve(Rc, B.T @ X + S.T)
        XBS = X @ B + S
        res = A.T @ X + X @ A - XBS @ K + Q
        dX = sla.solve_continuous_lyapunov((A - B @ K).T, -0.5 * (res + res.T))
        Xn = X + 0.5 * (dX + dX.T)
    except (np.linalg.LinAlgError, ValueError):
        return None
    r0, r1 = care_residual(A, B, Q, R, X, S), care_residual(A, B, Q, R, Xn, S) if np.all(np.isfinite(Xn)) else np.inf
    if r1 < r0:
        X, r0 = Xn, r1
    if r0 > rtol:
        return None
    K = sla.cho_solve(Rc, B.T @ X + S.T)
    if not float(np.max(np.linalg.eigvals(A - B @ K).real)) < 0:
        return None
    return X


def solve_care(A: Any, B: Any, Q: Any, R: Any, S: Any = None, *, rtol: float = CARE_RTOL,
               min_states: int = FAST_CARE_MIN_STATES) -> np.ndarray:
    """The stabilising solution of ``A'X + XA - (XB + S) R^-1 (B'X + S') + Q = 0``.

    First by the ordered real Schur form of the Hamiltonian
    ``[[A - B R^-1 S', -B R^-1 B'], [-(Q - S R^-1 S'), -(A - B R^-1 S')']]``
    of the diagonally balanced problem (stable invariant subspace
    ``[U11; U21]``, ``X = U21 U11^-1``), refined by one Newton step. That
    solution is kept only if :func:`care_residual` is at most ``rtol`` and
    ``A - B R^-1 (B'X + S')`` is Hurwitz; otherwise (a badly scaled problem,
    eigenvalues of the Hamiltonian near the imaginary axis, an indefinite
    ``R``) the result of :func:`scipy.linalg.solve_continuous_are` is
    returned.

    Up to ``min_states`` states scipy's solver is used directly: there its
    cost is negligible, and the multimodal SQP designs on the study's small
    plants, which a different rounding of ``X`` can send to another local
    minimum, stay exactly as they were.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    Q : (n, n) array_like
        Symmetric.
    R : (m, m) array_like
        Symmetric positive definite for the fast path.
    S : (n, m) array_like, optional
        The cross term (default 0).
    rtol : float
        Accepted relative residual of the fast path (default :data:`CARE_RTOL`).
    min_states : int
        The fast path is tried only for ``n > min_states`` (default
        :data:`FAST_CARE_MIN_STATES`; 0 always tries it).

    Returns
    -------
    numpy.ndarray
        The symmetric ``X``.

    Raises
    ------
    numpy.linalg.LinAlgError, ValueError
        From scipy's solver, when no stabilising solution exists.

    Examples
    --------
    >>> import numpy as np, scipy.linalg as sla
    >>> A = np.array([[0.0, 1.0], [-2.0, -0.1]]); B = np.array([[0.0], [1.0]])
    >>> X = solve_care(A, B, np.eye(2), np.eye(1), min_states=0)
    >>> bool(np.allclose(X, sla.solve_continuous_are(A, B, np.eye(2), np.eye(1)), rtol=1e-10))
    True
    """
    A, B, Q, R = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Q, R))
    S0 = np.zeros_like(B) if S is None else np.atleast_2d(np.asarray(S, dtype=float))
    X = _hamiltonian_care(A, B, Q, R, S0, rtol) if A.shape[0] > min_states else None
    if X is not None:
        return X
    X = sla.solve_continuous_are(A, B, Q, R, s=None if S is None else S0)
    return 0.5 * (X + X.T)


class SylvesterSolver:
    """Solve ``A X + X B = C`` for many ``A`` and ``C`` and one fixed ``B``.

    The real Schur form ``B = U T U'`` is computed once. Each call computes
    the Schur form ``A = V S V'`` of the (usually small) ``A`` and solves
    ``S Y + Y T = V' C U`` with LAPACK ``dtrsyl``; ``X = V Y U'``.

    Parameters
    ----------
    B : (k, k) array_like

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> B = rng.standard_normal((5, 5)) - 6 * np.eye(5)
    >>> A = rng.standard_normal((3, 3)) - 6 * np.eye(3); C = rng.standard_normal((3, 5))
    >>> X = SylvesterSolver(B).solve(A, C)
    >>> bool(np.allclose(A @ X + X @ B, C))
    True
    """

    def __init__(self, B: Any):
        B = np.atleast_2d(np.asarray(B, dtype=float))
        if B.ndim != 2 or B.shape[0] != B.shape[1]:
            raise ValueError(f"B must be a square matrix, found shape {B.shape}")
        self.T, self.U = sla.schur(B, output="real")

    def solve(self, A: Any, C: Any) -> np.ndarray:
        """The solution ``X`` of ``A X + X B = C``.

        Raises
        ------
        ValueError
            If the shapes do not match.

        As in :func:`scipy.linalg.solve_sylvester`, nearly common eigenvalues
        of ``A`` and ``-B`` (LAPACK's perturbed solution) are not an error.
        """
        A = np.atleast_2d(np.asarray(A, dtype=float))
        C = np.atleast_2d(np.asarray(C, dtype=float))
        if A.shape[0] != A.shape[1] or C.shape != (A.shape[0], self.T.shape[0]):
            raise ValueError(f"A must be square and C must be {A.shape[0]} x {self.T.shape[0]}, "
                             f"found A {A.shape} and C {C.shape}")
        S, V = sla.schur(A, output="real")
        Y, scale, info = lapack.dtrsyl(S, self.T, V.T @ C @ self.U, trana="N", tranb="N", isgn=1)
        if info < 0:
            raise ValueError(f"LAPACK dtrsyl: argument {-info} is invalid")
        return V @ (Y / scale) @ self.U.T
