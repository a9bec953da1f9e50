"""The closed-form necessary conditions: stability, the feedthrough, ``CB`` and the high-frequency matrix."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.linalg as sla

from ..systems import symmetrize
from .analysis import _EPS, AxisTest, _Analysis, _result, _setup
from .frequency import FrequencyEvaluator
from .realization import hidden_mode_test
from .reduction import feedthrough_split, spr_reduction

__all__ = [
    "necessary_conditions",
]


def _hurwitz(an: _Analysis) -> bool:
    """Stability test; sets the verdict when it fails. Returns True to continue."""
    A = an.scaled.A
    lam = np.linalg.eigvals(A)
    i = int(np.argmax(lam.real))
    alpha = float(lam.real[i])
    htol = an.tols["hurwitz_tol"]
    c = an.scaling.c
    an.evidence["hurwitz_margin"] = -alpha
    if alpha < -htol:
        return True
    if alpha < 0 and _resolvably_stable(A, htol):
        # Below the relative tolerance but accurately negative (a lightly damped mode of a stiff
        # model, say -1e-5 next to ||A|| ~ 1e5): not a refutation; the certificate decides.
        an.evidence["hurwitz_margin_below_tol"] = True
        return True
    hid = hidden_mode_test(A, an.scaled.B, an.scaled.C, lam[i])
    hidden = [] if hid["controllable"] else ["uncontrollable"]
    if not hid["observable"]:
        hidden.append("unobservable")
    ev = {"eigenvalue_real": float(lam[i].real * c), "eigenvalue_imag": float(lam[i].imag * c),
          "real_part_threshold": float(-htol * c), "hidden": " and ".join(hidden) or None,
          "omega": float(abs(lam[i].imag) * c)}
    if an.strict:
        an.holds, an.reason = False, "not_hurwitz"
    elif alpha > htol:
        an.holds, an.reason = False, "unstable"
        ev["real_part_threshold"] = float(htol * c)
    else:
        an.holds, an.reason = None, "marginally_stable"
        # A passive realization (P > 0, non-strict KYP) maps every eigenvector x of an
        # imaginary-axis eigenvalue to a left eigenvector P x with C x = B' P x, so such a mode
        # is either both controllable and observable or neither; anything else refutes.
        for lam_i in lam[np.abs(lam.real) <= htol]:
            h = hidden_mode_test(A, an.scaled.B, an.scaled.C, lam_i)
            if h["controllable"] != h["observable"]:
                an.holds, an.reason = False, "hidden_marginal_mode"
                ev.update({"eigenvalue_real": float(lam_i.real * c), "eigenvalue_imag": float(lam_i.imag * c),
                           "omega": float(abs(lam_i.imag) * c),
                           "hidden": "uncontrollable" if not h["controllable"] else "unobservable",
                           "real_part_threshold": float(htol * c)})
                break
    an.evidence.update(ev)
    return False


def _resolvably_stable(A: np.ndarray, htol: float) -> bool:
    """Whether every eigenvalue with real part above ``-htol`` is negative beyond its error bound.

    The first-order error bound of a simple eigenvalue is ``eps ||A|| kappa`` with the condition
    number ``kappa = ||x|| ||y|| / |y^H x|`` (right and left eigenvectors); a margin of 100 times
    that bound is required. Defective or ill-conditioned eigenvalues fail the test.
    """
    lam, Y, X = sla.eig(A, left=True, right=True)
    nA = float(np.linalg.norm(A, 2))
    for i in np.flatnonzero(lam.real >= -htol):
        x, y = X[:, i], Y[:, i]
        den = abs(np.vdot(y, x))
        if not den > 0:
            return False
        kappa = float(np.linalg.norm(x) * np.linalg.norm(y) / den)
        if not lam[i].real < -100.0 * _EPS * nA * kappa:
            return False
    return True


def _static(an: _Analysis) -> None:
    D = an.scaled.D
    R = D + D.T
    lam = np.linalg.eigvalsh(R)
    nR = max(float(np.linalg.norm(R, 2)), 1e-300)
    tol = an.tols["tol"]
    an.evidence.update({"omega": float("inf"), "lambda_min": float(lam[0] / an.scaling.g ** 2),
                        "static": True})
    if an.strict:
        an.holds = bool(lam[0] > tol * nR)
        an.reason = "spr" if an.holds else "hermitian_part_not_positive_definite"
    else:
        an.holds = bool(lam[0] >= -tol * max(nR, 1.0))
        an.reason = "pr" if an.holds else "hermitian_part_negative"


def _channel_scaled_feedthrough(an: _Analysis) -> tuple[np.ndarray, float, float]:
    """``D + D'`` under the channel congruence ``S (D + D') S``, ``S = diag(s)``.

    ``s_i`` is ``c_i^-1/2`` with ``c_i = |D_ii| + ||B_i|| ||C_i||`` on the
    balanced realization: each channel at its own scale, so that a feedthrough
    violation that is tiny only next to another, much larger channel is still
    seen (congruence preserves the inertia). Returns ``s`` for the original
    ``D`` (``s' (D + D') s`` there equals the scaled matrix), ``lambda_min``
    of the scaled matrix and its norm.
    """
    B, C, D = an.scaled.B, an.scaled.C, an.scaled.D
    R = D + D.T
    c = np.abs(np.diag(D)) + np.linalg.norm(B, axis=0) * np.linalg.norm(C, axis=1)
    s = 1.0 / np.sqrt(np.maximum(c, np.finfo(float).tiny))
    Rs = symmetrize(s[:, None] * R * s[None, :])
    return s * an.scaling.g, float(np.linalg.eigvalsh(Rs)[0]), float(np.linalg.norm(Rs, 2))


def _refute_channel_feedthrough(an: _Analysis, threshold_rel: float) -> bool:
    """Refute ``D + D' >= 0`` channel by channel (see :func:`_channel_scaled_feedthrough`)."""
    if an.scaled.D.shape[0] < 2:
        return False
    s, lam, nrm = _channel_scaled_feedthrough(an)
    thr = -threshold_rel * max(nrm, 1.0)
    if lam < thr:
        an.holds, an.reason = False, "feedthrough_not_psd"
        an.evidence.update({"omega": float("inf"), "channel_scaling": s.tolist(),
                            "lambda_min_channel_scaled": lam, "threshold": thr})
        return True
    return False


def _spr_necessary(an: _Analysis) -> bool:
    """The closed-form necessary conditions of strict SPR; True to continue.

    ``A`` Hurwitz, ``D + D' >= 0``, ``C2 B2`` symmetric positive definite and
    ``D_r + D_r' > 0`` (the high-frequency condition). Builds the reduction.
    """
    t = an.tols
    tol = t["tol"]
    A, B, C, D = an.scaled.A, an.scaled.B, an.scaled.C, an.scaled.D
    n, m = A.shape[0], B.shape[1]
    sc = an.scaling
    if n == 0:
        _static(an)
        return False
    if not _hurwitz(an):
        return False
    # ---- feedthrough
    R = D + D.T
    lamR = np.linalg.eigvalsh(R)
    nR = float(np.linalg.norm(R, 2))
    rnd = 8.0 * (m + 1) * _EPS * max(nR, 1e-300)
    if lamR[0] < -rnd:
        an.holds, an.reason = False, "feedthrough_not_psd"
        an.evidence.update({"omega": float("inf"), "lambda_min": float(lamR[0] / sc.g ** 2),
                            "threshold": float(-rnd / sc.g ** 2)})
        return False
    if _refute_channel_feedthrough(an, 8.0 * (m + 1) * _EPS):
        return False
    null = lamR <= t["feedthrough_tol"] * an.gref
    k = int(np.sum(null))
    an.null_dim = k
    zeroed = bool(k and np.any(lamR[:k] > rnd))
    an.evidence["feedthrough_rank"] = m - k
    if k:
        W2 = feedthrough_split(D, k).W2
        B2, C2 = B @ W2, W2.T @ C
        M2 = C2 @ B2
        nM = max(float(np.linalg.norm(M2, 2)), 1.0)
        asym = float(np.linalg.norm(M2 - M2.T, 2))
        mu = float(np.linalg.eigvalsh(symmetrize(M2))[0])
        an.evidence["cb_min_eig"] = mu
        if asym > tol * nM:
            an.holds = None if zeroed else False
            an.reason = "cb_not_symmetric"
            an.evidence.update({"cb_asymmetry": asym, "threshold": tol * nM})
            _hf_witness(an)
            return False
        if mu <= tol * nM:
            an.holds = None if zeroed else False
            an.reason = "cb_not_positive_definite"
            an.evidence.update({"threshold": tol * nM})
            _hf_witness(an)
            return False
    red = spr_reduction(A, B, C, D, k)
    an.reduction = red
    if k:
        an.ev_r = FrequencyEvaluator(red.A_r, red.B_r, red.C_r, red.D_r)
    Rr = symmetrize(red.D_r + red.D_r.T)
    lamRr = np.linalg.eigvalsh(Rr)
    nRr = max(float(np.linalg.norm(Rr, 2)), 1.0)
    an.evidence["hf_min_eig"] = float(lamRr[0])
    if lamRr[0] <= tol * nRr:
        an.holds = None if zeroed else False
        an.reason = "high_frequency_condition"
        an.evidence.update({"threshold": tol * nRr, "weak": bool(lamRr[0] >= -tol * nRr)})
        _hf_witness(an)
        return False
    return True


def _hf_witness(an: _Analysis) -> None:
    """Look for a finite frequency where rho < 0 above the band of A (evidence only)."""
    lam = np.abs(np.linalg.eigvals(an.scaled.A))
    w = 4.0 * max(float(lam.max()) if lam.size else 1.0, 1.0)
    for _ in range(40):
        r, l = an.rho_G([w])
        if r[0] < 0:
            an.evidence.update({"omega": float(an.scaling.omega_to_original(w)),
                                "lambda_min": float(l[0] / an.scaling.g ** 2), "rho": float(r[0])})
            return
        w *= 4.0
    an.evidence.setdefault("omega", float("inf"))


def _pr_necessary(an: _Analysis) -> bool:
    """Closed-form necessary conditions of PR: stability (or marginal stability) and ``D + D' >= 0``."""
    t = an.tols
    A, D = an.scaled.A, an.scaled.D
    sc = an.scaling
    if A.shape[0] == 0:
        _static(an)
        return False
    stable = _hurwitz(an)
    if an.holds is False:
        return False
    R = D + D.T
    lamR = np.linalg.eigvalsh(R)
    an.null_dim = int(np.sum(lamR <= t["feedthrough_tol"] * an.gref))
    if lamR[0] < -t["tol"] * an.gref:
        an.holds, an.reason = False, "feedthrough_not_psd"
        an.evidence.update({"omega": float("inf"), "lambda_min": float(lamR[0] / sc.g ** 2),
                            "threshold": float(-t["tol"] * an.gref / sc.g ** 2)})
        _hf_witness(an)
        return False
    if _refute_channel_feedthrough(an, t["tol"]):
        _hf_witness(an)
        return False
    return stable


def necessary_conditions(sys: Any, *, strict: bool = True, **tolerances: float) -> AxisTest:
    """The closed-form necessary conditions, without the Hamiltonian.

    Strict: ``A`` Hurwitz, ``D + D' >= 0``, ``C2 B2 = (C2 B2)' > 0`` on the
    null space of ``D + D'`` (for ``D = 0``: ``CB = (CB)' > 0``), and the
    high-frequency matrix ``D_r + D_r' > 0`` (for ``D = 0``:
    ``-(CAB + (CAB)') > 0``). Non-strict: ``A`` without eigenvalues in the
    open right half-plane and ``D + D' >= 0``. ``holds`` is False with a
    witness when one fails, None when all pass (and True only for a static
    gain, which they decide).

    Examples
    --------
    >>> from lmispr.certify.conditions import necessary_conditions
    >>> necessary_conditions(([[-1.0, 0.0], [0.0, -2.0]], [[1.0], [1.0]], [[1.0, -1.0]])).reason
    'cb_not_positive_definite'
    """
    t0 = time.perf_counter()
    an = _setup(sys, strict, tolerances)
    go = _spr_necessary(an) if strict else _pr_necessary(an)
    if go:
        an.holds, an.reason = None, "necessary_conditions_hold"
    elif an.holds is None and not an.reason:
        an.reason = "necessary_conditions_hold"
    return _result(an, t0)
