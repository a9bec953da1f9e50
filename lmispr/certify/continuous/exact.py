"""The exact imaginary-axis (Hamiltonian) test for strict and non-strict positive realness.

For a realization with ``D + D' > 0`` the Hermitian part
``Phi(jw) = G(jw) + G(jw)^H`` is singular exactly at the frequencies ``w``
for which ``jw`` is an eigenvalue of the Hamiltonian matrix
(see :func:`hamiltonian_matrix`)

.. math::

    H = \\begin{bmatrix} F & -B R^{-1} B^T \\\\ C^T R^{-1} C & -F^T \\end{bmatrix},
    \\qquad F = A - B R^{-1} C, \\quad R = D + D^T,

so, with ``A`` Hurwitz and ``R > 0``, ``G`` is strictly positive real if and
only if ``H`` has no eigenvalue on the imaginary axis: an ``O(n^3)`` test.

For singular ``D + D'`` the test is applied to the exact reduction of
:mod:`lmispr.certify.numerics.reduction`, whose feedthrough is definite.
"""

from __future__ import annotations

import time
from typing import Any, Mapping

import numpy as np
import scipy.linalg as sla

from ...systems import symmetrize
from ..numerics.analysis import _EPS, AxisTest, _Analysis, _result, _setup
from ..numerics.conditions import _pr_necessary, _spr_necessary
from ..numerics.sweep import _pr_violation, _scan, _strict_violation
from . import subspace

__all__ = [
    "hamiltonian_matrix",
    "spr_test",
    "pr_test",
]


def hamiltonian_matrix(A: Any, B: Any, C: Any, D: Any) -> np.ndarray:
    """The Hamiltonian whose imaginary eigenvalues are the zeros of ``G + G~``.

    ``H = [[F, -B R^-1 B'], [C' R^-1 C, -F']]`` with ``R = D + D'`` (which
    must be invertible) and ``F = A - B R^-1 C``. Its stable invariant
    subspace gives the stabilizing solution of
    ``X F + F' X - X B R^-1 B' X - C' R^-1 C = 0``.

    Examples
    --------
    >>> import numpy as np
    >>> H = hamiltonian_matrix([[-1.0]], [[1.0]], [[1.0]], [[1.0]])
    >>> np.sort(np.linalg.eigvals(H).real).tolist()
    [-1.414213562373095, 1.414213562373095]
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    D = np.asarray(D, dtype=float)
    R = D + D.T
    RiC = np.linalg.solve(R, C)
    RiBt = np.linalg.solve(R, B.T)
    F = A - B @ RiC
    G = symmetrize(B @ RiBt)
    Q = symmetrize(C.T @ RiC)
    return np.block([[F, -G], [Q, -F.T]])


def _near_axis(lam: np.ndarray, scale: float, axis_tol: float) -> np.ndarray:
    return np.abs(lam.real) <= axis_tol * np.abs(lam) + 10.0 * np.sqrt(_EPS) * scale


def _quasi_triangular_eigvals(T: np.ndarray) -> np.ndarray:
    """Eigenvalues of a real quasi-triangular (Schur) matrix from its diagonal blocks."""
    N = T.shape[0]
    out = np.empty(N, dtype=complex)
    i = 0
    while i < N:
        if i + 1 < N and T[i + 1, i] != 0.0:
            a, b, c, d = T[i, i], T[i, i + 1], T[i + 1, i], T[i + 1, i + 1]
            tr, det = a + d, a * d - b * c
            disc = complex(tr * tr / 4.0 - det)
            r = np.sqrt(disc)
            out[i], out[i + 1] = tr / 2.0 + r, tr / 2.0 - r
            i += 2
        else:
            out[i] = T[i, i]
            i += 1
    return out


def _spr_analysis(sys: Any, tols: Mapping[str, Any], want_schur: bool, work: Any = None) -> _Analysis:
    an = _setup(sys, True, tols, work)
    if not _spr_necessary(an):
        return an
    t = an.tols
    tol, axis_tol = t["tol"], t["axis_tol"]
    n, k = an.scaled.nstates, an.null_dim
    sc = an.scaling
    red = an.reduction
    N = n - k
    cands: list[tuple[float, float, str]] = []
    if N:
        if k:
            cached = getattr(an, "zeros_of_G", None)
            z = cached[1] if cached is not None and cached[0] is red.A_r else np.linalg.eigvals(red.A_r)
            sel = _near_axis(z, 1.0, axis_tol)
            for zz in z[sel]:
                cands.append((abs(float(zz.imag)), max(10 * abs(float(zz.real)), 1e-6 * abs(zz), 1e-9),
                              "zero_of_G"))
        H = hamiltonian_matrix(red.A_r, red.B_r, red.C_r, red.D_r)
        an.ham = H
        hn = float(np.linalg.norm(H, 1))
        lamH = None
        from_eigenvalues = want_schur and N >= subspace.EIGENVECTOR_MIN_STATES and an.work.kind == "modal"
        if want_schur and not from_eigenvalues:
            try:
                T, Z, sdim = sla.schur(H, output="real", sort="lhp")
                an.schur = (T, Z, int(sdim))
                lamH = _quasi_triangular_eigvals(T)
            except (np.linalg.LinAlgError, ValueError) as exc:   # reordering failed (near-axis eigenvalues)
                an.evidence["schur"] = str(exc)
        if lamH is None:
            lamH = np.linalg.eigvals(H)
        if from_eigenvalues:       # the stable subspace follows from them (continuous.subspace)
            an.ham_eigenvalues = lamH
        sel = _near_axis(lamH, hn, axis_tol)
        for ll in lamH[sel]:
            if ll.imag >= 0:
                cands.append((float(ll.imag), max(10 * abs(float(ll.real)), 1e-6 * abs(ll), 1e-9),
                              "hamiltonian"))
        an.evidence["near_axis_eigenvalues"] = int(np.sum(sel))
        an.evidence["hamiltonian_size"] = int(H.shape[0])
    rmin, wmin, lmin, src, nev = _scan(an, cands)
    an.evidence["evaluations"] = nev
    if rmin <= tol:
        _strict_violation(an, wmin, rmin, src, tol)
        return an
    if N and k and an.evidence.get("zeros_max_real", -1.0) > axis_tol:
        an.holds, an.reason = None, "inconsistent_zeros"
        return an
    an.holds, an.reason = True, "spr"
    an.evidence.update({"min_rho": rmin, "omega_min_rho": float(sc.omega_to_original(wmin))})
    return an


def _pr_analysis(sys: Any, tols: Mapping[str, Any], work: Any = None) -> _Analysis:
    an = _setup(sys, False, tols, work)
    if not _pr_necessary(an):
        return an
    t = an.tols
    tol, axis_tol = t["tol"], t["axis_tol"]
    A, B, C, D = an.scaled.A, an.scaled.B, an.scaled.C, an.scaled.D
    n = A.shape[0]
    sc = an.scaling
    R = D + D.T
    lamR = np.linalg.eigvalsh(R)
    cands: list[tuple[float, float, str]] = []
    if lamR[0] > np.sqrt(tol) * an.gref:
        H = hamiltonian_matrix(A, B, C, D)
        lam = np.linalg.eigvals(H)
        hn = float(np.linalg.norm(H, 1))
        src = "hamiltonian"
    else:
        # zeros of Phi = G + G~ from its Rosenbrock pencil (QZ); infinite eigenvalues are dropped
        Ab = np.block([[A, np.zeros((n, n))], [np.zeros((n, n)), -A.T]])
        Bb = np.vstack([B, C.T])
        Cb = np.hstack([C, -B.T])
        Mp = np.block([[Ab, Bb], [Cb, R]])
        Ep = np.zeros_like(Mp)
        Ep[:2 * n, :2 * n] = np.eye(2 * n)
        alpha, beta = sla.eigvals(Mp, Ep, homogeneous_eigvals=True)
        hn = float(np.linalg.norm(Mp, 1))
        fin = np.abs(beta) > 1e3 * _EPS * np.abs(alpha) + 1e-300
        lam = alpha[fin] / beta[fin]
        lam = lam[np.abs(lam) < 1e8 * max(hn, 1.0)]
        src = "pencil"
    sel = _near_axis(lam, hn, axis_tol)
    for ll in lam[sel]:
        if ll.imag >= 0:
            cands.append((float(ll.imag), max(10 * abs(float(ll.real)), 1e-6 * abs(ll), 1e-9), src))
    an.evidence["near_axis_eigenvalues"] = int(np.sum(sel))
    # a finer grid as well: for PR the sign of lambda_min between candidates matters
    rmin, wmin, lmin, src, nev = _scan(an, cands, np.logspace(-4, 4, 41))
    an.evidence["evaluations"] = nev
    if rmin < -tol:
        _pr_violation(an, wmin, rmin, src, tol)
        return an
    an.holds, an.reason = True, "pr"
    an.evidence.update({"min_rho": rmin, "omega_min_rho": float(sc.omega_to_original(wmin))})
    return an


def spr_test(sys: Any, **tolerances: float) -> AxisTest:
    """The exact strict positive realness test (verdict only, no certificate).

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction or tuple
        ``(A, B, C)`` means ``D = 0``; ``(A, B, C, D)``; square.
    **tolerances
        ``tol`` (default 1e-9): a value ``rho(w) <= tol`` of the normalised
        Hermitian part, and a normalised eigenvalue ``<= tol`` of ``CB`` or of
        the high-frequency matrix, count as violations. ``hurwitz_tol``
        (1e-9): ``A`` is Hurwitz when ``max Re lambda(A) < -hurwitz_tol
        ||A||`` (balanced). ``axis_tol`` (1e-5): relative distance from the
        imaginary axis below which a Hamiltonian eigenvalue is a candidate.
        ``feedthrough_tol`` (1e-12): eigenvalues of ``D + D'`` below it
        (relative) are treated as zero.

    Returns
    -------
    AxisTest

    Examples
    --------
    >>> from lmispr.certify.continuous.exact import spr_test
    >>> spr_test(([[-1.0]], [[1.0]], [[1.0]])).holds
    True
    >>> r = spr_test(([[0.0, 1.0], [-1.0, -0.2]], [[0.0], [1.0]], [[0.0, 1.0]]))
    >>> r.holds, r.reason, round(r.evidence["omega"], 6)
    (False, 'zero_not_in_open_lhp', 0.0)
    """
    t0 = time.perf_counter()
    return _result(_spr_analysis(sys, tolerances, want_schur=False), t0)


def pr_test(sys: Any, **tolerances: float) -> AxisTest:
    """The exact non-strict positive realness test for a Hurwitz realization.

    ``holds`` is True when ``A`` is Hurwitz and
    ``lambda_min(G(jw) + G(jw)^H) >= -tol * 2 ||G(jw)||`` at every frequency
    (checked at the zeros of ``G + G~`` on the imaginary axis, between them,
    and on a grid). It is None for a marginally stable ``A`` (eigenvalues on
    the imaginary axis), for which only the KYP LMI can decide. Tolerances as
    in :func:`spr_test`.

    Examples
    --------
    >>> from lmispr.certify.continuous.exact import pr_test
    >>> pr_test(([[0.0, 1.0], [-1.0, -0.2]], [[0.0], [1.0]], [[0.0, 1.0]])).holds
    True
    >>> pr_test(([[-1.0]], [[1.0]], [[-1.0]])).holds
    False
    """
    t0 = time.perf_counter()
    return _result(_pr_analysis(sys, tolerances), t0)
