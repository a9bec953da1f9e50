"""The stable invariant subspace of the Hamiltonian from its eigenvalues, for a block-diagonal ``A``.

The Riccati certificate of :mod:`lmispr.certify.continuous.riccati` needs a
basis ``[U1; U2]`` of the stable invariant subspace of the Hamiltonian ``H``
and the matrix ``T11`` with ``H [U1; U2] = [U1; U2] T11``. The ordered real
Schur form gives both, at about 2.5 times the cost of the eigenvalues of
``H`` alone (``n = 1000``: 6.6 s against 2.7 s, one thread). When the
working realization is modal (``A`` block diagonal, see
:mod:`lmispr.certify.numerics.working`) the eigenvectors follow from the
eigenvalues in ``O(n^2 m^2)`` operations:

* a stable eigenvalue ``lambda`` of ``H`` is a zero of the Hermitian part
  ``Phi(s) = D + D' + C (s I - A)^-1 B - B' (s I + A')^-1 C'``; with ``w``
  a null vector of the ``m x m`` matrix ``Phi(lambda)``, the vectors
  ``x1 = (lambda I - A)^-1 B w`` and ``x2 = (lambda I + A')^-1 C' w`` satisfy
  ``x2 = P x1`` for the KYP solution ``P`` whose spectral factor vanishes at
  ``lambda`` (``A' P + P A = -L' L``, ``P B - C' = -L' W``: then
  ``(lambda I + A') P x1 = C' w - L' (W w + L x1)`` and
  ``W w + L x1 = 0``);
* in the coordinates of the exact reduction
  (:mod:`lmispr.certify.numerics.reduction`) that is
  ``U1 = V' Pi x1`` and ``U2 = -V' x2`` (the reduced Riccati solution is
  ``X_r = -P_r``, and ``V' Pi' V = I``, ``V' C2' = 0``);
* a complex pair ``a +- j b`` contributes the columns ``Re x``, ``Im x`` and
  the block ``[[a, b], [-b, a]]`` of ``T11``, a real eigenvalue one column.

The blocks of ``A`` are solved one size at a time (batched over the
eigenvalues), so nothing is of order ``n^3`` beyond the eigenvalues of
``H``. Nothing here is trusted: the certificate built from this basis is
checked like any other (:func:`~lmispr.certify.checks.kyp.check_certificate`),
and :mod:`lmispr.certify.continuous.routes` falls back to the ordered Schur
form when the construction or the check fails.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..numerics.analysis import _Analysis

__all__ = ["EIGENVECTOR_MIN_STATES", "modal_blocks", "stable_subspace_from_eigenvalues"]

#: From this Hamiltonian half-size on, a modal working realization gets its stable subspace from the
#: eigenvalues of ``H`` (below it the ordered Schur form is cheap; the two agree to rounding error).
EIGENVECTOR_MIN_STATES = 300

# at most this many complex numbers per batch of resolvents (bounds the memory to about 64 MB)
_BATCH_ENTRIES = 4_000_000


def modal_blocks(A: np.ndarray, blocks: Any) -> tuple[tuple[int, int], ...] | None:
    """The diagonal blocks ``(start, size)`` if ``A`` is exactly block diagonal with them, else None.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[-1.0, 2.0, 0.0], [-2.0, -1.0, 0.0], [0.0, 0.0, -3.0]])
    >>> modal_blocks(A, ((0, 2), (2, 1)))
    ((0, 2), (2, 1))
    >>> modal_blocks(A + np.triu(np.ones((3, 3)), 2), ((0, 2), (2, 1))) is None
    True
    """
    n = A.shape[0]
    blocks = tuple((int(i0), int(k)) for i0, k in blocks)
    if not blocks or sum(k for _, k in blocks) != n:
        return None
    mask = np.zeros((n, n), dtype=bool)
    pos = 0
    for i0, k in blocks:
        if i0 != pos:
            return None
        mask[i0:i0 + k, i0:i0 + k] = True
        pos += k
    if np.any(A[~mask] != 0.0):
        return None
    return blocks


def _resolvents(A: np.ndarray, blocks: tuple[tuple[int, int], ...], lam: np.ndarray, R: np.ndarray,
                sign: float) -> np.ndarray | None:
    """``(lambda_j I - sign A)^-1 R`` for every ``lambda_j`` (shape ``(len(lam), n, m)``), block by block."""
    n, m = R.shape
    out = np.empty((lam.size, n, m), dtype=complex)
    ones = [i0 for i0, k in blocks if k == 1]
    if ones:
        idx = np.array(ones, dtype=int)
        den = lam[:, None] - sign * np.diag(A)[idx][None, :]
        if np.any(den == 0):
            return None
        out[:, idx, :] = R[idx][None, :, :] / den[:, :, None]
    by_size: dict[int, list[int]] = {}
    for i0, k in blocks:
        if k > 1:
            by_size.setdefault(k, []).append(i0)
    for k, starts in by_size.items():
        rows = (np.array(starts)[:, None] + np.arange(k)[None, :])              # (nb, k)
        Ab = sign * A[rows[:, :, None], rows[:, None, :]]                        # (nb, k, k)
        M = lam[:, None, None, None] * np.eye(k)[None, None] - Ab[None]          # (nl, nb, k, k)
        try:
            Y = np.linalg.solve(M, np.broadcast_to(R[rows][None], (lam.size,) + rows.shape + (m,)))
        except np.linalg.LinAlgError:
            return None
        out[:, rows.reshape(-1), :] = Y.reshape(lam.size, -1, m)
    return out if np.all(np.isfinite(out)) else None


def _eigenvectors(A, B, C, Rs, blocks, lam):
    """``x1 = (lambda I - A)^-1 B w``, ``x2 = (lambda I + A')^-1 C' w`` with ``Phi(lambda) w = 0``."""
    n, m = B.shape
    x1 = np.empty((lam.size, n), dtype=complex)
    x2 = np.empty((lam.size, n), dtype=complex)
    step = max(1, _BATCH_ENTRIES // max(n * (m + 4), 1))     # resolvents, 2 x 2 systems and right-hand sides
    for j0 in range(0, lam.size, step):
        ll = lam[j0:j0 + step]
        Y1 = _resolvents(A, blocks, ll, B, 1.0)
        Y2 = _resolvents(A.T, blocks, ll, C.T, -1.0)
        if Y1 is None or Y2 is None:
            return None
        Phi = Rs[None] + C[None] @ Y1 - B.T[None] @ Y2
        _, s, Vh = np.linalg.svd(Phi)
        if m > 1 and np.any(s[:, -1] > 1e-3 * s[:, -2]):     # not a simple zero of Phi: no determined w
            return None
        w = Vh[:, -1, :].conj()
        x1[j0:j0 + step] = np.einsum("jnm,jm->jn", Y1, w)
        x2[j0:j0 + step] = np.einsum("jnm,jm->jn", Y2, w)
    return x1, x2


def _pick_stable(lamH: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The stable eigenvalues, one per conjugate pair (``Im > 0``) and the real ones; None if not ``N``."""
    st = lamH[lamH.real < 0]
    pos, neg, real = st[st.imag > 0], st[st.imag < 0], st[st.imag == 0]
    if st.size != N or pos.size != neg.size or not np.array_equal(np.sort_complex(pos),
                                                                  np.sort_complex(neg.conj())):
        return None
    return real.real, pos


def stable_subspace_from_eigenvalues(an: _Analysis, lamH: np.ndarray
                                     ) -> tuple[np.ndarray, np.ndarray, int] | None:
    """``(T11, Z, N)`` with ``H Z = Z T11`` on the stable subspace of ``an.ham``, or None.

    ``Z`` is ``2N x N`` (columns of unit norm) and ``T11`` real block
    diagonal in Schur canonical form; ``lamH`` are the eigenvalues of
    ``an.ham``. None when ``A`` of the scaled working realization is not
    block diagonal, when the stable eigenvalues are not ``N`` exact conjugate
    pairs and real values, or when a zero of ``Phi`` is not simple.

    Examples
    --------
    >>> import numpy as np
    >>> from lmispr.certify.continuous.exact import _spr_analysis
    >>> an = _spr_analysis((np.diag([-1.0, -3.0]), [[1.0], [1.0]], [[1.0, 2.0]]), {}, want_schur=False)
    >>> T11, Z, N = stable_subspace_from_eigenvalues(an, np.linalg.eigvals(an.ham))
    >>> bool(np.allclose(an.ham @ Z, Z @ T11))
    True
    """
    red, sd = an.reduction, an.scaled
    if red is None or an.ham is None or an.work.kind != "modal":
        return None
    blocks = modal_blocks(sd.A, an.work.blocks)
    N = red.A_r.shape[0]
    picked = _pick_stable(np.asarray(lamH), N) if blocks is not None else None
    if picked is None or N == 0:
        return None
    real, pos = picked
    k = red.null_dim
    L1 = 2.0 * np.diag(red.D_r)[k:]
    Rs = (red.W1 * L1[None, :]) @ red.W1.T
    lam = np.concatenate([real.astype(complex), pos])
    xs = _eigenvectors(sd.A, sd.B, sd.C, Rs, blocks, lam)
    if xs is None:
        return None
    x1, x2 = xs
    nr = real.size
    ph = np.exp(-1j * np.angle(x1[np.arange(nr), np.argmax(np.abs(x1[:nr]), axis=1)]))[:, None]
    cols1 = [(x1[:nr] * ph).real.T, x1[nr:].real.T, x1[nr:].imag.T]
    cols2 = [(x2[:nr] * ph).real.T, x2[nr:].real.T, x2[nr:].imag.T]
    X1 = np.empty((sd.nstates, N))
    X2 = np.empty((sd.nstates, N))
    np_ = pos.size
    order = np.concatenate([np.arange(nr), nr + 2 * np.arange(np_), nr + 2 * np.arange(np_) + 1])
    X1[:, order] = np.hstack(cols1)
    X2[:, order] = np.hstack(cols2)
    Z = np.vstack([red.VtPi @ X1, -(red.V.T @ X2)])
    i = nr + 2 * np.arange(np_)
    nz = np.linalg.norm(Z, axis=0)
    nz[i] = nz[i + 1] = np.hypot(nz[i], nz[i + 1])          # one factor per pair keeps H Z = Z T11
    if not np.all(np.isfinite(nz)) or np.any(nz == 0):
        return None
    Z = Z / nz[None, :]
    T11 = np.zeros((N, N))
    T11[np.arange(nr), np.arange(nr)] = real
    T11[i, i] = T11[i + 1, i + 1] = pos.real
    T11[i, i + 1] = pos.imag
    T11[i + 1, i] = -pos.imag
    return T11, Z, N
