"""The KYP matrix, the feedthrough split and the exact reduction to a definite feedthrough.

The KYP matrix of a realization ``(A, B, C, D)`` and a symmetric ``P`` is

.. math::

    M(P) = \\begin{bmatrix} P A + A^T P & P B - C^T \\\\
                           B^T P - C & -(D + D^T) \\end{bmatrix}.

**Strict SPR certificate** (all feedthrough cases at once). Split the input
space with the eigenvectors of ``R = D + D^T``: ``W2`` spans its null space
(dimension ``k``) and ``W1`` the rest, with ``Lambda1 = W1^T R W1 > 0``. The
certificate is ``P > 0`` with

* ``(P B - C^T) W2 = 0`` (for ``D = 0`` this is the equality ``P B = C^T``),
* the compressed KYP matrix
  ``[[P A + A^T P, (P B - C^T) W1], [W1^T (B^T P - C), -Lambda1]] < 0``
  (for ``D = 0`` this is ``P A + A^T P < 0``; for ``D + D^T > 0`` it is the
  full strict KYP LMI ``M(P) < 0``),
* ``B W2`` of full column rank (for ``D = 0``: ``C B = B^T P B > 0``).

These conditions imply that ``A`` is Hurwitz (``P > 0`` and
``P A + A^T P < 0``), that ``G(jw) + G(jw)^H > 0`` for every finite ``w``, and
that ``G(s - eps)`` is positive real for some ``eps > 0``: ``G`` is strictly
positive real, whatever the realization (minimal or not).

**Non-strict (PR) certificate**: ``P > 0``, ``(P B - C^T) W2 = 0`` and the
compressed KYP matrix ``<= 0``. It certifies that the realization is passive
with the storage function ``x^T P x``.

**The exact reduction for D = 0** (and, more generally, for singular
``D + D'``). Let ``W2`` span the null space of ``R = D + D'`` and ``W1`` its
range (``Lambda1 = W1' R W1 > 0``); write ``B1 = B W1``, ``B2 = B W2``,
``C1 = W1' C``, ``C2 = W2' C``. Strict positive realness requires
``M2 = C2 B2`` to be symmetric positive definite (for ``D = 0``:
``CB = (CB)' > 0``). Then ``T = [B2, V]``, with ``V`` an orthonormal basis of
``ker C2``, is a state transformation with inverse
``[M2^-1 C2; V' Pi]``, ``Pi = I - B2 M2^-1 C2``. Inverting the channel
``u2 -> y2`` (relative degree one, since ``M2`` is invertible) gives, with
``v = M2^-1 y2``, the identity ``u2' y2 = d/dt (v' M2 v / 2) + z' v``, where
``z`` is the output of the reduced system ``K`` of order ``n - k``

.. math::

    A_r = V^T \\Pi A V, \\quad
    B_r = [V^T \\Pi A B_2, \\; V^T \\Pi B_1], \\quad
    C_r = \\begin{bmatrix} -C_2 A V \\\\ C_1 V \\end{bmatrix}, \\quad
    D_r = \\begin{bmatrix} -C_2 A B_2 & -C_2 B_1 \\\\ C_1 B_2 & \\Lambda_1 / 2 \\end{bmatrix},

with inputs ``(v, u1)`` and outputs ``(z, y1)``. Along every trajectory,
``x' P x = v' M2 v + eta' P_r eta`` (``eta = V' Pi x``) when ``P`` and
``P_r`` are related by

.. math::

    P = C_2^T M_2^{-1} C_2 + \\Pi^T V P_r V^T \\Pi ,

and then the KYP matrix of ``G`` (compressed to the inputs ``W1``; the
equality ``P B2 = C2'`` holds by construction) is *congruent* to the KYP
matrix of ``K`` at ``P_r``. Hence

* a KYP certificate of ``G`` (see above) exists if and only if
  ``A`` is Hurwitz, ``M2 = M2' > 0`` and ``K`` is strongly SPR:
  ``R_r = D_r + D_r' > 0`` (for ``D = 0`` this is the high-frequency
  condition ``-(CAB + (CAB)') > 0``), ``A_r`` has no eigenvalue on the
  imaginary axis (it is then Hurwitz), and the Hamiltonian of ``K`` (size
  ``2 (n - k)``) has no eigenvalue on the imaginary axis. For ``D = 0`` and
  for ``D + D' > 0`` these are the classical SPR conditions (the paper's
  Definition 2; Tao and Ioannou);
* a strict KYP matrix ``P_r`` of ``K`` lifts to a KYP certificate ``P`` of
  ``G`` by the formula above, with ``P B2 = C2'`` exactly.

(The map ``s -> 1/s`` also turns ``D = 0`` into a feedthrough ``G(0)``, but
its Hermitian part then vanishes at ``w = 0``, so the transformed problem is
not strict; the inversion above has no such point.)

The equivalence needs no minimality: a realization whose hidden modes are
all stable keeps its certificate, and a hidden mode on or to the right of
the imaginary axis makes ``A`` not Hurwitz, which is tested first.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...systems import symmetrize

__all__ = [
    "kyp_matrix",
    "FeedthroughSplit",
    "feedthrough_split",
    "symmetric_correction",
    "polish_equality",
    "SPRReduction",
    "spr_reduction",
]


def kyp_matrix(P: Any, A: Any, B: Any, C: Any, D: Any | None = None) -> np.ndarray:
    """The KYP matrix ``[[PA + A'P, PB - C'], [B'P - C, -(D + D')]]`` (numpy).

    Examples
    --------
    >>> import numpy as np
    >>> kyp_matrix(np.eye(1), [[-1.0]], [[1.0]], [[1.0]])
    array([[-2.,  0.],
           [ 0., -0.]])
    """
    P = symmetrize(np.asarray(P, dtype=float))
    A, B, C = (np.asarray(X, dtype=float) for X in (A, B, C))
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else np.asarray(D, dtype=float)
    L = symmetrize(P @ A + A.T @ P)
    E = P @ B - C.T
    return np.block([[L, E], [E.T, -(D + D.T)]])


@dataclass(frozen=True)
class FeedthroughSplit:
    """The split of the input space by the eigenvectors of ``R = D + D'``.

    Attributes
    ----------
    W1 : numpy.ndarray
        ``m x r`` orthonormal basis of the eigenvectors with eigenvalues
        treated as positive.
    W2 : numpy.ndarray
        ``m x k`` orthonormal basis of the (numerical) null space.
    eigenvalues : numpy.ndarray
        All eigenvalues of ``R``, ascending (the first ``k`` are the null ones).
    """

    W1: np.ndarray
    W2: np.ndarray
    eigenvalues: np.ndarray

    @property
    def null_dim(self) -> int:
        """``k``, the dimension of the null space of ``D + D'``."""
        return int(self.W2.shape[1])


def feedthrough_split(D: Any, null_dim: int | None = None, *, tol: float = 1e-12,
                      scale: float | None = None) -> FeedthroughSplit:
    """Split the inputs into the range and the null space of ``D + D'``.

    Parameters
    ----------
    D : array_like
        The ``m x m`` feedthrough.
    null_dim : int, optional
        Use the ``null_dim`` smallest eigenvalues as the null space. If
        omitted, the eigenvalues ``<= tol * scale`` are the null ones.
    tol : float
        Relative threshold (default 1e-12).
    scale : float, optional
        The reference gain (default ``max(||D + D'||_2, 1)``).

    Examples
    --------
    >>> split = feedthrough_split([[1.0, 0.0], [0.0, 0.0]])
    >>> split.null_dim, split.W2.ravel().tolist()
    (1, [0.0, 1.0])
    """
    D = np.asarray(D, dtype=float)
    R = D + D.T
    lam, W = np.linalg.eigh(R)
    if null_dim is None:
        ref = max(float(np.linalg.norm(R, 2)), 1.0) if scale is None else float(scale)
        null_dim = int(np.sum(lam <= tol * ref))
    k = int(null_dim)
    return FeedthroughSplit(W[:, k:], W[:, :k], lam)


def symmetric_correction(P: Any, B: Any, C: Any, W2: Any | None = None) -> np.ndarray:
    """Return the symmetric ``P`` nearest to ``P`` (Frobenius) with ``(P B - C') W2 = 0``.

    With ``B2 = B W2`` and ``C2 = W2' C`` the correction ``Delta`` is the
    minimum-norm symmetric solution of ``Delta B2 = P B2 - C2'``, in the
    least-squares sense: with a thin SVD ``B2 = U diag(s) V'`` on its
    numerical range (``B2`` may have more columns than rows, or lower rank),
    ``Delta U = F = E V diag(s)^-1`` (``E = P B2 - C2'``) and the symmetric
    part of ``U' F`` is used, which is exact when ``C2 B2`` is symmetric. It is used to polish a solver's ``P`` so that
    the equality holds to rounding error.

    Examples
    --------
    >>> import numpy as np
    >>> P = symmetric_correction(np.eye(2), np.array([[1.0], [0.0]]), np.array([[2.0, 0.5]]))
    >>> (P @ np.array([[1.0], [0.0]])).ravel().tolist()
    [2.0, 0.5]
    """
    P = symmetrize(np.asarray(P, dtype=float))
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    if W2 is not None:
        W2 = np.asarray(W2, dtype=float)
        B, C = B @ W2, W2.T @ C
    if B.shape[1] == 0:
        return P
    E = P @ B - C.T
    # B = U diag(sv) V' on its numerical range (an SVD, not a QR: B2 may have more columns than rows, or lower rank,
    # when D + D' has a null space wider than the state); Delta U = F = E V diag(sv)^-1 in the least-squares sense
    U, sv, Vt = np.linalg.svd(B, full_matrices=False)
    if not sv.size or sv[0] == 0.0:
        return P
    r = int(np.sum(sv > 1e-14 * sv[0]))
    U, F = U[:, :r], (E @ Vt[:r].T) / sv[:r]
    S = symmetrize(U.T @ F)
    G = F - U @ (U.T @ F)                      # (I - U U') F
    Delta = U @ S @ U.T + G @ U.T + U @ G.T
    return symmetrize(P - Delta)


def polish_equality(P: Any, sys: Any, null_dim: int) -> np.ndarray:
    """``P`` polished so that ``(P B - C') W2 = 0`` on the ``null_dim``-dimensional null space of ``D + D'``.

    :func:`symmetric_correction` with ``W2`` from :func:`feedthrough_split`
    of ``sys.D``; ``P`` itself (as an array) when ``null_dim`` is 0.

    Examples
    --------
    >>> from lmispr.systems import as_statespace_data
    >>> s = as_statespace_data(([[-1.0]], [[1.0]], [[2.0]]))
    >>> polish_equality(np.array([[1.5]]), s, 1).tolist()
    [[2.0]]
    """
    P = np.asarray(P, dtype=float)
    if not null_dim or not P.size:
        return P
    return symmetric_correction(P, sys.B, sys.C, feedthrough_split(sys.D, null_dim).W2)


@dataclass(frozen=True)
class SPRReduction:
    """The exact reduction of a realization to a system with ``D_r + D_r' > 0``.

    See the module docstring for the formulas. ``k = 0`` (``D + D' > 0``)
    gives ``K = (A, B W1, W1' C, Lambda1 / 2)``.

    Attributes
    ----------
    A_r, B_r, C_r, D_r : numpy.ndarray
        The reduced system ``K`` (order ``n - k``).
    W1, W2 : numpy.ndarray
        The range and null-space bases of ``D + D'``.
    M2 : numpy.ndarray
        ``C2 B2`` (symmetrised).
    V : numpy.ndarray
        Orthonormal basis of ``ker C2`` (``n x (n - k)``).
    VtPi : numpy.ndarray
        ``V' Pi`` (``(n - k) x n``).
    C2 : numpy.ndarray
        ``W2' C``.
    """

    A_r: np.ndarray
    B_r: np.ndarray
    C_r: np.ndarray
    D_r: np.ndarray
    W1: np.ndarray
    W2: np.ndarray
    M2: np.ndarray
    V: np.ndarray
    VtPi: np.ndarray
    C2: np.ndarray

    @property
    def null_dim(self) -> int:
        """``k``, the dimension of the null space of ``D + D'``."""
        return int(self.W2.shape[1])

    def lift(self, P_r: np.ndarray) -> np.ndarray:
        """Lift a KYP matrix of the reduced system to one of the original.

        ``P = C2' M2^-1 C2 + (V' Pi)' P_r (V' Pi)``.
        """
        P = self.VtPi.T @ symmetrize(P_r) @ self.VtPi if self.VtPi.shape[0] else 0.0
        if self.null_dim:
            P = P + self.C2.T @ np.linalg.solve(self.M2, self.C2)
        return symmetrize(np.asarray(P, dtype=float))


def spr_reduction(A: Any, B: Any, C: Any, D: Any, null_dim: int | None = None,
                  feedthrough_tol: float = 1e-12) -> SPRReduction:
    """Build the exact reduction of the module docstring.

    ``M2 = C2 B2`` must be invertible (it is symmetric positive definite for
    every SPR system); no check is made here.

    Examples
    --------
    >>> import numpy as np
    >>> red = spr_reduction(np.diag([-1.0, -2.0]), [[1.0], [1.0]], [[1.0, 1.0]], [[0.0]])
    >>> red.A_r.shape, float(red.D_r[0, 0])
    ((1, 1), 3.0)
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    D = np.asarray(D, dtype=float)
    n = A.shape[0]
    sp = feedthrough_split(D, null_dim, tol=feedthrough_tol)
    W1, W2 = sp.W1, sp.W2
    L1 = np.diag(sp.eigenvalues[sp.null_dim:])
    k = sp.null_dim
    B1, B2 = B @ W1, B @ W2
    C1, C2 = W1.T @ C, W2.T @ C
    if k == 0:
        return SPRReduction(A.copy(), B1, C1, L1 / 2.0, W1, W2, np.zeros((0, 0)), np.eye(n), np.eye(n), C2)
    M2 = symmetrize(C2 @ B2)
    Q, _ = np.linalg.qr(C2.T, mode="complete")
    V = Q[:, k:]
    X = np.linalg.solve(M2, C2)
    VtPi = V.T - (V.T @ B2) @ X
    AV = A @ V
    AB2 = A @ B2
    A_r = VtPi @ AV
    B_r = np.hstack([VtPi @ AB2, VtPi @ B1])
    C_r = np.vstack([-(C2 @ AV), C1 @ V])
    D_r = np.block([[-(C2 @ AB2), -(C2 @ B1)], [C1 @ B2, L1 / 2.0]])
    return SPRReduction(A_r, B_r, C_r, D_r, W1, W2, M2, V, VtPi, C2)
