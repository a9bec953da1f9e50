"""Fast repeated evaluation of ``G(j w)`` (dense, Hessenberg and Schur solves)."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg as sla

__all__ = [
    "FrequencyEvaluator",
]


def _ztrsv(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    from scipy.linalg import blas

    return blas.ztrsv(M, np.array(b, dtype=complex))


def _hessenberg_solve(H: np.ndarray, s: complex, Y: np.ndarray) -> np.ndarray | None:
    """Solve ``(s I - H) X = Y`` for an upper Hessenberg ``H`` in ``O(n^2 m)``.

    Gaussian elimination with partial pivoting between neighbouring rows, then
    a level-2 BLAS back substitution. Returns None if the matrix is singular.
    """
    n = H.shape[0]
    M = -H.astype(complex)
    M[np.diag_indices(n)] += s
    Y = np.array(Y, dtype=complex)
    for k in range(n - 1):
        b = M[k + 1, k]
        if b == 0:
            continue
        if abs(b) > abs(M[k, k]):
            row = M[k, k:].copy()
            M[k, k:] = M[k + 1, k:]
            M[k + 1, k:] = row
            yr = Y[k].copy()
            Y[k] = Y[k + 1]
            Y[k + 1] = yr
        piv = M[k, k]
        l = M[k + 1, k] / piv
        M[k + 1, k + 1:] -= l * M[k, k + 1:]
        M[k + 1, k] = 0.0
        Y[k + 1] -= l * Y[k]
    if np.any(np.diag(M) == 0):
        return None
    Mf = np.asfortranarray(M)
    return np.column_stack([_ztrsv(Mf, Y[:, j]) for j in range(Y.shape[1])])


class FrequencyEvaluator:
    """Fast repeated evaluation of ``G(j w) = C (j w I - A)^-1 B + D``.

    For small ``n`` the first few evaluations use a dense complex solve, and
    for large ``n`` the first few dozen use the Hessenberg form of ``A``
    (``O(n^2 m)`` each after an ``O(n^3)`` real reduction); once more are
    requested the evaluator switches to the complex Schur form
    ``A = Z T Z^H``, after which each frequency costs one triangular solve,
    ``O(n^2 m)``, done with level-2 BLAS.

    Parameters
    ----------
    A, B, C, D : array_like
        A realization (validated by the caller).
    direct_evaluations : int
        How many evaluations to do by dense solves before computing the
        Schur form (default 12).

    Examples
    --------
    >>> import numpy as np
    >>> ev = FrequencyEvaluator([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    >>> complex(ev([1.0])[0, 0, 0])
    (0.5-0.5j)
    >>> float(ev.lambda_min([0.0])[0])
    2.0
    """

    def __init__(self, A: Any, B: Any, C: Any, D: Any, *, direct_evaluations: int = 12) -> None:
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self.C = np.asarray(C, dtype=float)
        self.D = np.asarray(D, dtype=float)
        self.n = self.A.shape[0]
        self._budget = int(direct_evaluations)
        self._hbudget = 48
        self._schur: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._hess: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def _ensure_schur(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._schur is None:
            T, Z = sla.schur(self.A.astype(complex), output="complex")
            self._schur = (T, Z.conj().T @ self.B, self.C @ Z)
        return self._schur

    def evaluate(self, w: Any) -> tuple[np.ndarray, np.ndarray]:
        """Return ``G(j w)`` (shape ``(len(w), p, m)``) and a magnitude per frequency.

        The magnitude ``||C||_2 ||(j w I - A)^-1 B||_F + ||D||_2`` bounds the
        size of the terms that were summed, so ``eps`` times it bounds the
        rounding error of the computed ``G(j w)``.
        """
        w = np.atleast_1d(np.asarray(w, dtype=float))
        p, m = self.D.shape
        out = np.empty((w.size, p, m), dtype=complex)
        mag = np.full(w.size, float(np.linalg.norm(self.D, 2)) if self.D.size else 0.0)
        if self.n == 0:
            out[:] = self.D
            return out, mag
        if self._schur is None and w.size <= self._budget and self.n <= 64:
            self._budget -= w.size
            eye = np.eye(self.n)
            nC = float(np.linalg.norm(self.C, 2))
            for i, wi in enumerate(w):
                try:
                    X = np.linalg.solve(1j * wi * eye - self.A, self.B)
                except np.linalg.LinAlgError:     # j w is an eigenvalue of A
                    out[i], mag[i] = np.nan, np.inf
                    continue
                out[i] = self.C @ X + self.D
                mag[i] += nC * float(np.linalg.norm(X))
            return out, mag
        if self._schur is None and self.n > 64 and w.size <= self._hbudget:
            # a few evaluations of a large system: Hessenberg form, O(n^2 m) per frequency
            self._hbudget -= w.size
            if self._hess is None:
                Hh, Q = sla.hessenberg(self.A, calc_q=True)
                self._hess = (Hh, Q.T @ self.B, self.C @ Q)
            Hh, Bh, Ch = self._hess
            nC = float(np.linalg.norm(Ch, 2))
            for i, wi in enumerate(w):
                X = _hessenberg_solve(Hh, 1j * wi, Bh)
                if X is None:
                    out[i], mag[i] = np.nan, np.inf
                    continue
                out[i] = Ch @ X + self.D
                mag[i] += nC * float(np.linalg.norm(X))
            return out, mag
        T, Bt, Ct = self._ensure_schur()
        nC = float(np.linalg.norm(Ct, 2))
        idx = np.diag_indices(self.n)
        negT = np.asfortranarray(-T)
        X = np.empty_like(Bt)
        for i, wi in enumerate(w):
            M = negT.copy(order="F")
            M[idx] += 1j * wi
            if np.any(M[idx] == 0):               # j w is an eigenvalue of A
                out[i], mag[i] = np.nan, np.inf
                continue
            # level-2 BLAS, one column at a time: the level-3 triangular solve of some
            # threaded BLAS builds has a large fixed cost per call
            for j in range(m):
                X[:, j] = _ztrsv(M, Bt[:, j])
            out[i] = Ct @ X + self.D
            mag[i] += nC * float(np.linalg.norm(X))
        return out, mag

    def __call__(self, w: Any) -> np.ndarray:
        """Return ``G(j w)`` with shape ``(len(w), p, m)``."""
        return self.evaluate(w)[0]

    def hermitian(self, w: Any) -> np.ndarray:
        """Return ``G(j w) + G(j w)^H`` with shape ``(len(w), m, m)``."""
        G = self(w)
        return G + np.conj(np.swapaxes(G, 1, 2))

    def lambda_min(self, w: Any) -> np.ndarray:
        """Smallest eigenvalue of ``G(j w) + G(j w)^H`` at each frequency."""
        return np.linalg.eigvalsh(self.hermitian(w))[:, 0]

    def lambda_min_and_gain(self, w: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``lambda_min(G + G^H)``, ``sigma_max(G)`` and the magnitude (see :meth:`evaluate`)."""
        G, mag = self.evaluate(w)
        bad = ~np.all(np.isfinite(G), axis=(1, 2))
        G[bad] = 0.0
        H = G + np.conj(np.swapaxes(G, 1, 2))
        lam = np.linalg.eigvalsh(H)[:, 0]
        gain = np.linalg.norm(G, ord=2, axis=(1, 2))
        lam[bad], gain[bad] = np.nan, np.nan
        return lam, gain, mag
