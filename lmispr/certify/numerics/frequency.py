"""Fast repeated evaluation of ``G(j w)`` (dense, Hessenberg and Schur solves)."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg as sla

__all__ = ["FrequencyEvaluator", "bounded_response", "hermitian_margin", "refined_response"]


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
    blocks : sequence of (start, size), optional
        When ``A`` is block diagonal with blocks of size 1 and 2 (the modal
        working realization), each evaluation is a closed-form solve per
        block, ``O(n m)``.

    Examples
    --------
    >>> import numpy as np
    >>> ev = FrequencyEvaluator([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    >>> complex(ev([1.0])[0, 0, 0])
    (0.5-0.5j)
    >>> float(ev.lambda_min([0.0])[0])
    2.0
    """

    def __init__(self, A: Any, B: Any, C: Any, D: Any, *, direct_evaluations: int = 12,
                 blocks: Any = None) -> None:
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self.C = np.asarray(C, dtype=float)
        self.D = np.asarray(D, dtype=float)
        self.n = self.A.shape[0]
        self._budget = int(direct_evaluations)
        self._hbudget = 48
        self._schur: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._hess: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._blocks = None
        if blocks and all(k <= 2 for _, k in blocks) and sum(k for _, k in blocks) == self.n:
            two = np.array([i0 for i0, k in blocks if k == 2], dtype=int)
            one = np.array([i0 for i0, k in blocks if k == 1], dtype=int)
            self._blocks = (one, two)

    def _block_solution(self, wi: float) -> np.ndarray | None:
        """``(j w I - A)^-1 B`` for a block-diagonal ``A`` (blocks of size 1 and 2), in closed form."""
        one, two = self._blocks
        A, B = self.A, self.B
        s = 1j * wi
        X = np.empty(B.shape, dtype=complex)
        if one.size:
            den = s - A[one, one]
            if np.any(den == 0):
                return None
            X[one] = B[one] / den[:, None]
        if two.size:
            p, q, r, t = A[two, two], A[two, two + 1], A[two + 1, two], A[two + 1, two + 1]
            det = (s - p) * (s - t) - q * r
            if np.any(det == 0):
                return None
            b1, b2 = B[two], B[two + 1]
            X[two] = ((s - t)[:, None] * b1 + q[:, None] * b2) / det[:, None]
            X[two + 1] = (r[:, None] * b1 + (s - p)[:, None] * b2) / det[:, None]
        return X

    def _ensure_schur(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._schur is None:
            T, Z = sla.schur(self.A.astype(complex), output="complex")
            self._schur = (T, Z.conj().T @ self.B, self.C @ Z)
        return self._schur

    def _solutions(self, w: np.ndarray):
        """Yield ``(i, X, Cx)`` with ``X = (j w_i I - A_x)^-1 B_x`` and ``Cx X = C (j w_i I - A)^-1 B``.

        ``X`` is None where ``j w_i`` is an eigenvalue of ``A``. The
        coordinates ``x`` are the given ones (dense solves), the Hessenberg
        ones or the complex Schur ones, as described in the class docstring.
        """
        n, m = self.n, self.B.shape[1]
        if self._blocks is not None:
            for i, wi in enumerate(w):
                yield i, self._block_solution(float(wi)), self.C
            return
        if self._schur is None and w.size <= self._budget and n <= 64:
            self._budget -= w.size
            eye = np.eye(n)
            for i, wi in enumerate(w):
                try:
                    yield i, np.linalg.solve(1j * wi * eye - self.A, self.B), self.C
                except np.linalg.LinAlgError:     # j w is an eigenvalue of A
                    yield i, None, self.C
            return
        if self._schur is None and n > 64 and w.size <= self._hbudget:
            # a few evaluations of a large system: Hessenberg form, O(n^2 m) per frequency
            self._hbudget -= w.size
            if self._hess is None:
                Hh, Q = sla.hessenberg(self.A, calc_q=True)
                self._hess = (Hh, Q.T @ self.B, self.C @ Q)
            Hh, Bh, Ch = self._hess
            for i, wi in enumerate(w):
                yield i, _hessenberg_solve(Hh, 1j * wi, Bh), Ch
            return
        T, Bt, Ct = self._ensure_schur()
        idx = np.diag_indices(n)
        negT = np.asfortranarray(-T)
        for i, wi in enumerate(w):
            M = negT.copy(order="F")
            M[idx] += 1j * wi
            if np.any(M[idx] == 0):               # j w is an eigenvalue of A
                yield i, None, Ct
                continue
            # level-2 BLAS, one column at a time: the level-3 triangular solve of some
            # threaded BLAS builds has a large fixed cost per call
            X = np.empty_like(Bt)
            for j in range(m):
                X[:, j] = _ztrsv(M, Bt[:, j])
            yield i, X, Ct

    def evaluate(self, w: Any, elementwise: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Return ``G(j w)`` (shape ``(len(w), p, m)``) and the magnitude of its summed terms.

        The magnitude is ``||C||_2 ||(j w I - A)^-1 B||_F + ||D||_2`` per
        frequency, or, with ``elementwise``, the matrix ``|C| |X| + |D|``
        (``X = (j w I - A)^-1 B`` in the evaluation coordinates) of shape
        ``(len(w), p, m)``; ``eps`` times it bounds the rounding error of the
        final product, and for a normal ``A`` (as in the working realization)
        of the whole evaluation up to a factor of order ``n``.
        """
        w = np.atleast_1d(np.asarray(w, dtype=float))
        p, m = self.D.shape
        out = np.empty((w.size, p, m), dtype=complex)
        absD = np.abs(self.D)
        if elementwise:
            mag = np.broadcast_to(absD, (w.size, p, m)).copy()
        else:
            mag = np.full(w.size, float(np.linalg.norm(self.D, 2)) if self.D.size else 0.0)
        if self.n == 0:
            out[:] = self.D
            return out, mag
        nC: dict[int, float] = {}
        for i, X, Cx in self._solutions(w):
            if X is None:
                out[i], mag[i] = np.nan, np.inf
                continue
            out[i] = Cx @ X + self.D
            if elementwise:
                mag[i] += np.abs(Cx) @ np.abs(X)
            else:
                key = id(Cx)
                if key not in nC:
                    nC[key] = float(np.linalg.norm(Cx, 2))
                mag[i] += nC[key] * float(np.linalg.norm(X))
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

    def channel_margin(self, w: Any, floor: float = 1e-6) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The per-channel Hermitian-part margin of ``G`` at the frequencies ``w``.

        With ``Mag = |C| |X| + |D|`` (see :meth:`evaluate`), the channel scales
        ``c_i = max(sum_j Mag_ij, sum_j Mag_ji)`` and ``S = diag(c)^-1/2``, it
        returns ``(rho, lam, mu, nmag)``: ``lam = lambda_min(S (G + G^H) S)``,
        ``nmag`` the bound :func:`~lmispr.certify.numerics.decisions.norm_bound` of
        ``S Mag S`` (the scale of the rounding error of ``lam``: about
        ``n eps nmag``), ``mu = max(||S G S||_2, floor * nmag)`` and
        ``rho = lam / (2 mu)``. The congruence by ``S`` keeps the inertia and
        puts every channel at its own scale; for a scalar ``g`` it is 1, and
        ``rho = Re g / max(|g|, floor * mag)`` (``cos(arg g)`` away from
        zeros). NaN at poles on the imaginary axis.
        """
        G, Mag = self.evaluate(w, elementwise=True)
        bad = ~np.all(np.isfinite(G), axis=(1, 2)) | ~np.all(np.isfinite(Mag), axis=(1, 2))
        G[bad], Mag[bad] = 0.0, 1.0
        c = np.maximum(Mag.sum(axis=2), Mag.sum(axis=1))
        sc = 1.0 / np.sqrt(np.where(c > 0, c, 1.0))
        S2 = sc[:, :, None] * sc[:, None, :]
        Gs = S2 * G
        Ms = S2 * Mag
        H = Gs + np.conj(np.swapaxes(Gs, 1, 2))
        lam = np.linalg.eigvalsh(H)[:, 0]
        nmag = np.sqrt(Ms.sum(axis=1).max(axis=1) * Ms.sum(axis=2).max(axis=1))
        gain = np.linalg.norm(Gs, ord=2, axis=(1, 2))
        mu = np.maximum(np.maximum(gain, floor * nmag), 1e-300)
        rho = lam / (2.0 * mu)
        for x in (rho, lam, mu, nmag):
            x[bad] = np.nan
        return rho, lam, mu, nmag


def _solves(A: np.ndarray, B: np.ndarray, C: np.ndarray, s: complex) -> tuple:
    """``M = s I - A``, its LU factors, ``X = M^-1 B`` and ``Y`` with ``M^H Y = C^H`` (partial pivoting)."""
    M = s * np.eye(A.shape[0]) - A
    lu = sla.lu_factor(M, check_finite=True)
    return M, lu, sla.lu_solve(lu, B.astype(complex)), sla.lu_solve(lu, C.T.astype(complex), trans=2)


def bounded_response(A: Any, B: Any, C: Any, D: Any, s: complex, solutions: bool = False) -> tuple:
    """``G(s)`` by dense solves, the magnitude of its terms, and an elementwise bound on its error.

    ``X = (s I - A)^-1 B`` and ``Y^H = C (s I - A)^-1`` are computed by LU
    with partial pivoting; the bound is
    ``gamma_(n+1) (|C| |X| + |D|) + gamma_(4n) ||s I - A|| ||y_i|| ||x_j||``:
    the rounding of the products, plus the backward error of the solve
    (assuming the modest growth factor of partial pivoting) seen through the
    left and right solutions (first order). Independent of
    :class:`FrequencyEvaluator`. With ``solutions``, ``X`` and ``Y`` are
    returned as well.

    Examples
    --------
    >>> G, Mag, E = bounded_response([[-1.0]], [[1.0]], [[1.0]], [[0.0]], 1j)
    >>> complex(G[0, 0]), bool(E[0, 0] < 1e-15)
    ((0.5-0.5j), True)
    """
    from .decisions import gamma, norm_bound

    A, B, C, D = (np.asarray(X, dtype=float) for X in (A, B, C, D))
    n = A.shape[0]
    if n == 0:
        out = (D.astype(complex), np.abs(D), gamma(1) * np.abs(D))
        return out + (np.zeros((0, B.shape[1])), np.zeros((0, C.shape[0]))) if solutions else out
    M, lu, X, Y = _solves(A, B, C, s)
    G = C @ X + D
    Mag = np.abs(C) @ np.abs(X) + np.abs(D)
    E = gamma(n + 1) * Mag + gamma(4 * n) * norm_bound(M) * np.outer(np.linalg.norm(Y, axis=0),
                                                                     np.linalg.norm(X, axis=0))
    return (G, Mag, E, X, Y) if solutions else (G, Mag, E)


def refined_response(A: Any, B: Any, C: Any, D: Any, s: complex) -> tuple | None:
    """``G(s)`` corrected by its residual formed in extended precision, with an a-posteriori error bound.

    :func:`bounded_response` bounds the error of the LU solve a priori,
    ``gamma_(4n) ||s I - A|| ||y_i|| ||x_j||``: for a badly scaled model
    (``||A|| = 1e14`` for a beam in physical coordinates in mm) that is
    orders of magnitude above the actual error, and a plain violation goes
    undecided. Here the residual ``r = B - (s I - A) X`` of the computed
    ``X`` is formed in ``numpy.longdouble`` (64-bit significand on x86), and
    ``G`` is corrected by ``Y^H r`` (``Y^H = C (s I - A)^-1``, computed).
    Then ``G - G_c = (Y_true - Y)^H r``, so the bound is the rounding of the
    products, the error of ``r`` seen through ``|Y|``, and that second-order
    term with ``||(s I - A)^-1||`` from LAPACK's condition estimate and the
    residual of ``Y`` (also in extended precision), plus the componentwise
    effect of rounding the data themselves (``u`` times ``|Y|' |s I - A| |X|``
    and the like): a violation must stand out of the rounding of the data,
    not only of the computation. A first-order estimate like the others of
    this module, usually far below the a-priori one.
    Returns ``(G, Mag, E)`` as :func:`bounded_response`, or None where
    ``longdouble`` has no more precision than ``float``, and at ``s = 0``:
    a velocity output or a transfer function with a zero at 0 makes ``G(0)``
    vanish by construction, and its sign is then what the rounding of the
    realization made of it (a realization with ``1e-16`` entries has
    ``G(0) = -7e-16`` exactly); that stays with the a-priori bound.

    Examples
    --------
    >>> G, Mag, E = refined_response([[-1.0]], [[1.0]], [[1.0]], [[0.0]], 1j)
    >>> complex(G[0, 0]), bool(E[0, 0] < 1e-15)
    ((0.5-0.5j), True)
    """
    from .decisions import gamma

    A, B, C, D = (np.asarray(X, dtype=float) for X in (A, B, C, D))
    n = A.shape[0]
    ue = float(np.finfo(np.longdouble).eps) / 2.0
    # at s = 0, where a velocity output or a tf with a zero at 0 makes G vanish by construction, its sign is what
    # the rounding of the realization made of it (1e-16 entries): not decided here (the a-priori bound stays)
    if n == 0 or s == 0 or not ue < 1e-3 * float(np.finfo(float).eps):
        return None
    M, lu, X, Y = _solves(A, B, C, s)
    sl = np.clongdouble(s)
    Al = A.astype(np.longdouble)
    Xl = X.astype(np.clongdouble)
    Yl = Y.astype(np.clongdouble)
    R = B.astype(np.longdouble) - (sl * Xl - Al @ Xl)         # B - M X, in extended precision
    RY = C.T.astype(np.longdouble) - (np.conj(sl) * Yl - Al.T @ Yl)   # C^H - M^H Y
    ge = (n + 2) * ue / (1.0 - (n + 2) * ue)
    aX, aY = np.abs(X), np.abs(Y)
    errR = ge * (np.abs(A) @ aX + abs(s) * aX + np.abs(B))
    errRY = ge * (np.abs(A).T @ aY + abs(s) * aY + np.abs(C).T)
    r = R.astype(complex)
    ry = RY.astype(complex)
    G = C @ X + D + Y.conj().T @ r
    Mag = np.abs(C) @ aX + np.abs(D)
    u = 0.5 * float(np.finfo(float).eps)
    anorm = float(np.abs(M).sum(axis=0).max())
    rcond, info = sla.lapack.zgecon(lu[0], anorm, norm="1")
    if info != 0 or not rcond > 0:
        return None
    inv_norm = np.sqrt(n) / (float(rcond) * anorm)            # ||M^-1||_2 <= sqrt(n) ||M^-1||_1 (estimated)
    second = inv_norm * (float(np.linalg.norm(ry)) + float(np.linalg.norm(errRY))) * (
        float(np.linalg.norm(r)) + float(np.linalg.norm(errR)))
    # the data themselves are rounded: a relative perturbation u of every entry of A, B, C, D moves G by up to
    # u (|Y|' (|A| + |s|) |X| + |Y|' |B| + |C| |X| + |D|) (first order, componentwise). Without this term a
    # violation at the rounding level of the data (a zero of G at s = 0 realized with 1e-16 entries) would be
    # "decided" for the stored floats alone
    data = u * (aY.T @ (np.abs(A) @ aX + abs(s) * aX + np.abs(B)) + Mag)
    E = (gamma(n + 1) * Mag + aY.T @ (errR + (u + gamma(n)) * np.abs(r)) + second
         + gamma(2) * np.abs(G) + data)
    if not np.all(np.isfinite(E)):
        return None
    return G, Mag, E


def hermitian_margin(G: np.ndarray, Mag: np.ndarray, E: np.ndarray, floor: float = 1e-6,
                     E_est: np.ndarray | None = None) -> dict[str, float]:
    """The channel-scaled margin of ``G + G^H`` and its error bound (see :meth:`FrequencyEvaluator.channel_margin`).

    Returns ``lam`` (``lambda_min(S (G + G^H) S)``), ``bound`` (a bound on
    its error from the elementwise bound ``E`` of ``G``), ``estimate`` (the
    same from a realistic estimate ``E_est``, default ``E``), ``mu``
    (``max(||S G S||, floor nmag)``), ``nmag`` (``||S Mag S||``) and ``rho``
    (``lam / (2 mu)``).

    Examples
    --------
    >>> import numpy as np
    >>> m = hermitian_margin(np.array([[1.0 + 1j]]), np.array([[1.5]]), np.array([[1e-16]]))
    >>> round(m["lam"], 6), round(m["rho"], 6)
    (1.333333, 0.707107)
    """
    from .decisions import norm_bound, sym_eig_bound

    if not (np.all(np.isfinite(G)) and np.all(np.isfinite(Mag)) and np.all(np.isfinite(E))):
        # at a pole (s I - A singular: a rigid-body mode at w = 0) the response is not finite: undecided
        nan = float("nan")
        return {"lam": nan, "bound": float("inf"), "estimate": float("inf"), "mu": nan, "nmag": nan, "rho": nan}
    c = np.maximum(Mag.sum(axis=1), Mag.sum(axis=0))
    sc = 1.0 / np.sqrt(np.where(c > 0, c, 1.0))
    S2 = sc[:, None] * sc[None, :]
    Hs = S2 * (G + G.conj().T)
    Hs = 0.5 * (Hs + Hs.conj().T)
    lam = float(np.linalg.eigvalsh(Hs)[0])
    Es = S2 * (E + E.T)
    bound = sym_eig_bound(np.abs(Hs), Es)
    est = bound if E_est is None else sym_eig_bound(np.abs(Hs), S2 * (E_est + E_est.T))
    nmag = norm_bound(S2 * Mag)
    mu = max(float(np.linalg.norm(S2 * G, 2)), floor * nmag, 1e-300)
    return {"lam": lam, "bound": bound, "estimate": est, "mu": mu, "nmag": nmag, "rho": lam / (2.0 * mu)}
