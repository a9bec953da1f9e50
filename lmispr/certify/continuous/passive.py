"""Non-strict (PR) KYP certificates without semidefinite programming, including lossless and marginal cases.

A PR certificate is ``P > 0`` with ``(P B - C') W2 = 0`` and the compressed
KYP matrix ``<= 0`` (:mod:`lmispr.certify.numerics.reduction`). It is built on the
modal working realization (:mod:`lmispr.certify.numerics.working`), where ``A_w`` is
block diagonal. First, when every modal term ``C_k (s I - A_k)^-1 B_k`` is PR
by itself with ``P_k B_k = C_k'`` (a collocated structure with modal damping,
however light), the block-diagonal certificate of
:func:`modal_terms_certificate` is used: ``O(n)`` ``2 x 2`` problems, exact in
the damping ratio, no Riccati equation (an SPR system keeps its strict
Riccati certificate). Otherwise, in three steps:

1. **The lossless part.** The eigenvalues that are not negative beyond their
   error bounds (:mod:`lmispr.certify.numerics.working`; a non-strict test has refuted
   the decidedly unstable ones already) form a block ``A_0`` with no coupling
   to the rest, so ``G = G_0 + G_1`` with ``G_0`` lossless and ``G_1`` Hurwitz.
   ``G`` is PR exactly when ``G_0`` and ``G_1`` are (``G_0 + G_0^H = 0`` on
   the axis). ``P_0`` solves the linear equations ``A_0' P_0 + P_0 A_0 = 0``,
   ``P_0 B_0 = C_0'`` (least squares per cluster of equal eigenvalues, after
   which the residuals and ``P_0 > 0`` are required), and
   ``P = blkdiag(P_0, P_1)``: a collocated undamped structure is PR with
   ``P_0`` its energy matrix.
2. **The Hurwitz part, ``D + D'`` nonsingular.** The strict Riccati
   certificate of :mod:`lmispr.certify.continuous.riccati` when ``G_1`` is SPR, else the
   strict certificate of ``G_1 + delta I`` (SPR whenever ``G_1`` is PR), which
   satisfies the non-strict inequality of ``G_1`` up to ``2 delta``: within the
   ``pr_rtol`` of :func:`~lmispr.certify.checks.kyp.check_kyp_certificate`.
3. **The Hurwitz part, ``D + D'`` singular** (for example ``D = 0``). With
   ``M2 = C2 B2`` symmetric positive definite, the exact reduction of
   :mod:`lmispr.certify.numerics.reduction` gives a system ``K`` of order ``n - k``
   whose KYP matrix is congruent to that of ``G_1``; the zeros of ``G_1`` are
   the poles of ``K``, so a zero on the imaginary axis (a mass-spring chain's
   zero at DC) is a lossless pole of ``K``. ``K`` is certified by steps 1 to 3
   on its own modal working realization, and its ``P_r`` lifts to ``P_1``.

When a step does not apply (a defective marginal eigenvalue, ``M2`` not
decidedly definite, a failed Riccati solution), no certificate is returned
and the caller falls back to the LMI.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ...systems import StateSpaceData, symmetrize
from ..numerics.analysis import AxisTest, _result
from ..checks.kyp import cb_uncertainty
from ..numerics.decisions import DECISION_FACTOR, EPS, gamma, norm_bound
from .exact import _pr_analysis, _spr_analysis
from ..numerics.markov import cb_definiteness, cb_symmetry
from ..numerics.reduction import feedthrough_split, polish_equality, spr_reduction, symmetric_correction
from .riccati import certificate_to_given, strict_working_certificate
from ..numerics.working import WorkingRealization, working_realization

__all__ = ["lossless_certificate", "modal_terms_certificate", "pr_working_certificate", "cb_allowance",
           "pr_riccati"]

#: Recursion depth of step 3 (``K`` of ``K`` ...).
_MAX_DEPTH = 3


def _clusters(lam: np.ndarray, scale: float) -> list[np.ndarray]:
    """Group states whose eigenvalues (imaginary parts) agree to ``1e-8`` relative."""
    key = np.abs(lam.imag)
    order = np.argsort(key, kind="stable")
    groups: list[list[int]] = []
    for i in order:
        if groups and abs(key[i] - key[groups[-1][-1]]) <= 1e-8 * max(key[i], scale):
            groups[-1].append(int(i))
        else:
            groups.append([int(i)])
    return [np.array(g) for g in groups]


def _sym_basis(k: int) -> list[np.ndarray]:
    out = []
    for i in range(k):
        for j in range(i, k):
            E = np.zeros((k, k))
            E[i, j] = E[j, i] = 1.0
            out.append(E)
    return out


def lossless_certificate(A0: Any, B0: Any, C0: Any, eigenvalues: Any, *, rtol: float = 1e-8,
                         scale: float | None = None) -> tuple[np.ndarray | None, dict[str, float]]:
    """``P_0 > 0`` with ``A_0' P_0 + P_0 A_0 = 0`` and ``P_0 B_0 = C_0'`` for a block-diagonal lossless ``A_0``.

    ``eigenvalues`` are those of ``A_0`` per state (the working
    realization's). The equations are solved by least squares on each cluster
    of equal eigenvalues (the blocks of different eigenvalues of ``P_0`` vanish);
    ``P_0`` is returned when both relative residuals are below ``rtol`` and
    every cluster's ``P`` is positive definite, else None; the Lyapunov
    residual is relative to ``||P|| max(||A_c||, scale)`` (``scale``, by
    default the largest eigenvalue modulus, is the frequency scale of the
    whole system: a cluster of eigenvalues at zero has ``||A_c||`` at
    rounding level). The second value holds the residuals.

    Examples
    --------
    >>> import numpy as np
    >>> A0 = np.array([[0.0, 2.0], [-2.0, 0.0]])
    >>> P0, res = lossless_certificate(A0, [[0.0], [3.0]], [[0.0, 3.0]], [2j, -2j])
    >>> P0.round(12).tolist()
    [[1.0, 0.0], [0.0, 1.0]]
    """
    A0, B0, C0 = (np.asarray(X, dtype=float) for X in (A0, B0, C0))
    lam = np.asarray(eigenvalues, dtype=complex)
    n, m = B0.shape
    P0 = np.zeros((n, n))
    worst = {"lyapunov_residual": 0.0, "PB_residual": 0.0}
    if scale is None:
        scale = float(np.max(np.abs(lam))) if lam.size else 0.0
    scale = max(float(scale), 1e-300)
    for idx in _clusters(lam, scale):
        k = idx.size
        if k > 40:
            return None, {"cluster_size": float(k)}
        Ac, Bc, Cc = A0[np.ix_(idx, idx)], B0[idx], C0[:, idx]
        nA = max(float(np.linalg.norm(Ac)), scale)
        nB = max(float(np.linalg.norm(Bc)), 1e-300)
        basis = _sym_basis(k)
        Mop = np.column_stack([np.concatenate([((Ac.T @ E + E @ Ac) / nA).ravel(), ((E @ Bc) / nB).ravel()])
                               for E in basis])
        rhs = np.concatenate([np.zeros(k * k), (Cc.T / nB).ravel()])
        sol = np.linalg.lstsq(Mop, rhs, rcond=None)[0]
        Pc = sum(x * E for x, E in zip(sol, basis))
        # the solutions form an affine set: move along the projection of I onto its directions
        _, sv, Vt = np.linalg.svd(Mop)
        null = Vt[int(np.sum(sv > 1e-10 * max(float(sv[0]) if sv.size else 0.0, 1e-300))):]
        if null.shape[0] and np.linalg.eigvalsh(symmetrize(Pc))[0] <= 0:
            eye_c = np.array([np.trace(E) for E in basis])
            N = sum(x * E for x, E in zip(null.T @ (null @ eye_c), basis))
            scale_n = max(float(np.linalg.norm(Pc)), 1.0) / max(float(np.linalg.norm(N)), 1e-300)
            for t in (1e-3, 1e-1, 1.0, 10.0, 1e3):
                if np.linalg.eigvalsh(symmetrize(Pc + t * scale_n * N))[0] > 0:
                    Pc = Pc + t * scale_n * N
                    break
        nP = max(float(np.linalg.norm(Pc)), 1e-300)
        lyap = float(np.linalg.norm(Ac.T @ Pc + Pc @ Ac)) / max(nA * nP, 1e-300)
        pb = float(np.linalg.norm(Pc @ Bc - Cc.T)) / max(float(np.linalg.norm(Cc)), 1e-300)
        worst["lyapunov_residual"] = max(worst["lyapunov_residual"], lyap)
        worst["PB_residual"] = max(worst["PB_residual"], pb)
        ev = np.linalg.eigvalsh(symmetrize(Pc))
        if not (lyap <= rtol and pb <= rtol and ev[0] > 1e-12 * max(ev[-1], 1e-300)):
            return None, worst
        P0[np.ix_(idx, idx)] = symmetrize(Pc)
    return P0, worst


def _least_damped(M: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """The least-squares ``x = (a, d, q)`` of ``M x = rhs`` with the smallest ``hypot(d, q) / a`` on its line.

    With a one-dimensional null space ``x = x0 + t z`` and
    ``hypot(d, q) / a`` has a single stationary point, from a linear equation
    in ``t``: ``t = (|u|^2 a_1 - (u . v) a_0) / (|v|^2 a_0 - (u . v) a_1)`` with
    ``u = (d_0, q_0)``, ``v = (d_1, q_1)``. Otherwise the minimum-norm solution.
    """
    x0, _, rank, sv = np.linalg.lstsq(M, rhs, rcond=None)
    if rank != 2:
        return x0
    z = np.linalg.svd(M)[2][-1]
    a0, a1 = float(x0[0]), float(z[0])
    u, v = x0[1:], z[1:]
    den = float(v @ v) * a0 - float(u @ v) * a1
    if den == 0.0:
        return x0
    t = (float(u @ u) * a1 - float(u @ v) * a0) / den
    x = x0 + t * z
    return x if x[0] > 0 else x0


def modal_terms_certificate(work: WorkingRealization, *, rtol: float = 1e-8
                            ) -> tuple[np.ndarray | None, dict[str, float]]:
    """A block-diagonal PR certificate when every modal term of ``G`` is PR with ``P_k B_k = C_k'``.

    In the modal working realization ``G(s) = D + sum_k C_k (s I - A_k)^-1 B_k``
    with ``A_k`` a ``1 x 1`` block ``lambda`` or a ``2 x 2`` block
    ``sigma I + omega J`` (``J = [[0, 1], [-1, 0]]``). For a ``2 x 2`` block
    write ``P_k = a (I + S)`` with ``S`` symmetric and traceless; then
    ``P_k J - J P_k`` is traceless symmetric of the same norm as ``a S`` and
    orthogonal to it, so

    ``-(P_k A_k + A_k' P_k)`` has the eigenvalues ``2 a (-sigma +- |lambda| ||S||)``:

    it is positive semidefinite exactly when ``||S|| <= zeta = -sigma / |lambda|``
    (the damping ratio), and ``P_k > 0`` when ``||S|| < 1``. ``P_k B_k = C_k'``
    is linear in ``(a, S)`` (three unknowns) and is solved by least squares,
    choosing along the solution line (single input) the point of smallest
    ``||S|| / a`` (:func:`_least_damped`);
    a ``1 x 1`` block needs ``p_k B_k = C_k'`` with ``p_k > 0``. When every
    block has such a ``P_k`` (relative residual below ``rtol``, ``a > 0`` and
    ``||S|| <= zeta`` up to ``rtol``) the block-diagonal ``P`` satisfies
    ``P A_w + A_w' P <= 0`` and ``P B_w = C_w'``: with ``D + D' >= 0`` it is a PR
    certificate of the whole system (the KYP matrix is
    ``blkdiag(P A_w + A_w' P, -(D + D'))``).

    This is the energy certificate of a collocated structure with modal
    damping (each mode a PR term ``s b b' / (s^2 + 2 zeta omega s + omega^2)``):
    it needs no Riccati equation, so it does not degrade with the damping (a
    damping ratio of ``1e-7`` is resolved by the block's own ``2 x 2``
    arithmetic), and it costs ``O(n m^2)``. Clusters (dense blocks of size
    above two) and terms that are not PR on their own return None (the
    caller uses the general construction). The second value holds the worst
    residual and the smallest damping slack ``zeta - ||S||`` found.

    Examples
    --------
    >>> import numpy as np
    >>> from lmispr.systems import as_statespace_data
    >>> from lmispr.certify.numerics.working import working_realization
    >>> # s / (s^2 + 2e-7 s + 1): a mode with damping ratio 1e-7, collocated
    >>> w = working_realization(as_statespace_data(([[0.0, 1.0], [-1.0, -2e-7]], [[0.0], [1.0]], [[0.0, 1.0]])))
    >>> P, info = modal_terms_certificate(w)
    >>> bool(P is not None and np.linalg.eigvalsh(P)[0] > 0)
    True
    >>> bool(np.allclose(P @ w.system.B, w.system.C.T))
    True
    """
    W = work.system
    n, m = W.B.shape
    info = {"PB_residual": 0.0, "damping_slack": float("inf")}
    if work.kind != "modal" or not work.blocks or n == 0:
        return None, info
    A, B, C = W.A, W.B, W.C
    P = np.zeros((n, n))
    for i0, k in work.blocks:
        Bk, Ck = B[i0:i0 + k], C[:, i0:i0 + k].T            # k x m each
        nb = float(np.linalg.norm(Bk)) + float(np.linalg.norm(Ck))
        if nb == 0.0:                                      # a mode seen by nobody: any positive storage
            lam_k = A[i0:i0 + k, i0:i0 + k]
            if float(np.max(np.linalg.eigvals(lam_k).real)) > 0.0:
                return None, info
            P[i0:i0 + k, i0:i0 + k] = np.eye(k)
            continue
        if k == 1:
            if A[i0, i0] > 0.0:
                return None, info
            bb = float(Bk[0] @ Bk[0])
            if bb == 0.0:
                return None, info
            p = float(Bk[0] @ Ck[0]) / bb
            res = float(np.linalg.norm(p * Bk[0] - Ck[0])) / nb
            if not (p > 0.0 and res <= rtol):
                return None, {**info, "PB_residual": res}
            P[i0, i0] = p
            info["PB_residual"] = max(info["PB_residual"], res)
            continue
        if k != 2:
            return None, info
        sig, om = float(A[i0, i0]), float(A[i0, i0 + 1])
        b1, b2 = Bk[0], Bk[1]
        M = np.vstack([np.column_stack([b1, b1, b2]), np.column_stack([b2, -b2, b1])])   # (a, d, q)
        rhs = np.concatenate([Ck[0], Ck[1]])
        x = _least_damped(M, rhs)
        a, d, q = (float(v) for v in x)
        res = float(np.linalg.norm(M @ x - rhs)) / nb
        mod = max(float(np.hypot(sig, om)), 1e-300)
        zeta = -sig / mod
        slack = zeta - float(np.hypot(d, q)) / a if a > 0 else -np.inf
        info["PB_residual"] = max(info["PB_residual"], res)
        info["damping_slack"] = min(info["damping_slack"], slack)
        # the block is known only to its eigenvalue's relative error bound: a damping ratio and an angle
        # between B_k and C_k' below it are not resolved by the data (the KYP check then decides)
        unres = 10.0 * float(np.max(work.eigenvalue_bounds[i0:i0 + 2])) / mod
        if not (a > 0.0 and res <= rtol and slack >= -max(rtol, unres)):
            return None, info
        P[i0:i0 + 2, i0:i0 + 2] = [[a + d, q], [q, a - d]]
    return P, info


def _hurwitz_blocks(work: WorkingRealization, extra: float = 0.0) -> np.ndarray:
    """Per state: is its block of ``A_w`` Hurwitz beyond the rounding of its own eigenvalues?

    The bounds are those of the blocks themselves (``4 eps |lambda|`` for the
    normal ``1 x 1`` and ``2 x 2`` blocks, the block's eigenvector condition
    times ``gamma_4k ||A_k||`` for a cluster block), or, if larger, the
    eigenvalue's error as one of the given system, capped at
    ``max(0.1 |lambda|, gamma_(n+2) rho(A))`` (a larger bound says nothing
    about the side of the axis): an undamped mode of rotated stiff data,
    computed at ``-2e-7`` with a bound of ``4e-6``, and a zero at DC of a
    reduced system, computed as ``-2e-16``, are on the axis. ``extra`` is an
    absolute uncertainty of the eigenvalues added by forming the system (the
    rounding of an exact reduction). A block of the given coordinates (no modal
    form) is one block.
    """
    A = work.system.A
    n = A.shape[0]
    blocks = work.blocks or ((0, n),)
    out = np.zeros(n, dtype=bool)
    rho = float(np.max(np.abs(work.eigenvalues))) if n else 0.0
    for i0, k in blocks:
        Ak = A[i0:i0 + k, i0:i0 + k]
        lam, V = np.linalg.eig(Ak)
        if k <= 2 and work.kind == "modal":
            bnd = 4.0 * EPS * np.abs(lam)
        else:
            kap = float(np.linalg.cond(V)) if np.all(np.isfinite(V)) else np.inf
            bnd = kap * gamma(4 * k) * norm_bound(Ak) * np.ones(k)
        # plus the error of the eigenvalue as one of the given system (capped at rounding of the spectral radius)
        given = float(np.max(work.eigenvalue_bounds[i0:i0 + k]))
        cap = max(0.1 * float(np.min(np.abs(lam))), gamma(n + 2) * rho)
        bnd = np.maximum(bnd, max(min(given, cap), extra))
        out[i0:i0 + k] = bool(np.all(-lam.real > bnd))
    return out


def _hurwitz_pr(sys: StateSpaceData, work: WorkingRealization, tols: dict[str, float], delta: float,
                depth: int, cb_allow: float) -> tuple[np.ndarray | None, str, AxisTest | None]:
    """Steps 2 and 3 for a Hurwitz realization ``sys`` with working realization ``work`` (``T = I``).

    ``cb_allow`` is an asymmetry of ``C2 B2`` that the data cannot resolve
    (the rounding bound of the given coordinates, see
    :func:`~lmispr.certify.numerics.markov.cb_symmetry`); ``sys`` is then treated as
    symmetric up to it.
    """
    an = _spr_analysis(sys, tols, want_schur=True, work=work)
    if an.holds is True:
        P, msg = strict_working_certificate(an)
        if P is not None:
            return P, "strict", None
    k = feedthrough_split(sys.D, tol=tols["feedthrough_tol"], scale=an.gref / an.scaling.g ** 2).null_dim
    if k == 0:
        dlt = delta * an.gref / an.scaling.g ** 2
        shifted = StateSpaceData(sys.A, sys.B, sys.C, sys.D + dlt * np.eye(sys.ninputs))
        an2 = _spr_analysis(shifted, tols, want_schur=True, work=work.restrict(shifted))
        if an2.holds is not True:
            return None, f"regularised (delta = {dlt:.3g}): {an2.reason}", (an2 if an2.holds is False else None)
        P, msg = strict_working_certificate(an2)
        return P, f"regularised (delta = {dlt:.3g}): {msg}", None
    split = feedthrough_split(sys.D, k)
    sym = cb_symmetry(sys, split)
    if not (sym.holds is True or sym.value <= DECISION_FACTOR * cb_allow) or \
            cb_definiteness(sys, split, tols["tol"]).holds is not True:
        return None, "C2 B2 is not decidedly symmetric positive definite", None
    if depth >= _MAX_DEPTH:
        return None, "reduction depth exceeded", None
    red = spr_reduction(sys.A, sys.B, sys.C, sys.D, k)
    K = StateSpaceData(red.A_r, red.B_r, red.C_r, red.D_r)
    wk = working_realization(K)
    # the rounding of forming K = V' Pi A V, amplified by ||Pi|| <= 1 + ||B2|| ||M2^-1 C2|| (see _zeros)
    B2 = sys.B @ split.W2
    amp = 1.0 + float(np.linalg.norm(B2, 2) * np.linalg.norm(np.linalg.solve(red.M2, red.C2), 2))
    extra = amp * gamma(sys.nstates + 2 * k) * norm_bound(sys.A)
    Pr_w, msg, ref = pr_working_certificate(wk, tols, delta, depth + 1, extra=extra)
    if Pr_w is None:
        return None, f"reduced: {msg}", None
    P = symmetric_correction(red.lift(wk.P_to_given(Pr_w)), sys.B, sys.C, split.W2)
    return P, f"reduced: {msg}", None


def pr_working_certificate(work: WorkingRealization, tols: dict[str, float], delta: float = 2e-9, depth: int = 0,
                           cb_allow: float = 0.0, extra: float = 0.0
                           ) -> tuple[np.ndarray | None, str, AxisTest | None]:
    """A PR certificate of ``work.system`` (steps 1 to 3 of the module docstring).

    Returns ``(P_w, message, refutation)``: ``P_w`` (None on failure) and, when
    a sub-test refuted positive realness of the Hurwitz part, its
    :class:`AxisTest` (a frequency witness that the caller confirms on the
    whole system). ``cb_allow``: see :func:`_hurwitz_pr`; ``extra``: see
    :func:`_hurwitz_blocks`.

    Examples
    --------
    >>> from lmispr.certify.numerics.analysis import DEFAULTS
    >>> from lmispr.certify.numerics.working import working_realization
    >>> from lmispr.systems import as_statespace_data
    >>> w = working_realization(as_statespace_data(([[0.0, 1.0], [-4.0, 0.0]], [[0.0], [1.0]], [[0.0, 1.0]])))
    >>> P, msg, _ = pr_working_certificate(w, dict(DEFAULTS))       # s/(s^2 + 4): lossless
    >>> msg.split(",")[0], bool(P is not None)
    ('invariant subspaces: 1 modal terms', True)
    """
    W = work.system
    lam = work.eigenvalues
    if W.nstates == 0:
        return np.zeros((0, 0)), "static", None
    stable = _hurwitz_blocks(work, extra)
    if depth == 0 and work.kind == "modal":
        Pm, info = modal_terms_certificate(work)
        if Pm is not None:
            if np.all(stable):        # an SPR system keeps its strict certificate (it has a margin)
                an = _spr_analysis(W, tols, want_schur=True, work=work.restrict(W))
                if an.holds is True:
                    P, _ = strict_working_certificate(an)
                    if P is not None:
                        return P, "strict", None
            return Pm, (f"invariant subspaces: {len(work.blocks)} modal terms, each PR "
                        f"(PB residual {info['PB_residual']:.2g}, damping slack {info['damping_slack']:.2g})"), None
    if np.all(stable):
        return _hurwitz_pr(W, work.restrict(W), tols, delta, depth, cb_allow)
    if work.kind != "modal":
        # no modal form (a defective eigenvalue, as a double pole): its eigenvalue bound is unresolvable, not a
        # sign of an axis eigenvalue; try the Hurwitz construction, whose certificate the caller checks
        P, msg, ref = _hurwitz_pr(W, work.restrict(W), tols, delta, depth, cb_allow)
        if P is not None or ref is not None:
            return P, msg, ref
        return None, f"marginal or undecided eigenvalues without a modal working realization ({msg})", None
    ax, hw = np.flatnonzero(~stable), np.flatnonzero(stable)
    P0, res = lossless_certificate(W.A[np.ix_(ax, ax)], W.B[ax], W.C[:, ax], lam[ax],
                                   scale=float(np.max(np.abs(lam))))
    if P0 is None:
        return None, f"lossless part: no P0 ({res})", None
    P = np.zeros((W.nstates, W.nstates))
    P[np.ix_(ax, ax)] = P0
    msg = f"lossless part of order {ax.size}"
    if hw.size:
        sub = StateSpaceData(W.A[np.ix_(hw, hw)], W.B[hw], W.C[:, hw], W.D)
        P1, m1, ref = _hurwitz_pr(sub, work.restrict(sub, hw), tols, delta, depth, cb_allow)
        if P1 is None:
            return None, f"{msg}; Hurwitz part: {m1}", ref
        P[np.ix_(hw, hw)] = P1
        msg += f"; Hurwitz part: {m1}"
    k = feedthrough_split(W.D, tol=tols["feedthrough_tol"], scale=max(float(np.linalg.norm(W.D, 2)), 1.0)).null_dim
    if k:
        # the blocks meet (P B - C') W2 = 0 each to their own rounding; polish the assembled P as one
        # (a correction at that level is far inside the non-strict slack pr_rtol of the check)
        P = polish_equality(P, W, k)
    return P, msg, None


def cb_allowance(given: StateSpaceData, tols: dict[str, float], work: WorkingRealization | None = None) -> float:
    """:func:`~lmispr.certify.checks.kyp.cb_uncertainty` of ``given`` and its working realization.

    Examples
    --------
    >>> from lmispr.certify.numerics.analysis import DEFAULTS
    >>> from lmispr.systems import as_statespace_data
    >>> bool(cb_allowance(as_statespace_data(([[-1.0]], [[1.0]], [[1.0]])), dict(DEFAULTS)) < 1e-14)
    True
    """
    k = feedthrough_split(given.D, tol=tols["feedthrough_tol"],
                          scale=max(float(np.linalg.norm(given.D, 2)), 1.0)).null_dim
    if work is None or work.identity:
        return cb_uncertainty(given, None, None, k)
    return cb_uncertainty(given, work.system, work.T, k)


def pr_riccati(sys: Any, *, delta: float = 2e-9, **tolerances: float) -> tuple[AxisTest, np.ndarray | None]:
    """Exact PR test and, when it holds, a non-strict certificate (see the module docstring).

    For a Hurwitz ``A`` the exact test of :func:`lmispr.certify.continuous.exact.pr_test`
    decides; for a marginally stable ``A`` the certificate of the lossless
    split does (``evidence["riccati"]`` says which step built it). ``P`` is
    for the realization passed in, not checked here, and None when the
    construction fails (use the LMI then).

    Examples
    --------
    >>> from lmispr.certify.continuous.passive import pr_riccati
    >>> res, P = pr_riccati(([[-1.0]], [[1.0]], [[1.0]], [[0.5]]))
    >>> res.holds, P is not None
    (True, True)
    >>> res, P = pr_riccati(([[0.0]], [[1.0]], [[2.0]]))                 # 2/s: lossless
    >>> res.reason, P.round(12).tolist()
    ('marginally_stable', [[2.0]])
    """
    t0 = time.perf_counter()
    an = _pr_analysis(sys, tolerances)
    P = None
    if an.holds is True or (an.holds is None and an.reason == "marginally_stable"):
        P_w, msg, _ = pr_working_certificate(an.work, an.tols, delta, cb_allow=cb_allowance(an.given, an.tols, an.work))
        an.evidence["riccati"] = msg
        if P_w is not None:
            an.null_dim = feedthrough_split(an.given.D, tol=an.tols["feedthrough_tol"],
                                            scale=an.gref / an.scaling.g ** 2).null_dim
            P = certificate_to_given(an, P_w)
    return _result(an, t0), P
