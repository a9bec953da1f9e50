"""``J2`` of a full second-order closed loop by low-rank ADI on both Gramians (sparse solves only).

The closed loop of :func:`lmispr.design.fe.closed_loop_response` in the
first-order descriptor form ``E x' = A x + B_w w``, ``z = C_z x`` with the
state ``x = [q; v; x_c]`` (``v = q'``) and ``E = blkdiag(I, M, I)``::

    q'   = v
    M v' = -K q - D v + B (u + force w_f)
    x_c' = Ac x_c + Bc (y + noise w_n),   y = Cq q + Cv v + Dff (u + force w_f)
    u    = -Cc x_c - Kp B' q
    z    = [position B' q; rate B' v; control u]

is split as ``A = A_0 + U W'`` with ``A_0 = blkdiag([[0, I], [-K, -D]], Ac)``
(sparse, block diagonal) and a coupling of rank ``m + p`` (``U = [0; B; 0],
[0; 0; Bc]``), so every solve with ``A + p E`` is one sparse factorization
of the quadratic pencil ``Z(s) = s^2 M + s D + K`` at ``s = -p`` (banded
LU after reverse Cuthill-McKee when the band is narrow, else SuperLU),
a small dense solve with ``Ac + p I`` and a Sherman-Morrison-Woodbury
correction of size ``m + p``::

    [[p I, I], [-K, p M - D]] [x1; x2] = [r1; r2]:   Z(-p) x1 = (p M - D) r1 - r2,   x2 = r1 - p x1

(and the transposed block for the dual). One factorization per shift
serves both ADI iterations:

* the controllability Gramian ``A X E' + E X A' + B_w B_w' = 0``, ``X ~
  Z_X Z_X'``, with residual ``W_X W_X'``;
* the observability Gramian ``A' Y E + E' Y A + C_z' C_z = 0``, ``Y ~ Z_Y
  Z_Y'``, with residual ``W_Y W_Y'``,

by the residual-factor form of LR-ADI (real shifts; a complex pair in real
arithmetic, one complex solve per pair: Benner, Kuerschner and Saak, 2013).

*Shifts*: first the Ritz values of ``(A, E)`` on the lowest ``n_modal`` modes
(shift-invert ``eigsh``) and the controller states, which are the lightly damped
closed-loop poles; then a cycle of real shifts, log-spaced from there to the
damping scale ``2 lambda_max(D, M)`` (Rayleigh damping makes the stiff modes
overdamped, with real poles over many decades), each cycle followed by the
projection shifts (Ritz values on the latest blocks of both iterations),
mirrored into the left half plane.

*Scaling*: the primal iteration runs in the ``[q; v]`` coordinates, the dual
one in ``[Lam q; v]`` with ``Lam = sqrt(diag K / diag M)`` (a local frequency
per DOF, which balances the blocks of ``A'`` as the modal ``[w eta; eta']``
coordinates do). Each iteration converges only in its own coordinates: with
both in ``[q; v]`` the dual residual grew to 3e5 at 5,000 DOF, with both
scaled the primal one grew to 2e15.

**Error statement.** For a stable loop the exact identities hold::

    J2^2 = ||C_z Z_X||_F^2 + ||Z_Y' W_X||_F^2 + eps
         = ||Z_Y' B_w||_F^2 + ||W_Y' Z_X||_F^2 + eps,     eps = ||W_Y' (s E - A)^-1 W_X||_H2^2 >= 0

(``X - Z_X Z_X'`` is the Gramian of ``(A, E, W_X)``, and the same for ``Y``),
so both corrected values are **lower bounds** of ``J2^2`` in exact
arithmetic, they agree up to rounding, and the remainder ``eps`` is of
second order in the two residuals. The returned ``J2`` is the larger of the two
corrected values; the stated error is ``||Z_Y' W_X||^2 + ||W_Y' Z_X||^2`` (the
first-order corrections themselves) plus the difference of the two
corrected values (rounding), mapped to ``J2``, plus a rounding allowance
``max(ROUNDING_RTOL, 10 u (w_max / w_1)^1.5) J2`` (``u`` the unit roundoff,
``w_max / w_1`` the highest undamped frequency over the slowest closed-loop
pole among the modal Ritz values; fitted to the scatter
between this route, the quadrature and the dense value on FE beams of 200 to
5,000 DOF: empirical, not derived). It is an **estimate**, not a
bound: ``eps`` is not bounded rigorously. The iteration stops when both
relative residual norms ``||W' W||_2 / ||W_0' W_0||_2`` are below ``rtol``
*and* the corrections ``||Z_Y' W_X||^2 + ||W_Y' Z_X||^2`` are below ``etol
J2^2`` or below the primal-dual spread (the rounding floor, which more shifts
do not lower).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

__all__ = ["ROUNDING_RTOL", "LRADIResult", "lradi_h2"]
#: The floor of the rounding allowance added to the stated error, relative to ``J2`` (the allowance is
#: ``max(ROUNDING_RTOL, 10 u (w_max / w_1)^1.5)``, see the module docstring). Empirical, not derived.
ROUNDING_RTOL = 1e-8


@dataclass(frozen=True)
class LRADIResult:
    """The outcome of :func:`lradi_h2`.

    Attributes
    ----------
    J2 : float
    error : float
        Stated error of ``J2`` (an estimate, see the module docstring).
    lower : float
        ``sqrt`` of the larger corrected value: a lower bound of ``J2`` in exact arithmetic.
    shifts : int
        Shifts used (a complex pair counts 2); one sparse factorization per real shift or pair.
    residual_X, residual_Y : float
        Final relative residual norms of the two iterations.
    rank_X, rank_Y : int
        Columns of the low-rank factors.
    converged : bool
    seconds : float
    """

    J2: float
    error: float
    lower: float
    shifts: int
    residual_X: float
    residual_Y: float
    rank_X: int
    rank_Y: int
    converged: bool
    seconds: float


class _Pencil:
    """Solves with ``Z(s) = K + s D + s^2 M`` (one factorization, many right-hand sides)."""

    def __init__(self, K: Any, M: Any, D: Any, banded_max: int) -> None:
        from scipy.sparse.csgraph import reverse_cuthill_mckee

        self.K, self.M, self.D = K.tocsr(), M.tocsr(), D.tocsr()
        S = (abs(self.K) + abs(self.M) + abs(self.D)).tocsr()
        S = (S + S.T).tocsr()
        perm = np.asarray(reverse_cuthill_mckee(S, symmetric_mode=True))
        Sp = S[perm][:, perm].tocoo()
        r, q = Sp.row, Sp.col
        self.u = int(np.max(np.abs(r - q))) if r.size else 0
        self.banded = self.u <= banded_max
        if self.banded:
            self.perm = perm
            self.rows, self.cols = self.u + r - q, q
            self.vals = {nm: np.asarray(X[perm][:, perm][r, q]).ravel() for nm, X in
                         (("K", self.K), ("M", self.M), ("D", self.D))}

    def solve(self, s: complex, R: np.ndarray) -> np.ndarray:
        real = abs(np.imag(s)) == 0.0 and np.isrealobj(R)
        s = float(np.real(s)) if real else complex(s)
        dt = float if real else complex
        if self.banded:
            N = R.shape[0]
            ab = np.zeros((2 * self.u + 1, N), dtype=dt)
            v = self.vals
            ab[self.rows, self.cols] = v["K"] + s * v["D"] + (s * s) * v["M"]
            Xp = sla.solve_banded((self.u, self.u), ab, np.asarray(R, dtype=dt)[self.perm], check_finite=False)
            X = np.empty_like(Xp)
            X[self.perm] = Xp
            return X
        from ..sparse_factor import budgeted_splu, pencil_plan

        Z = (self.K + s * self.D + (s * s) * self.M).tocsc()
        if getattr(self, "_plan", None) is None:     # k23a: one ordering and fill count for all shifts
            self._plan = pencil_plan(self.K, self.D, self.M, name="p^2 M - p D + K")
        return budgeted_splu(Z, "p^2 M - p D + K", plan=self._plan).solve(np.asarray(R, dtype=dt))


def lradi_h2(model: Any, controller: Any, *, Kp: Any = None, weights: Any = None, rtol: float = 1e-5,
             etol: float = 1e-7, max_shifts: int = 3000, banded_max: int = 64,
             max_memory_bytes: float = 4e9, n_proj: int = 3,
             n_modal: int = 40, n_log: int = 3,
             scale_powers: tuple[float, float] = (0.0, 1.0), coordinates: str = "auto",
             max_seconds: float = math.inf) -> LRADIResult:
    """``J2`` of the full closed loop by LR-ADI on both Gramians (see the module docstring).

    Parameters
    ----------
    model : SecondOrderModel
    controller : (Ac, Bc, Cc)
        The loop must be stable (certify it first).
    Kp : float or array, optional
        The collocated position loop ``u = -Kp B' q + ...``.
    weights : StructureWeights, optional
    rtol : float
        Relative residual norm at which both iterations may stop (default 1e-5).
    etol : float
        The corrections, relative to ``J2^2``, at which the iteration may stop (default 1e-7).
    max_shifts : int
        Cap on the shifts (default 3000); ``converged`` is False when it is reached.
    banded_max : int
        Banded LU when the half-bandwidth after RCM is at most this (default 64).
    max_memory_bytes : float
        Refuse (``MemoryError``, with the figure) when the two low-rank factors (compressed by SVD
        as they grow) would exceed this; default 4e9.
    n_proj : int
        Blocks of both iterations whose span gives the next projection shifts (default 3).
    n_modal : int
        The first shifts are the Ritz values of the loop on the lowest ``n_modal`` modes (shift-invert
        ``eigsh``) and the controller states: the lightly damped poles (default 40; 0 to skip).
    n_log : int
        Real shifts per decade in the cycle that covers the stiff (overdamped) modes, from the largest
        modal Ritz value to ``2 lambda_max(D, M) + 2 sqrt(lambda_max(K, M))``; the cycle is repeated,
        each time followed by the projection shifts of the latest blocks (default 3; 0 to skip).
    scale_powers : (float, float)
        Fallback coordinates when ``K`` has no banded Cholesky factor: the primal and the dual iteration
        run in ``[Lam^a q; v]`` and ``[Lam^b q; v]``, ``Lam = sqrt(diag K / diag M)`` (default ``(0, 1)``).
    max_seconds : float
        Stop (``converged`` False) after this much wall time (default no limit).
    coordinates : {"auto", "energy", "scaled"}
        ``"energy"``: ``[L' q; v]`` with ``K = L L'`` (banded Cholesky; ``ValueError`` when it fails);
        ``"scaled"``: the ``scale_powers`` pair; ``"auto"`` (default): energy when the factor exists.

    Returns
    -------
    LRADIResult

    Examples
    --------
    >>> from lmispr.plants import fe_beam
    >>> from lmispr.design.fe import dense_reference_h2
    >>> m = fe_beam(20); G = ([[-5.0]], [[1.0]], [[5.0]])
    >>> r = lradi_h2(m, G)
    >>> d = dense_reference_h2(m, G)                  # dense Lyapunov in scaled modal coordinates
    >>> r.converged, bool(abs(r.J2 - d) <= r.error), bool(r.error < 1e-6 * d), bool(r.lower <= d * (1 + 1e-8))
    (True, True, True, True)
    """
    t0 = time.perf_counter()
    if coordinates not in ("auto", "energy", "scaled"):
        raise ValueError(f"coordinates must be 'auto', 'energy' or 'scaled', found {coordinates!r}")
    L = _Loop(model, controller, Kp, weights, scale_powers, coordinates, banded_max)
    WX, WY = L.Bw.copy(), L.Cz0.T.copy()
    nx0 = float(np.linalg.norm(WX.T @ WX, 2))
    ny0 = float(np.linalg.norm(WY.T @ WY, 2))
    ZX = _Factor(L.n, max_memory_bytes)
    ZY = _Factor(L.n, max_memory_bytes)
    a = 0.0                                 # ||C_z Z_X||^2
    b = 0.0                                 # ||Z_Y' B_w||^2
    queue, cycle, rnd_rel = _shift_schedule(model, L, WX, WY, n_modal, n_log)
    recent: list[np.ndarray] = []
    used = 0
    resX = resY = 1.0
    converged = False
    since = 0
    N = L.N
    while used < max_shifts and time.perf_counter() - t0 < max_seconds:
        if not queue:
            queue = list(cycle) + (list(L.ritz(np.hstack(recent[-2 * n_proj:]))) if n_proj > 0 or not cycle else [])
            if not queue:
                raise RuntimeError("lradi_h2: no usable projection shifts (the loop may be unstable)")
        p = queue.pop(0)
        VX, VY = L.solve_pair(p, WX, WY)
        zx, zy, WX, WY, k = _adi_step(p, VX, VY, WX, WY, L.Emul)
        used += k
        ZX.add(zx)
        ZY.add(zy)
        zxy = zx.copy()
        zxy[:N] *= L.conv[:, None]
        recent += [zxy, zy]
        del recent[:-2 * max(n_proj, 1)]
        a += float(np.sum((L.Cz @ zx) ** 2))
        b += float(np.sum((zy.T @ L.Bw) ** 2))
        resX = float(np.linalg.eigvalsh(WX.T @ WX)[-1]) / nx0
        resY = float(np.linalg.eigvalsh(WY.T @ WY)[-1]) / ny0
        since += 1
        if (resX < rtol and resY < rtol) or since >= 20:
            since = 0
            J2, lower, err, trunc, rnd = _estimate(ZX, ZY, WX, WY, a, b, L.conv, N, rnd_rel)
            # stop on the truncation part of the stated error; the rounding part (primal against dual) is a floor
            if resX < rtol and resY < rtol and trunc <= max(etol * J2 * J2, rnd):
                converged = True
                break
    J2, lower, err, _, _ = _estimate(ZX, ZY, WX, WY, a, b, L.conv, N, rnd_rel)
    return LRADIResult(J2, err, lower, used, resX, resY, ZX.rank, ZY.rank, converged, time.perf_counter() - t0)


def _adi_step(p: complex, VX: np.ndarray, VY: np.ndarray, WX: np.ndarray, WY: np.ndarray,
              Emul: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """One residual-factor LR-ADI step of both iterations at the shift ``p`` (a complex ``p`` is a pair).

    Returns the new columns of both factors, both updated residual factors and the shifts used (1 or 2)."""
    if np.imag(p) == 0.0:
        pr = float(np.real(p))
        g = math.sqrt(-2.0 * pr)
        return (g * VX.real, g * VY.real, WX - 2.0 * pr * Emul(VX.real), WY - 2.0 * pr * Emul(VY.real), 1)
    pr, pi = float(np.real(p)), float(np.imag(p))
    g = 2.0 * math.sqrt(-pr)
    be = pr / pi
    de = math.sqrt(be * be + 1.0)
    tx = VX.real + be * VX.imag
    ty = VY.real + be * VY.imag
    zx = np.hstack([g * tx, (g * de) * VX.imag])
    zy = np.hstack([g * ty, (g * de) * VY.imag])
    return zx, zy, WX + g * g * Emul(tx), WY + g * g * Emul(ty), 2


def _shift_schedule(model: Any, L: _Loop, WX: np.ndarray, WY: np.ndarray, n_modal: int,
                    n_log: int) -> tuple[list[complex], list[complex], float]:
    """The first shifts, the cycle of real shifts and the rounding allowance (see :func:`lradi_h2`)."""
    from ..certify.structure.witness import _lam_max, lowest_modes

    n, N, nc = L.n, L.N, L.nc
    iq, iv, ic = L.iq, L.iv, L.ic
    # initial shifts: Ritz values on [B_w, C_z', (A^-1 of them by a solve at a small shift)]
    sc = float(np.sqrt(np.max(L.K.diagonal()) / np.max(L.M.diagonal())))
    VX0, VY0 = L.solve_pair(-1e-6 * sc, WX, WY)
    queue = list(L.ritz(np.hstack([WX, WY, VX0.real, VY0.real])))
    modal = np.zeros(0, dtype=complex)
    if n_modal > 0 and N > 2:
        # the lightly damped closed-loop poles: Ritz values on the lowest modes (and the controller states)
        k = int(min(n_modal, N - 1))
        _, Phi = lowest_modes(model, k)
        Q = np.zeros((n, 2 * k + nc))
        Q[iq, :k] = (L.LT @ Phi) if L.Lc is not None else L.lam[:, None] * Phi
        Q[iv, k:2 * k] = Phi
        Q[ic, 2 * k:] = np.eye(nc)
        modal = L.ritz(Q)
        queue = list(modal[np.argsort(np.abs(modal))]) + queue
    # the overdamped stiff modes (Rayleigh damping: real poles from about -1/beta to -lambda_max(D, M)): a
    # cycle of real shifts, log-spaced at n_log per decade from the highest modal pole to the damping scale
    cycle: list[complex] = []
    if n_log > 0:
        top = 2.0 * _lam_max(model, "D") + 2.0 * math.sqrt(max(_lam_max(model), 0.0))
        lo = max([abs(z) for z in queue] + [1e-3 * top])
        if top > lo:
            nd = max(int(math.ceil(n_log * math.log10(top / lo))), 1)
            grid = -np.logspace(math.log10(lo), math.log10(top), nd + 1)
            order = np.argsort(_bit_reverse(len(grid)))
            cycle = [complex(x) for x in grid[order]]
    # the rounding allowance: 10 u (w_max / w_1)^1.5 relative (at least ROUNDING_RTOL), fitted to the scatter
    # between ADI, quadrature and the dense value on FE beams of 200 to 5,000 DOF; empirical, not derived
    # w_1: the slowest closed-loop pole among the modal Ritz values (a rigid mode held by Kp has no w_1 of K)
    slow = float(np.min(np.abs(modal))) if modal.size else math.sqrt(max(float(lowest_modes(model, 1)[0][0]), 0.0))
    ratio = math.sqrt(max(_lam_max(model), 0.0)) / slow if slow > 0 else math.inf
    return queue, cycle, max(ROUNDING_RTOL, 10.0 * np.finfo(float).eps * ratio ** 1.5)


class _Loop:
    """The full closed loop ``E x' = (A_0 + U W') x + B_w w``, ``z = C_z x`` in the ADI's coordinates."""

    def __init__(self, model: Any, controller: Any, Kp: Any, weights: Any, scale_powers: tuple[float, float],
                 coordinates: str, banded_max: int) -> None:
        from ..plants.structure_plant import StructureWeights

        wts = StructureWeights() if weights is None else weights
        Ac, Bc, Cc = (np.atleast_2d(np.asarray(x, dtype=float)) for x in controller)
        N, m = model.n_dof, model.n_inputs
        K, M, D = model.sparse("K"), model.sparse("M"), model.sparse("D")
        Bd = model.dense("B")
        Cv = model.sparse("Cv").toarray()
        Cq = model.sparse("Cq").toarray() if model.Cq is not None else np.zeros_like(Cv)
        p_out = Cv.shape[0]
        nc = Ac.shape[0]
        Dff = np.asarray(model.Dff, dtype=float)
        if Ac.shape != (nc, nc) or Bc.shape != (nc, p_out) or Cc.shape != (m, nc):
            raise ValueError(f"controller: expected Ac {nc}x{nc}, Bc {nc}x{p_out}, Cc {m}x{nc}, found "
                             f"{Ac.shape}, {Bc.shape}, {Cc.shape}")
        kp = (np.zeros((m, m)) if Kp is None
              else np.asarray(Kp, dtype=float) * (np.eye(m) if np.ndim(Kp) == 0 else 1.0))
        n = 2 * N + nc
        iq, iv, ic = slice(0, N), slice(N, 2 * N), slice(2 * N, n)
        # the coupling A = A0 + U W'
        U = np.zeros((n, m + p_out))
        U[iv, :m] = Bd
        U[ic, m:] = Bc
        Wt = np.zeros((m + p_out, n))                                   # W'
        Wt[:m, iq] = -kp @ Bd.T
        Wt[:m, ic] = -Cc
        Wt[m:, iq] = Cq - Dff @ kp @ Bd.T
        Wt[m:, iv] = Cv
        Wt[m:, ic] = -Dff @ Cc
        # the diagonal scaling q = Lam^-1 q~ (Lam = sqrt(diag K / diag M), a local frequency per DOF) balances
        # the two blocks of A as the modal [w eta; eta'] coordinates do; without it the dual iteration loses
        # ~1e-6 at 10^3 DOF to rounding
        kd, md = K.diagonal(), M.diagonal()
        lam0 = np.sqrt(np.where((kd > 0) & (md > 0), kd / np.where(md > 0, md, 1.0), 1.0))
        lx, lam = lam0 ** scale_powers[0], lam0 ** scale_powers[1]        # primal and dual scalings
        conv = lam / lx                                                   # primal coordinates -> dual ones (q)
        ef = _energy_factor(K) if coordinates in ("auto", "energy") else None
        Lc = None if ef is None else ef[0]
        if coordinates == "energy" and Lc is None:
            raise ValueError("coordinates='energy' needs a banded Cholesky factor of K, which failed")
        LT = None
        if Lc is not None:                       # q~ = L' q, K = L L': A = [[0, L'], [-L, -D]], dissipative
            LT = Lc.T.tocsr()
            lx = lam = np.ones(N)
            conv = lam
            self._Lp, self._perm = ef[1][0].tocsr(), ef[1][1]
            Wt[:, iq] = self._Linv(Wt[:, iq].T.copy()).T
        W = Wt.T.copy()
        if Lc is None:
            W[iq] /= lam[:, None]
            Wt[:, iq] /= lx
        # the disturbance and the performance output
        Bw = np.zeros((n, 2 * m))
        Bw[iv, :m] = wts.force * Bd
        Bw[ic, :m] = wts.force * (Bc @ Dff)
        Bw[ic, m:] = wts.noise * Bc
        Cz = np.zeros((3 * m, n))
        Cz[:m, iq] = wts.position * Bd.T
        Cz[m:2 * m, iv] = wts.rate * Bd.T
        Cz[2 * m:, iq] = -wts.control * kp @ Bd.T
        Cz[2 * m:, ic] = -wts.control * Cc
        if Lc is not None:
            Cz[:, iq] = self._Linv(Cz[:, iq].T.copy()).T
        Cz0 = Cz.copy()
        if Lc is None:
            Cz[:, iq] /= lx
            Cz0[:, iq] /= lam
        self.N, self.m, self.p_out, self.nc, self.n = N, m, p_out, nc, n
        self.iq, self.iv, self.ic = iq, iv, ic
        self.K, self.M, self.D, self.Ac = K, M, D, Ac
        self.U, self.W, self.Wt, self.Bw, self.Cz, self.Cz0 = U, W, Wt, Bw, Cz, Cz0
        self.lx, self.lam, self.conv, self.Lc, self.LT = lx, lam, conv, Lc, LT
        self.pen = _Pencil(K, M, D, banded_max)

    def _Linv(self, Y: np.ndarray) -> np.ndarray:
        """``L^-1 Y`` with ``L^-1 = Lp^-1 P``."""
        from scipy.sparse.linalg import spsolve_triangular

        return spsolve_triangular(self._Lp, np.ascontiguousarray(Y[self._perm]), lower=True)

    def Emul(self, X: np.ndarray) -> np.ndarray:
        Y = X.copy()
        Y[self.iv] = self.M @ X[self.iv]
        return Y

    def Amul(self, X: np.ndarray) -> np.ndarray:
        iq, iv, ic = self.iq, self.iv, self.ic
        Y = np.empty_like(X)
        if self.Lc is not None:
            Y[iq] = self.LT @ X[iv]
            Y[iv] = -(self.Lc @ X[iq]) - self.D @ X[iv]
        else:
            Y[iq] = self.lam[:, None] * X[iv]
            Y[iv] = -(self.K @ (X[iq] / self.lam[:, None])) - self.D @ X[iv]
        Y[ic] = self.Ac @ X[ic]
        return Y + self.U @ (self.W.T @ X)

    def solve_pair(self, p: complex, RX: np.ndarray, RY: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A + p E)^-1 RX`` and ``(A + p E)'^-1 RY`` with one factorization of ``Z(-p)``."""
        iq, iv, ic, n, nc = self.iq, self.iv, self.ic, self.n, self.nc
        M, D, Lc, LT, lx, lam = self.M, self.D, self.Lc, self.LT, self.lx, self.lam
        U, W, Wt = self.U, self.W, self.Wt
        real = np.imag(p) == 0.0
        p = float(np.real(p)) if real else complex(p)
        PX = np.hstack([U, RX])
        PY = np.hstack([W, RY])

        def Mr(X: np.ndarray) -> np.ndarray:         # reduced right-hand sides for Z(-p)
            return p * (M @ X) - D @ X

        if Lc is not None:
            rx = p * PX[iv] + Lc @ PX[iq]
            ry = p * PY[iv] - Lc @ PY[iq]
        else:
            r1 = PX[iq] / lx[:, None]
            s1 = PY[iq] * lam[:, None]
            rx = Mr(r1) - PX[iv]
            ry = p * PY[iv] - s1
        sol = self.pen.solve(-p, np.hstack([rx, ry]))
        kx = PX.shape[1]
        x1 = sol[:, :kx]
        y2 = sol[:, kx:]
        SX = np.empty((n, kx), dtype=x1.dtype)
        if Lc is not None:
            SX[iv] = x1
            SX[iq] = (PX[iq] - LT @ x1) / p
        else:
            SX[iq] = lx[:, None] * x1
            SX[iv] = r1 - p * x1
        Ac_p = self.Ac + p * np.eye(nc)
        SX[ic] = np.linalg.solve(Ac_p, PX[ic]) if nc else PX[ic]
        SY = np.empty((n, PY.shape[1]), dtype=y2.dtype)
        SY[iv] = y2
        if Lc is not None:
            SY[iq] = (PY[iq] + LT @ y2) / p
        else:
            SY[iq] = (PY[iv] - Mr(y2)) / lam[:, None]
        SY[ic] = np.linalg.solve(Ac_p.T, PY[ic]) if nc else PY[ic]
        r = self.m + self.p_out
        SU, SRX = SX[:, :r], SX[:, r:]
        SW, SRY = SY[:, :r], SY[:, r:]
        VX = SRX - SU @ np.linalg.solve(np.eye(r) + Wt @ SU, Wt @ SRX)
        VY = SRY - SW @ np.linalg.solve(np.eye(r) + U.T @ SW, U.T @ SRY)
        return VX, VY

    def ritz(self, Q: np.ndarray) -> np.ndarray:
        """Ritz values of ``(A, E)`` on ``span Q``, mirrored into the open left half plane, one per pair."""
        Q, _ = np.linalg.qr(Q)
        H = Q.T @ self.Amul(Q)
        G = Q.T @ self.Emul(Q)
        ev = sla.eigvals(H, G)
        ev = ev[np.isfinite(ev)]
        ev = -np.abs(ev.real) + 1j * ev.imag
        ev = ev[np.abs(ev.real) > 0]
        # one of each conjugate pair (positive imaginary part), real ones as they are
        ev = np.where(np.abs(ev.imag) <= 1e-12 * np.abs(ev), ev.real + 0j, ev)
        ev = ev[ev.imag >= 0]
        ev = ev[(ev.real < 0) & (np.abs(ev.real) > 1e-14 * np.abs(ev))]
        out, seen = [], set()
        for z in ev:                              # duplicates to 1e-10 relative dropped
            key = (round(math.log(abs(z)), 10), round(float(np.angle(z)), 10))
            if key not in seen:
                seen.add(key)
                out.append(z)
        return np.array(out, dtype=complex)


class _Factor:
    """A growing low-rank factor ``Z`` (``Z Z'`` is the Gramian), column-compressed by QR + SVD when it grows."""

    def __init__(self, n: int, max_bytes: float) -> None:
        self.n, self.max_bytes = n, max_bytes
        self.Z = np.zeros((n, 0))
        self.new: list[np.ndarray] = []
        self.cols_new = 0
        self.limit = 400

    def add(self, z: np.ndarray) -> None:
        self.new.append(z)
        self.cols_new += z.shape[1]
        if (self.Z.shape[1] + self.cols_new) * self.n * 8.0 * 2 > self.max_bytes:
            raise MemoryError(f"lradi_h2: the low-rank factors need more than max_memory_bytes = "
                              f"{self.max_bytes / 1e9:.2f} GB ({self.Z.shape[1] + self.cols_new} columns of "
                              f"{self.n})")
        if self.cols_new > self.limit:
            self.compress()

    def compress(self) -> None:
        """Truncate ``Z`` to the singular values above ``1e-7`` of the largest (``Z Z'`` to 1e-14 relative).

        By the Gram matrix ``Z' Z`` (matrix products, no QR of the tall factor)."""
        Z = np.hstack([self.Z] + self.new)
        self.new, self.cols_new = [], 0
        G = Z.T @ Z
        ev, V = np.linalg.eigh(0.5 * (G + G.T))
        keep = ev > 1e-14 * max(float(ev[-1]), 0.0)
        self.Z = Z @ V[:, keep]
        self.limit = max(400, 2 * self.Z.shape[1])

    @property
    def blocks(self) -> list[np.ndarray]:
        return [self.Z] + self.new

    @property
    def rank(self) -> int:
        return self.Z.shape[1] + self.cols_new


def _energy_factor(K: Any) -> Any:
    """``(L, (Lp, perm))`` with ``K = L L'``, ``L = P' Lp`` (``Lp`` lower triangular, ``(P x) = x[perm]``), or None.

    A banded Cholesky factorization after reverse Cuthill-McKee (half-bandwidth at most 64); None when the
    band is wider or the factorization fails (``K`` singular or indefinite to rounding)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    Kc = K.tocsr()
    perm = np.asarray(reverse_cuthill_mckee(Kc, symmetric_mode=True))
    Kp = Kc[perm][:, perm].tocoo()
    u = int(np.max(np.abs(Kp.row - Kp.col))) if Kp.nnz else 0
    if u > 64:
        return None
    N = K.shape[0]
    ab = np.zeros((u + 1, N))
    low = Kp.row >= Kp.col
    ab[(Kp.row - Kp.col)[low], Kp.col[low]] = Kp.data[low]
    try:
        cb = sla.cholesky_banded(ab, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(cb)) or np.min(cb[0]) <= 0:
        return None
    offs = np.arange(u + 1)
    Lp = sp.diags([cb[d, :N - d] for d in offs], [-d for d in offs], shape=(N, N), format="csr")
    inv = np.argsort(perm)
    return Lp[inv].tocsr(), (Lp, perm)


def _bit_reverse(n: int) -> np.ndarray:
    """A spread-out visiting order of ``0..n-1`` (bisection order), so early shifts cover the whole range."""
    out, seen = [], set()
    k = 1
    while len(out) < n:
        for j in range(k + 1):
            i = int(round(j * (n - 1) / k)) if k else 0
            if i not in seen:
                seen.add(i)
                out.append(i)
        k *= 2
    rank = np.empty(n, dtype=int)
    rank[np.array(out)] = np.arange(n)
    return rank


def _estimate(ZX: _Factor, ZY: _Factor, WX: np.ndarray, WY: np.ndarray, a: float, b: float, conv: np.ndarray,
              N: int, rnd_rel: float) -> tuple[float, float, float, float, float]:
    WXc = WX.copy()
    WXc[:N] *= conv[:, None]                                          # to the dual's coordinates
    cP = sum(float(np.sum((z.T @ WXc) ** 2)) for z in ZY.blocks)    # ||Z_Y' W_X||^2
    cD = 0.0
    for z in ZX.blocks:                                               # ||W_Y' Z_X||^2
        zc = z.copy()
        zc[:N] *= conv[:, None]
        cD += float(np.sum((WY.T @ zc) ** 2))
    v1, v2 = a + cP, b + cD
    J2 = math.sqrt(max(v1, v2, 0.0))
    lower = J2
    e2 = cP + cD + abs(v1 - v2)
    err = e2 / (2.0 * J2) + rnd_rel * J2 if J2 > 0 else math.inf
    return J2, lower, err, cP + cD, abs(v1 - v2)
