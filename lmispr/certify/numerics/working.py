"""The working realization: a well-conditioned realization of the same transfer matrix, and its similarity.

Certification does not depend on the coordinates the system is given in:
every test and every certificate is computed in a *working realization*
``(A_w, B_w, C_w, D) = (T^-1 A T, T^-1 B, C T, D)``, recorded together with
the similarity ``T``.

**The modal form** (``kind = "modal"``). ``A`` is diagonalised by LAPACK's
``geev`` (real Schur form, then the eigenvectors of the quasi-triangular
factor): ``A T = T A_w`` with ``A_w`` real block diagonal, one block
``[[sigma, omega], [-omega, sigma]]`` per complex pair
``sigma +- j omega`` and a ``1 x 1`` block per real eigenvalue. ``A_w`` is
a normal matrix, so frequency responses, the Hamiltonian and the Riccati
equation of the working realization are as well conditioned as the transfer
matrix allows; the ill-conditioning of the given coordinates moves into
``T``. Each block is scaled so that its rows of ``B_w`` and its columns of
``C_w`` have equal norms (for a collocated structure this makes
``B_w = C_w'`` mode by mode, and the KYP matrix nearly the identity). The
same decomposition gives, for every eigenvalue of ``A``, the first-order
error bound ``||(T^-1)_k|| ||A T_k - T_k Lambda_k||`` (the left-basis norm
times the residual of its block, plus the rounding of that residual), used by
the stability decisions of :mod:`lmispr.certify.numerics.conditions`.

**The given coordinates** (``kind = "given"``, ``T = I``) are used when the
eigenvector basis is numerically singular (condition above
:data:`MODAL_COND_MAX`, or a defective eigenvalue).

**Clusters.** Eigenvalues that are not resolvably distinct (they differ by
less than ten times their error bounds) have undetermined eigenvectors, but
a determined invariant subspace: each such cluster gets one dense block of
``A_w``, on an orthonormal basis of the span of its eigenvectors (the
eigenvalue bound is then multiplied by the condition of the block's own
eigenvector basis). A cluster whose eigenvectors are numerically dependent
(a defective eigenvalue, as the triple pole of a Ritz controller) makes the
given coordinates the working realization.

:func:`similarity_residuals` measures ``A T - T A_w``, ``T B_w - B`` and
``C T - C_w`` relative to the magnitudes of the summed terms (so a value of
order ``n eps`` means "similar to rounding error"); :meth:`Certificate.verify`
re-checks them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sla

from ...systems import StateSpaceData, symmetrize
from .decisions import EPS, gamma, norm_bound

__all__ = ["WorkingRealization", "working_realization", "similarity_residuals", "similarity_tolerance", "MODAL_COND_MAX"]

#: The largest condition number ``||T|| ||T^-1||`` accepted for the modal working realization.
MODAL_COND_MAX = 1e12


@dataclass(frozen=True)
class WorkingRealization:
    """A realization ``system = (T^-1 A T, T^-1 B, C T, D)`` of the given one, and its similarity.

    Attributes
    ----------
    system : StateSpaceData
        The working realization.
    T, Ti : numpy.ndarray
        The similarity ``x = T x_w`` and its computed inverse.
    kind : str
        ``"modal"`` or ``"given"`` (see the module docstring).
    eigenvalues : numpy.ndarray
        The eigenvalues of ``A`` (complex, ``n``).
    eigenvalue_bounds : numpy.ndarray
        First-order bounds on their errors.
    cond : float
        An upper bound of ``||T||_2 ||T^-1||_2`` (from ``sqrt(||.||_1 ||.||_inf)``; 1 for ``"given"``).
    """

    system: StateSpaceData
    T: np.ndarray
    Ti: np.ndarray
    kind: str
    eigenvalues: np.ndarray
    eigenvalue_bounds: np.ndarray
    cond: float
    residual_norms: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    trivial: bool = False
    residual: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)
    blocks: tuple[tuple[int, int], ...] = ()

    def perturbation_along(self, left: np.ndarray, right: np.ndarray) -> float:
        """A first-order bound on ``|l^H F_A r|``, ``F_A = T^-1 (A T - T A_w)``: the similarity error seen by a mode.

        ``left`` and ``right`` are vectors of the working coordinates (for
        example the left and right eigenvectors of a quantity derived from
        ``A_w``); the bound is ``|l^H T^-1 R r| + ||l|| ||T^-1 Rmag |r| ||``
        with the computed residual ``R`` and the rounding bound ``Rmag`` of
        forming it. Zero for the given coordinates.
        """
        if self.identity or self.residual is None:
            return 0.0
        R, Rmag = self.residual
        r = np.asarray(right)
        lt = np.asarray(left).conj() @ self.Ti
        return float(abs(lt @ (R @ r)) + np.linalg.norm(left) * np.linalg.norm(self.Ti @ (Rmag @ np.abs(r))))

    def perturbation_along_many(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """:meth:`perturbation_along` for the columns of ``left`` and ``right`` at once (level-3 BLAS)."""
        k = np.asarray(right).shape[1] if np.ndim(right) == 2 else 0
        if self.identity or self.residual is None or k == 0:
            return np.zeros(k)
        R, Rmag = self.residual
        Lt = np.asarray(left).conj().T @ self.Ti                 # k x n
        Rr = R @ np.asarray(right)                              # n x k
        first = np.abs(np.einsum("ij,ji->i", Lt, Rr))
        second = np.linalg.norm(left, axis=0) * np.linalg.norm(self.Ti @ (Rmag @ np.abs(right)), axis=0)
        return first + second

    @property
    def identity(self) -> bool:
        """Whether ``T = I``: the working realization is the given one."""
        return self.trivial or self.kind == "given"

    def restrict(self, system: StateSpaceData, index: Any = None) -> "WorkingRealization":
        """The working realization of a system that already is in working coordinates (``T = I``).

        ``system`` shares the state matrix of this working realization (or its
        principal part ``index``, a union of whole blocks), so its
        eigenvalues and their bounds carry over.
        """
        n = system.nstates
        idx = slice(None) if index is None else index
        eye = np.eye(n)
        blocks = self.blocks
        if index is not None and blocks:
            pos = {int(j): p for p, j in enumerate(np.asarray(index))}
            blocks = tuple((pos[i0], k) for i0, k in blocks if i0 in pos)
        return WorkingRealization(system, eye, eye, self.kind, self.eigenvalues[idx], self.eigenvalue_bounds[idx],
                                  1.0, trivial=True, blocks=blocks)

    def transfer_bound(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """An elementwise bound on ``G(s) - G_w(s)`` from the similarity residuals (first order).

        ``X = (s I - A_w)^-1 B_w`` and ``Y^H = C_w (s I - A_w)^-1`` in the
        working coordinates. With ``E_A = A T - T A_w``, ``E_B = T B_w - B``
        and ``E_C = C T - C_w``, ``G - G_w = E_C X + Y_g^H (E_A X - E_B)``
        with ``Y_g^H = C (s I - A)^-1 ~ Y^H T^-1``, so entry ``(i, j)`` is at
        most ``r_C ||x_j|| + ||T^-1|| ||y_i|| (r_A ||x_j|| + r_B)``; zero for
        the given coordinates.
        """
        if self.identity:
            return np.zeros((Y.shape[1], X.shape[1]))
        rA, rB, rC, nTi = self.residual_norms
        nx = np.linalg.norm(X, axis=0)
        ny = np.linalg.norm(Y, axis=0)
        return rC * np.ones_like(ny)[:, None] * nx[None, :] + nTi * ny[:, None] * (rA * nx[None, :] + rB)

    def P_to_given(self, P_w: np.ndarray) -> np.ndarray:
        """``T^-T P_w T^-1``: a KYP matrix of the working realization in the given coordinates."""
        if self.identity:
            return symmetrize(P_w)
        return symmetrize(self.Ti.T @ symmetrize(P_w) @ self.Ti)


def _real_basis(lam: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int]]] | None:
    """The real eigenvector basis of ``geev`` output, the block-diagonal ``A_w`` and the blocks."""
    n = lam.size
    T = np.empty((n, n))
    Aw = np.zeros((n, n))
    blocks: list[tuple[int, int]] = []
    i = 0
    while i < n:
        if lam[i].imag == 0.0:
            T[:, i] = V[:, i].real
            Aw[i, i] = lam[i].real
            blocks.append((i, 1))
            i += 1
        elif i + 1 < n and lam[i].imag > 0 and lam[i + 1] == np.conj(lam[i]):
            T[:, i], T[:, i + 1] = V[:, i].real, V[:, i].imag
            s, w = lam[i].real, lam[i].imag
            Aw[i:i + 2, i:i + 2] = [[s, w], [-w, s]]
            blocks.append((i, 2))
            i += 2
        else:
            return None
    return T, Aw, blocks


#: Up to this order the residual ``A T - T A_w`` is computed in extended precision (``numpy.longdouble``):
#: one ``n^3`` product without BLAS (about 0.3 s at ``n = 400`` on a quiet core). Raised from 150 to 400 for
#: FE structures in physical coordinates (issue 22): there the double-precision LAPACK estimate
#: ``eps ||A|| kappa_k`` (``||A|| ~ 3e10``) merges every mode of a 400-state beam into one cluster, while the
#: extended-precision residual bounds the slowest mode to ``3e-4`` relative and keeps all 200 blocks.
EXTENDED_MAX_N = 400


def _times_blocks(T: np.ndarray, Aw: np.ndarray, blocks: Any) -> np.ndarray:
    """``T @ A_w`` for a block-diagonal ``A_w``, block by block (``O(n^2)`` for blocks of size 1 and 2)."""
    out = np.empty_like(T)
    one = np.array([i0 for i0, k in blocks if k == 1], dtype=int)
    two = np.array([i0 for i0, k in blocks if k == 2], dtype=int)
    if one.size:                              # vectorised over the 1 x 1 and 2 x 2 blocks
        out[:, one] = T[:, one] * Aw[one, one][None, :]
    if two.size:
        t0, t1 = T[:, two], T[:, two + 1]
        out[:, two] = t0 * Aw[two, two][None, :] + t1 * Aw[two + 1, two][None, :]
        out[:, two + 1] = t0 * Aw[two, two + 1][None, :] + t1 * Aw[two + 1, two + 1][None, :]
    for i0, k in blocks:
        if k > 2:
            out[:, i0:i0 + k] = T[:, i0:i0 + k] @ Aw[i0:i0 + k, i0:i0 + k]
    return out


def _residual(A: np.ndarray, T: np.ndarray, Aw: np.ndarray, blocks: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """``R = A T - T A_w`` and an elementwise bound on the rounding error of computing it.

    For ``n <= EXTENDED_MAX_N`` the products are formed in ``numpy.longdouble``
    (64-bit significand on x86), so the bound is that much smaller than the
    residual itself and the eigenvalue bounds reflect the accuracy of the
    decomposition, not of the check; elsewhere (or where ``longdouble`` is
    double) in double precision with ``gamma_(n+2)``.
    """
    n = A.shape[0]
    aT = np.abs(T)
    mag = np.abs(A) @ aT + (_times_blocks(aT, np.abs(Aw), blocks) if blocks else aT @ np.abs(Aw))
    ld = np.longdouble
    if n <= EXTENDED_MAX_N and np.finfo(ld).eps < EPS:
        Tl = T.astype(ld)
        Rl = A.astype(ld) @ Tl - (_times_blocks(Tl, Aw.astype(ld), blocks) if blocks else Tl @ Aw.astype(ld))
        R = Rl.astype(float)
        k = (n + 2) * float(np.finfo(ld).eps)
        return R, (k / (1.0 - k)) * mag + EPS * np.abs(R)
    return A @ T - (_times_blocks(T, Aw, blocks) if blocks else T @ Aw), gamma(n + 2) * mag


def _eigenvalue_bounds(A: np.ndarray, T: np.ndarray, Ti: np.ndarray, Aw: np.ndarray, blocks: list[tuple[int, int]],
                       R: np.ndarray, Rmag: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, float]:
    """Error estimates of the eigenvalues of ``A`` as those of ``A_w`` per block, and ``r_A``.

    ``A = T (A_w + F) T^-1`` with ``F = T^-1 R``. A posteriori, the
    eigenvalues of block ``k`` move by about ``||F_kk||`` (the diagonal
    block, computed) plus the rounding of ``R`` seen through the block's left
    basis, ``||(T^-1)_k|| ||Rmag_k||``, plus the second-order coupling
    ``||F_k,rest|| ||F_rest,k|| / gap_k`` to the other blocks. That needs
    ``R`` below its rounding noise, which holds when it is computed in
    extended precision (:data:`EXTENDED_MAX_N`). Beyond that order, where
    ``R`` computed in double is noise for ill-conditioned coordinates, the
    LAPACK approximate bound ``eps ||A||_1 kappa_k`` is used instead, with
    ``kappa_k = ||(T^-1)_k|| ||T_k||`` (LAPACK Users' Guide, the error bounds
    of ``xGEEV``). A cluster block multiplies the first-order part by the
    condition of its own eigenvector basis. These are first-order estimates,
    not enclosures.
    """
    n = A.shape[0]
    extended = n <= EXTENDED_MAX_N and np.finfo(np.longdouble).eps < EPS
    F = Ti @ R if extended else None
    nA1 = float(np.abs(A).sum(axis=0).max()) if n else 0.0
    rows = np.sqrt(np.einsum("ij,ij->i", Ti, Ti))          # Frobenius norms of the left basis, per block below
    cols = np.sqrt(np.einsum("ij,ij->j", T, T))
    out = np.empty(n)
    for i0, k in blocks:
        sl = slice(i0, i0 + k)
        left = float(np.sqrt(np.sum(rows[sl] ** 2)))
        kappa = 1.0
        if k > 2:            # a cluster block: the condition of its own eigenvector basis
            _, Vc = np.linalg.eig(Aw[sl, sl])
            kappa = float(np.linalg.cond(Vc)) if np.all(np.isfinite(Vc)) else np.inf
        if not extended:
            out[sl] = kappa * EPS * nA1 * left * float(np.sqrt(np.sum(cols[sl] ** 2)))
            continue
        first = float(np.linalg.norm(F[sl, sl], 2)) + left * norm_bound(Rmag[:, sl])
        rest = np.ones(n, dtype=bool)
        rest[sl] = False
        second = 0.0
        if np.any(rest):
            gap = float(np.min(np.abs(lam[sl][:, None] - lam[rest][None, :])))
            coupling = float(np.linalg.norm(F[sl][:, rest], 2) * np.linalg.norm(F[rest][:, sl], 2))
            second = coupling / gap if gap > 0 else np.inf
        out[sl] = kappa * first + second
    return out, norm_bound(R) + norm_bound(Rmag)


def _parallel(T: np.ndarray, b1: tuple[int, int], b2: tuple[int, int], tol: float = 1e-3,
              bases: dict[tuple[int, int], np.ndarray] | None = None) -> bool:
    """Whether the eigenvector spans of two blocks are nearly parallel (smallest principal angle below ``tol``).

    ``bases`` caches the orthonormal basis of each block's span (one QR per block, not per pair).
    """
    def basis(b: tuple[int, int]) -> np.ndarray:
        if bases is not None and b in bases:
            return bases[b]
        Q = np.linalg.qr(T[:, b[0]:b[0] + b[1]])[0]
        if bases is not None:
            bases[b] = Q
        return Q

    cos = float(np.linalg.svd(basis(b1).T @ basis(b2), compute_uv=False)[0])
    return cos > np.sqrt(max(1.0 - tol * tol, 0.0))


def _parallel_pairs(T: np.ndarray, blocks: list[tuple[int, int]], b1: np.ndarray, b2: np.ndarray,
                    tol: float = 1e-3) -> np.ndarray:
    """:func:`_parallel` for many pairs of blocks at once (one batched QR per block size, chunked products)."""
    n = T.shape[0]
    used = np.unique(np.concatenate([b1, b2]))
    kmax = max(blocks[int(b)][1] for b in used)
    Q = np.zeros((used.size, n, kmax))
    for k in {blocks[int(b)][1] for b in used}:
        sel = np.array([i for i, b in enumerate(used) if blocks[int(b)][1] == k])
        cols = np.array([blocks[int(used[i])][0] for i in sel])[:, None] + np.arange(k)[None, :]
        Q[sel, :, :k] = np.linalg.qr(np.transpose(T[:, cols], (1, 0, 2)))[0]
    pos = np.searchsorted(used, np.arange(len(blocks)))
    p1, p2 = pos[b1], pos[b2]
    lim = np.sqrt(max(1.0 - tol * tol, 0.0))
    if (used.size * kmax) ** 2 <= 25_000_000:            # all products at once: one Gram matrix (<= 200 MB)
        Qf = np.transpose(Q, (1, 0, 2)).reshape(n, -1)
        G = (Qf.T @ Qf).reshape(used.size, kmax, used.size, kmax)
        M = G[p1[:, None, None], np.arange(kmax)[None, :, None], p2[:, None, None], np.arange(kmax)[None, None, :]]
        return np.linalg.svd(M, compute_uv=False)[:, 0] > lim
    out = np.empty(b1.size, dtype=bool)
    step = max(1, 2_000_000 // (n * kmax))
    for s0 in range(0, b1.size, step):
        M = np.einsum("pnk,pnl->pkl", Q[p1[s0:s0 + step]], Q[p2[s0:s0 + step]])
        out[s0:s0 + step] = np.linalg.svd(M, compute_uv=False)[:, 0] > lim
    return out


def _clusters(lam: np.ndarray, bounds: np.ndarray, blocks: list[tuple[int, int]],
              T: np.ndarray | None = None) -> list[list[int]]:
    """Groups of blocks whose eigenvalues are not resolvably distinct, by union-find.

    Two eigenvalues are distinct when they differ by more than ten times
    the sum of their bounds and by more than ``10 eps^(1/3)`` relative, and,
    when they are within 5 % of each other, their eigenvectors are not
    nearly parallel: a defective eigenvalue of multiplicity ``k`` is computed
    as ``k`` copies about ``eps^(1/k)`` apart, each with a small residual and
    nearly the same eigenvector.
    """
    owner = np.empty(lam.size, dtype=int)
    for b, (i0, k) in enumerate(blocks):
        owner[i0:i0 + k] = b
    parent = list(range(len(blocks)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    gap = np.abs(lam[:, None] - lam[None, :])
    # resolvably distinct, and not a split defective eigenvalue (whose computed copies lie
    # about eps^(1/k) apart and look accurate to first order, which they are not)
    size = np.maximum(np.abs(lam[:, None]), np.abs(lam[None, :]))
    lim = np.maximum(10.0 * (bounds[:, None] + bounds[None, :]), 10.0 * EPS ** (1.0 / 3.0) * size)
    close = gap <= lim
    if T is not None:
        ii, jj = np.nonzero(np.triu((gap <= 0.05 * size) & ~close, 1))
        keep = owner[ii] != owner[jj]
        ii, jj = ii[keep], jj[keep]
        if ii.size:
            par = _parallel_pairs(T, blocks, owner[ii], owner[jj])
            close[ii[par], jj[par]] = True
    for i, j in zip(*np.nonzero(np.triu(close, 1))):
        a, b = find(int(owner[i])), find(int(owner[j]))
        if a != b:
            parent[a] = b
    groups: dict[int, list[int]] = {}
    for b in range(len(blocks)):
        groups.setdefault(find(b), []).append(b)
    return sorted(groups.values(), key=lambda g: blocks[g[0]][0])


def _merge_clusters(A: np.ndarray, B: np.ndarray, C: np.ndarray, T: np.ndarray, Aw: np.ndarray,
                    blocks: list[tuple[int, int]], clusters: list[list[int]], lam: np.ndarray):
    """Replace each cluster's eigenvectors by an orthonormal basis of their span; its block of ``A_w`` is dense.

    The states are permuted so that every cluster is contiguous. None when a
    cluster's eigenvectors are numerically dependent (a defective
    eigenvalue), whose span is then not determined.
    """
    cols: list[int] = []
    new_blocks: list[tuple[int, int]] = []
    for cl in clusters:
        idx = [j for b in cl for j in range(blocks[b][0], blocks[b][0] + blocks[b][1])]
        new_blocks.append((len(cols), len(idx)))
        cols.extend(idx)
    T2 = T[:, cols].copy()
    for (i0, k), cl in zip(new_blocks, clusters):
        if len(cl) == 1:
            continue
        Q, Rq = np.linalg.qr(T2[:, i0:i0 + k])
        d = np.abs(np.diag(Rq))
        if d.min() <= 1e-8 * d.max():
            return None
        T2[:, i0:i0 + k] = Q * np.sqrt(k)
    try:
        Ti2 = np.linalg.inv(T2)
    except np.linalg.LinAlgError:
        return None
    Aw2 = np.zeros_like(Aw)
    lam2 = np.empty(A.shape[0], dtype=complex)
    for (i0, k), cl in zip(new_blocks, clusters):
        sl = slice(i0, i0 + k)
        if len(cl) == 1:
            src = blocks[cl[0]][0]
            Aw2[sl, sl] = Aw[src:src + k, src:src + k]
            lam2[sl] = lam[src:src + k]
        else:
            Aw2[sl, sl] = Ti2[sl] @ A @ T2[:, sl]
            lam2[sl] = np.linalg.eigvals(Aw2[sl, sl])
        _balance_block(T2, Ti2, B, C, sl)
    return T2, Ti2, Aw2, new_blocks, lam2


def _balance_block(T: np.ndarray, Ti: np.ndarray, B: np.ndarray, C: np.ndarray, sl: slice) -> None:
    """Scale one block's columns of ``T`` (rows of ``T^-1``) so that its ``B_w`` rows and ``C_w`` columns match."""
    nb = float(np.linalg.norm(Ti[sl] @ B))
    nc = float(np.linalg.norm(C @ T[:, sl]))
    s = np.sqrt(nc / nb) if nb > 0 and nc > 0 else 1.0
    if np.isfinite(s) and s > 0:
        T[:, sl] /= s
        Ti[sl] *= s


def _given(data: StateSpaceData, lam: np.ndarray, bounds: np.ndarray) -> WorkingRealization:
    n = data.nstates
    eye = np.eye(n)
    return WorkingRealization(data, eye, eye, "given", lam, bounds, 1.0, trivial=True)


def _schur_bounds(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues with condition-number bounds from left and right eigenvectors (no modal form)."""
    lam, Y, X = sla.eig(A, left=True, right=True)
    den = np.abs(np.einsum("ij,ij->j", Y.conj(), X))
    kappa = np.linalg.norm(X, axis=0) * np.linalg.norm(Y, axis=0) / np.maximum(den, 1e-300)
    return lam, gamma(4 * A.shape[0]) * norm_bound(A) * np.where(den > 0, kappa, np.inf)


def working_realization(data: StateSpaceData, *, modal: bool = True) -> WorkingRealization:
    """The working realization of ``data`` (see the module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> from lmispr.systems import as_statespace_data
    >>> T = np.array([[1.0, 1e3], [0.0, 1.0]])
    >>> A0 = np.array([[-1.0, 2.0], [-2.0, -1.0]])
    >>> d = as_statespace_data((np.linalg.solve(T, A0 @ T), np.linalg.solve(T, [[1.0], [1.0]]), [[1.0, 1.0]] @ T))
    >>> w = working_realization(d)
    >>> w.kind, bool(np.allclose(np.abs(w.system.A), [[1.0, 2.0], [2.0, 1.0]]))
    ('modal', True)
    >>> bool(max(similarity_residuals(d, w.system, w.T).values()) < 1e-14)
    True
    """
    A, B, C = data.A, data.B, data.C
    n = A.shape[0]
    if n == 0:
        return _given(data, np.zeros(0, dtype=complex), np.zeros(0))
    try:
        lam, V = sla.eig(A)
    except (np.linalg.LinAlgError, ValueError):
        return _given(data, np.full(n, np.nan + 0j), np.full(n, np.inf))
    built = _real_basis(lam, V) if modal and np.all(np.isfinite(V)) else None
    if built is None:
        return _given(data, *_schur_bounds(A))
    T, Aw, blocks = built
    # normalise each block, then balance its rows of B_w against its columns of C_w
    for i0, k in blocks:
        sl = slice(i0, i0 + k)
        nrm = float(np.linalg.norm(T[:, sl]))
        T[:, sl] *= np.sqrt(k) / nrm if nrm > 0 else 1.0
    try:
        Ti = np.linalg.inv(T)
    except np.linalg.LinAlgError:
        return _given(data, *_schur_bounds(A))
    for i0, k in blocks:
        _balance_block(T, Ti, B, C, slice(i0, i0 + k))
    nTi = norm_bound(Ti)                      # upper bounds of the 2-norms, O(n^2)
    cond = norm_bound(T) * nTi
    if not np.isfinite(cond) or cond > MODAL_COND_MAX:
        return _given(data, *_schur_bounds(A))
    R, Rmag = _residual(A, T, Aw, blocks)
    bounds, rA = _eigenvalue_bounds(A, T, Ti, Aw, blocks, R, Rmag, lam)
    clusters = _clusters(lam, bounds, blocks, T)
    if len(clusters) < len(blocks):
        merged = _merge_clusters(A, B, C, T, Aw, blocks, clusters, lam)
        if merged is None:
            return _given(data, *_schur_bounds(A))
        T, Ti, Aw, blocks, lam = merged
        nTi = norm_bound(Ti)
        cond = norm_bound(T) * nTi
        if not np.isfinite(cond) or cond > MODAL_COND_MAX:
            return _given(data, *_schur_bounds(A))
        R, Rmag = _residual(A, T, Aw, blocks)
        bounds, rA = _eigenvalue_bounds(A, T, Ti, Aw, blocks, R, Rmag, lam)
    Bw, Cw = np.linalg.solve(T, B), C @ T         # a solve: its residual T B_w - B is at rounding level
    aT = np.abs(T)
    rB = norm_bound(T @ Bw - B) + norm_bound(gamma(n + 1) * (aT @ np.abs(Bw) + np.abs(B)))
    rC = norm_bound(gamma(n) * (np.abs(C) @ aT))
    ws = StateSpaceData(np.ascontiguousarray(Aw), np.ascontiguousarray(Bw), np.ascontiguousarray(Cw), data.D.copy())
    return WorkingRealization(ws, T, Ti, "modal", lam, bounds, cond, (rA, rB, rC, nTi), residual=(R, Rmag),
                              blocks=tuple(blocks))


def similarity_residuals(given: StateSpaceData, working: StateSpaceData, T: Any) -> dict[str, float]:
    """Relative residuals of ``A T = T A_w``, ``T B_w = B``, ``C T = C_w`` and ``D_w = D``.

    Each is ``||residual||_F`` over ``||magnitude||_F``, where the magnitude is
    the sum of the absolute values of the terms (for example
    ``|A| |T| + |T| |A_w|``): a value of order ``n eps`` means equality up to
    rounding error.

    Examples
    --------
    >>> import numpy as np
    >>> g = StateSpaceData(-np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1)))
    >>> similarity_residuals(g, g, np.eye(2))
    {'A': 0.0, 'B': 0.0, 'C': 0.0, 'D': 0.0}
    """
    T = np.asarray(T, dtype=float)
    A, B, C, D = given.A, given.B, given.C, given.D
    Aw, Bw, Cw, Dw = working.A, working.B, working.C, working.D
    if T.shape != (A.shape[0], Aw.shape[0]) or Bw.shape != B.shape or Cw.shape != C.shape or Dw.shape != D.shape:
        return {"A": np.inf, "B": np.inf, "C": np.inf, "D": np.inf}

    def rel(res: np.ndarray, mag: np.ndarray) -> float:
        r = float(np.linalg.norm(res))
        if r == 0.0:
            return 0.0
        m = float(np.linalg.norm(mag))
        return r / m if m > 0 else np.inf

    aT = np.abs(T)
    return {"A": rel(A @ T - T @ Aw, np.abs(A) @ aT + aT @ np.abs(Aw)),
            "B": rel(T @ Bw - B, aT @ np.abs(Bw) + np.abs(B)),
            "C": rel(C @ T - Cw, np.abs(C) @ aT + np.abs(Cw)),
            "D": rel(Dw - D, np.abs(D) + np.abs(Dw))}


def similarity_tolerance(n: int) -> float:
    """The largest relative similarity residual accepted: ``100 gamma_(n+2)`` (rounding level).

    Examples
    --------
    >>> bool(similarity_tolerance(10) < 1e-12)
    True
    """
    return 100.0 * gamma(n + 2) + 1e3 * EPS
