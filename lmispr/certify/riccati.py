"""KYP certificates without semidefinite programming: Riccati solutions from the Hamiltonian.

``P_r`` is built without semidefinite programming: the stabilizing solution
``X`` of the Riccati equation ``X F + F' X - X G X - C_r' R_r^-1 C_r = 0``
(from the ordered real Schur form of the Hamiltonian) gives ``P_0 = -X``,
which makes the Schur complement of the KYP matrix zero; then
``P_r = P_0 + delta Delta`` with ``F_cl' Delta + Delta F_cl = -I``
(``F_cl = F - G X`` Hurwitz) makes it ``-delta I + delta^2 Delta G Delta``,
negative definite for ``0 < delta < 1 / ||Delta G Delta||``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.linalg as sla

from ..systems import symmetrize
from .analysis import AxisTest, _Analysis, _result
from .exact import _pr_analysis, _spr_analysis
from .reduction import feedthrough_split, symmetric_correction

__all__ = [
    "spr_riccati",
    "pr_riccati",
]


def _riccati_Pr(an: _Analysis) -> tuple[np.ndarray | None, str]:
    red = an.reduction
    assert red is not None
    N = red.A_r.shape[0]
    if N == 0:
        return np.zeros((0, 0)), "ok"
    if an.schur is None:
        try:
            T, Z, sdim = sla.schur(an.ham, output="real", sort="lhp")
        except (np.linalg.LinAlgError, ValueError) as exc:
            return None, f"ordered Schur form: {exc}"
    else:
        T, Z, sdim = an.schur
    if sdim != N:
        return None, f"the Hamiltonian has {sdim} stable eigenvalues, expected {N}"
    U1, U2 = Z[:N, :N], Z[N:, :N]
    try:
        cnd = np.linalg.cond(U1)
        if not np.isfinite(cnd) or cnd > 1e12:
            return None, f"ill-conditioned stable subspace (cond {cnd:.3g})"
        X = symmetrize(np.linalg.solve(U1.T, U2.T).T)
    except np.linalg.LinAlgError as exc:
        return None, f"stable subspace: {exc}"
    H = an.ham
    F = H[:N, :N]
    G = -H[:N, N:]
    Fcl = F - G @ X          # Hurwitz for the stabilizing solution (then Delta > 0; checked below)
    try:
        Delta = symmetrize(sla.solve_continuous_lyapunov(Fcl.T, -np.eye(N)))
    except (np.linalg.LinAlgError, ValueError) as exc:
        return None, f"Lyapunov solve: {exc}"
    if not np.all(np.isfinite(Delta)) or np.any(np.diag(Delta) <= 0):
        return None, "the Riccati closed loop is not Hurwitz"
    P0 = -X
    NG = symmetrize(Delta @ G @ Delta)
    nN = float(np.linalg.norm(NG))
    nD = max(float(np.linalg.norm(Delta)), 1e-300)
    base = 1.0 / nN if nN > 0 else max(float(np.linalg.norm(P0)), 1.0) / nD
    # choose delta by the margin of the reduced KYP matrix (congruent to the full one)
    Ar, Br, Cr, Dr = red.A_r, red.B_r, red.C_r, red.D_r
    Rr = Dr + Dr.T
    best, best_m = None, -np.inf
    for theta in (0.5, 0.15, 0.03):
        Pr = P0 + (theta * base) * Delta
        E = Pr @ Br - Cr.T
        Mr = np.block([[symmetrize(Pr @ Ar + Ar.T @ Pr), E], [E.T, -Rr]])
        lam = np.linalg.eigvalsh(-Mr)
        mm = float(lam[0] / max(float(np.max(np.abs(lam))), 1e-300))
        if mm > best_m:
            best, best_m = Pr, mm
    if not best_m > 0:
        return None, "no delta gave a negative definite reduced KYP matrix"
    return best, "ok"


def _finish_P(an: _Analysis, Ps: np.ndarray, null_dim: int) -> np.ndarray:
    """Map a scaled certificate back and polish the equality ``(P B - C') W2 = 0``."""
    P = an.scaling.P_to_original(Ps)
    if null_dim and P.size:
        d = an.data
        P = symmetric_correction(P, d.B, d.C, feedthrough_split(d.D, null_dim).W2)
    return P


def spr_riccati(sys: Any, **tolerances: float) -> tuple[AxisTest, np.ndarray | None]:
    """Exact SPR test and, when it holds, a KYP certificate from a Riccati equation.

    The certificate is for the realization passed in (after
    :func:`lmispr.systems.as_statespace_data`); it is *not* checked here
    (use :func:`lmispr.certify.check.check_kyp_certificate`, or
    :func:`lmispr.certify.certify_spr`, which checks it). ``P`` is None when
    the test does not hold or the construction fails; the reason is then in
    ``evidence["riccati"]``.

    Examples
    --------
    >>> from lmispr.certify.riccati import spr_riccati
    >>> res, P = spr_riccati(([[-1.0, 0.0], [0.0, -3.0]], [[1.0], [1.0]], [[1.0, 2.0]]))
    >>> res.holds, P.shape
    (True, (2, 2))
    """
    t0 = time.perf_counter()
    an = _spr_analysis(sys, tolerances, want_schur=True)
    P = None
    if an.holds is True:
        if an.data.nstates == 0:
            P = np.zeros((0, 0))
            an.evidence["riccati"] = "static"
        else:
            Pr, msg = _riccati_Pr(an)
            an.evidence["riccati"] = msg
            if Pr is not None:
                P = _finish_P(an, an.reduction.lift(Pr), an.null_dim)
    return _result(an, t0), P


def pr_riccati(sys: Any, *, delta: float = 2e-9, **tolerances: float) -> tuple[AxisTest, np.ndarray | None]:
    """Exact PR test and, when it holds for a Hurwitz ``A``, a non-strict certificate.

    When ``G`` is SPR the strict certificate of :func:`spr_riccati` is used.
    Otherwise the strict certificate of ``G + delta I`` (``delta`` relative
    to the gain of ``G``; SPR whenever ``G`` is PR and ``A`` is Hurwitz)
    satisfies the non-strict KYP inequality of ``G`` up to ``2 delta``, within
    the default ``pr_rtol`` of :func:`lmispr.certify.check.check_kyp_certificate`.
    ``P`` is None when this fails (for example for weak SPR systems with
    ``D = 0``, where the regularised Riccati equation is too ill-conditioned);
    use the LMI then.

    Examples
    --------
    >>> from lmispr.certify.riccati import pr_riccati
    >>> res, P = pr_riccati(([[-1.0]], [[1.0]], [[1.0]], [[0.5]]))
    >>> res.holds, P is not None
    (True, True)
    """
    t0 = time.perf_counter()
    an = _pr_analysis(sys, tolerances)
    P = None
    if an.holds is True:
        tols = dict(an.tols)
        s_res, s_P = spr_riccati(an.data, **tols)
        if s_res.holds is True and s_P is not None:
            an.evidence["riccati"] = "strict"
            P = s_P
        elif an.null_dim:
            an.evidence["riccati"] = "not attempted: D + D' is singular (use the LMI)"
        elif an.data.nstates:
            sc = an.scaling
            d = an.data
            dlt = delta * an.gref / sc.g ** 2
            shifted = (d.A, d.B, d.C, d.D + dlt * np.eye(d.ninputs))
            r2, P2 = spr_riccati(shifted, **tols)
            an.evidence["riccati"] = f"regularised (delta = {dlt:.3g}): {r2.evidence.get('riccati', r2.reason)}"
            if r2.holds is True and P2 is not None:
                P = P2
        else:
            P = np.zeros((0, 0))
    return _result(an, t0), P
