"""Realization handling for certification: exact balancing and scaling, hidden modes, minimal parts.

Every threshold of the certifier is relative and applied to a realization
that is balanced and normalised by exact powers of two
(:func:`scale_realization`), so that the scaling changes neither the SPR
property nor the KYP certificate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

from ...systems import StateSpaceData, as_statespace_data, symmetrize

__all__ = [
    "balance_realization",
    "RealizationScaling",
    "scale_realization",
    "hidden_mode_test",
    "minimal_realization",
]


def balance_realization(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Diagonal similarity scaling that balances ``[[A, B], [C, 0]]``.

    Uses LAPACK's ``gebal`` (through :func:`scipy.linalg.matrix_balance`) on
    the state block only (permutation disabled), so the transform is a
    positive diagonal ``T``: the returned realization is
    ``(T^-1 A T, T^-1 B, C T)`` and ``T`` is returned as a vector of its
    diagonal. A KYP matrix ``P_bal`` of the balanced realization maps back as
    ``P = T^-1 P_bal T^-1``.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[-1.0, 1e4], [0.0, -2.0]])
    >>> Ab, Bb, Cb, t = balance_realization(A, np.ones((2, 1)), np.ones((1, 2)))
    >>> bool(np.allclose(np.diag(1 / t) @ A @ np.diag(t), Ab))
    True
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if n == 0:
        return A, B, C, np.ones(0)
    m = B.shape[1]
    p = C.shape[0]
    M = np.zeros((n + max(m, p), n + max(m, p)))
    M[:n, :n] = np.abs(A)
    M[:n, n:n + m] = np.abs(B)
    M[n:n + p, :n] = np.abs(C)
    _, (scale, _perm) = sla.matrix_balance(M, permute=False, separate=True)
    t = scale[:n] / scale[n] if scale[n] != 0 else scale[:n]
    # Powers of two keep the transform exact in floating point.
    t = np.exp2(np.round(np.log2(t)))
    Tinv = 1.0 / t
    return (Tinv[:, None] * A * t[None, :], Tinv[:, None] * B, C * t[None, :], t)


@dataclass(frozen=True)
class RealizationScaling:
    """An exact (power-of-two) rescaling of a realization, and its inverse maps.

    The scaled realization is ``A_s = T^-1 A T / c``,
    ``B_s = g T^-1 B / (b sqrt(c))`` and ``C_s = g b C T / sqrt(c)``, with
    ``D_s = g^2 D``, where ``T = diag(t)``. It has the transfer matrix
    ``G_s(s) = g^2 G(c s)``, so it is SPR exactly when ``G`` is, and a KYP
    matrix maps back as ``P = b^2 T^-1 P_s T^-1``.

    Attributes
    ----------
    t : numpy.ndarray
        The diagonal of the balancing similarity ``T``.
    c : float
        The frequency scale (``omega = c * omega_s``).
    b : float
        The factor that equalises ``||B_s||`` and ``||C_s||``.
    g : float
        The input/output (congruence) scale.
    """

    t: np.ndarray
    c: float
    b: float
    g: float

    def P_to_original(self, Ps: np.ndarray) -> np.ndarray:
        """Map a KYP matrix of the scaled realization back to the original one."""
        ti = 1.0 / self.t
        return symmetrize(ti[:, None] * (np.asarray(Ps) * self.b ** 2) * ti[None, :])

    def P_to_scaled(self, P: np.ndarray) -> np.ndarray:
        """Map a KYP matrix of the original realization to the scaled one."""
        return symmetrize(self.t[:, None] * (np.asarray(P) / self.b ** 2) * self.t[None, :])

    def omega_to_original(self, w_s: Any) -> np.ndarray:
        """Frequencies of the scaled realization in the original units."""
        return np.asarray(w_s, dtype=float) * self.c

    def omega_to_scaled(self, w: Any) -> np.ndarray:
        """Original frequencies in the units of the scaled realization."""
        return np.asarray(w, dtype=float) / self.c


def _pow2(x: float) -> float:
    return float(np.exp2(np.round(np.log2(x)))) if x > 0 and np.isfinite(x) else 1.0


def scale_realization(sys: StateSpaceData, balance: bool = True) -> tuple[StateSpaceData, RealizationScaling]:
    """Balance and normalise a realization with exact power-of-two factors.

    The state is balanced with :func:`balance_realization` (unless
    ``balance`` is False, as for the modal working realization, whose blocks
    are balanced already and would lose their normal form), the frequency is
    scaled so that ``||A_s||`` is about one (measured by
    ``sqrt(||A_s||_1 ||A_s||_inf)``), and the inputs and outputs are
    scaled so that ``||B_s||_2`` and ``||C_s||_2`` are both about one. Every
    factor is a power of two (the frequency factor a power of four), so the
    scaled data are exact and the scaling changes neither the SPR property
    nor the KYP certificate (see :class:`RealizationScaling`).

    Examples
    --------
    >>> import numpy as np
    >>> d = StateSpaceData(np.array([[-1e3, 0.0], [0.0, -2e3]]), np.array([[1e2], [1.0]]),
    ...                    np.array([[1e-2, 1.0]]), np.zeros((1, 1)))
    >>> ds, sc = scale_realization(d)
    >>> bool(np.linalg.norm(ds.A, 2) < 4.0), bool(np.allclose(sc.omega_to_original(1.0), sc.c))
    (True, True)
    """
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
    n = A.shape[0]
    if n == 0:
        return sys, RealizationScaling(np.ones(0), 1.0, 1.0, 1.0)
    Ab, Bb, Cb, t = balance_realization(A, B, C) if balance else (A, B, C, np.ones(n))
    aAb = np.abs(Ab)
    na = float(np.sqrt(aAb.sum(axis=0).max() * aAb.sum(axis=1).max()))   # >= ||Ab||_2, O(n^2)
    c = float(np.exp2(2 * np.round(np.log2(na) / 2))) if na > 0 else 1.0
    rc = float(np.sqrt(c))
    As, Bs, Cs = Ab / c, Bb / rc, Cb / rc
    nb, nc = float(np.linalg.norm(Bs, 2)), float(np.linalg.norm(Cs, 2))
    if nb > 0 and nc > 0:
        # In logarithms, clipped so that g**2 stays finite: ||B|| ||C|| can under- or overflow.
        lb, lc = float(np.log2(nb)), float(np.log2(nc))
        b = float(np.exp2(np.clip(np.round(0.5 * (lc - lb)), -500, 500)))
        g = float(np.exp2(np.clip(np.round(-0.5 * (lb + lc)), -500, 500)))
    else:
        b = g = 1.0
    out = StateSpaceData(np.ascontiguousarray(As), np.ascontiguousarray(Bs * (g * b)),
                         np.ascontiguousarray(Cs * (g / b)), np.ascontiguousarray(D * g ** 2))
    return out, RealizationScaling(np.asarray(t, dtype=float), c, b, g)


def hidden_mode_test(A: Any, B: Any, C: Any, eigenvalue: complex, rtol: float = 1e-8,
                     separation: float = 1e-3) -> dict[str, bool]:
    """PBH test: is the mode ``eigenvalue`` of ``A`` controllable and observable?

    The mode is uncontrollable when the smallest singular value of
    ``[lambda I - A, B]`` is below ``rtol * ||[A, B]||`` *and* below
    ``separation`` times the second smallest singular value of
    ``lambda I - A`` (and unobservable likewise with ``[lambda I - A; C]``).
    The second condition keeps the test about *this* mode: in a model whose
    spectrum spans many decades (a structure in physical coordinates) the
    slow eigenvalues are all within ``rtol ||A||`` of each other, so
    ``lambda I - A`` has several singular values at that level, and a
    smallest singular value of ``[lambda I - A, B]`` of the same order as
    the next one of ``lambda I - A`` says that ``B`` reaches the mode as much
    as the data can tell, not that it misses it.

    Examples
    --------
    >>> import numpy as np
    >>> hidden_mode_test(np.diag([-1.0, 2.0]), [[1.0], [0.0]], [[1.0, 1.0]], 2.0)
    {'controllable': False, 'observable': True}
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    n = A.shape[0]
    if n == 0:
        return {"controllable": True, "observable": True}
    lam = complex(eigenvalue)
    M = lam * np.eye(n) - A
    sc = max(float(np.linalg.norm(np.hstack([A, B]), 2)), 1e-300)
    so = max(float(np.linalg.norm(np.vstack([A, C]), 2)), 1e-300)
    sig_c = np.linalg.svd(np.hstack([M, B]), compute_uv=False)[-1]
    sig_o = np.linalg.svd(np.vstack([M, C]), compute_uv=False)[-1]
    controllable, observable = bool(sig_c > rtol * sc), bool(sig_o > rtol * so)
    if (not controllable or not observable) and n > 1:
        next_sv = float(np.linalg.svd(M, compute_uv=False)[-2])     # the next direction of lambda I - A
        controllable = controllable or bool(sig_c > separation * next_sv)
        observable = observable or bool(sig_o > separation * next_sv)
    return {"controllable": controllable, "observable": observable}


def _krylov_basis(A: np.ndarray, B: np.ndarray, rtol: float) -> np.ndarray:
    """Orthonormal basis of the controllable subspace (block Arnoldi with re-orthogonalisation)."""
    n = A.shape[0]
    scale = max(float(np.linalg.norm(A, 2)), float(np.linalg.norm(B, 2)), 1e-300)
    basis = np.zeros((n, 0))
    block = B
    while basis.shape[1] < n and block.shape[1] > 0:
        for _ in range(2):
            block = block - basis @ (basis.T @ block)
        U, s, _ = np.linalg.svd(block, full_matrices=False)
        r = int(np.sum(s > rtol * scale))
        if r == 0:
            break
        new = U[:, :r]
        basis = np.hstack([basis, new])
        block = A @ new
    return basis


def minimal_realization(sys: Any, rtol: float = 1e-9, name: str = "sys") -> StateSpaceData:
    """A minimal realization by orthogonal projection (Kalman decomposition).

    The controllable subspace is found by block Arnoldi with
    re-orthogonalisation, and within it the observable subspace by the dual
    recursion, on the balanced and normalised realization
    (:func:`scale_realization`, exact power-of-two factors, undone at the
    end); rank decisions use singular values relative to ``rtol`` times
    ``max(||A||, ||B||)`` (or ``||C||``) there. Apart from those exact
    factors only orthogonal transforms are used, so the reduced realization
    is as well conditioned as the balanced input.

    Examples
    --------
    >>> import numpy as np
    >>> d = minimal_realization((np.diag([-1.0, -2.0]), [[1.0], [0.0]], [[1.0, 1.0]]))
    >>> d.nstates, float(d.A[0, 0])
    (1, -1.0)
    """
    d = as_statespace_data(sys, name)
    if d.A.shape[0] == 0:
        return d
    # the rank decisions on the balanced, normalised realization (exact power-of-two factors): relative to
    # ||A|| of the raw data, a stiff or badly scaled model (a structure in physical coordinates, in mm) loses
    # its slow modes to the threshold
    s, sc = scale_realization(d)
    A, B, C = s.A, s.B, s.C
    Vc = _krylov_basis(A, B, rtol)
    Ac, Bc, Cc = Vc.T @ A @ Vc, Vc.T @ B, C @ Vc
    if Ac.shape[0] == 0:
        return StateSpaceData(np.zeros((0, 0)), np.zeros((0, B.shape[1])), np.zeros((C.shape[0], 0)), d.D.copy())
    Vo = _krylov_basis(Ac.T, Cc.T, rtol)
    # back to the units of the data: G(s) = g^-2 G_s(s / c), so A_m = c A_ms, B_m C_m = (c / g^2) B_ms C_ms
    rc = float(np.sqrt(sc.c))
    return StateSpaceData(np.ascontiguousarray(sc.c * (Vo.T @ Ac @ Vo)),
                          np.ascontiguousarray((Vo.T @ Bc) * (rc / (sc.g * sc.b))),
                          np.ascontiguousarray((Cc @ Vo) * (rc * sc.b / sc.g)), d.D.copy())
