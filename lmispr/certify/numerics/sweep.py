"""Frequency sweeps of the Hermitian part: the scan that refines candidates, the sweep test, plots.

A sweep supplies evidence and refutations; it never certifies.
Numerical decisions. Near-axis eigenvalues are only *candidates*: the
decision is made by evaluating ``rho(w) = lambda_min(Phi(jw)) / (2 ||G(jw)||)``
(for a scalar ``g`` this is ``cos(arg g(jw))``) at the candidates, at
``w = 0``, at the geometric midpoints between them, and on a local
refinement, and a violation is reported with the frequency where it was
found. For singular ``D + D'`` the ``rho`` that decides is that of ``K``
(whose Hermitian part, unlike that of ``G``, does not decay at high
frequency, and is positive exactly where that of ``G`` is), except at the
zeros of ``G``, where ``G``'s own is used. All thresholds are relative and are applied to a realization that is
balanced and normalised by exact powers of two
(:func:`lmispr.certify.numerics.realization.scale_realization`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize_scalar

from ...systems import as_real_number, as_real_vector, as_statespace_data
from .analysis import _RHO_FLOOR, AxisTest, _Analysis, _result, _setup
from .conditions import _pr_necessary, _spr_necessary
from .decisions import DECISION_FACTOR, Decision, decide, gamma, gamma_estimate
from .frequency import FrequencyEvaluator, bounded_response, hermitian_margin, refined_response
from .realization import scale_realization
from .working import working_realization

__all__ = [
    "sweep_grid",
    "sweep_test",
    "frequency_decision",
    "frequency_verdict",
    "hermitian_part",
    "frequency_sweep",
    "FrequencySweep",
]


def sweep_grid(A: Any, points_per_decade: int = 40, extra: Any = ()) -> np.ndarray:
    """An adaptive frequency grid for a realization with state matrix ``A``.

    ``w = 0``, a logarithmic grid from ``0.01`` times the smallest to ``100``
    times the largest eigenvalue modulus of ``A`` (at least one decade either
    side of one when ``A`` is small), ``points_per_decade`` points per
    decade, plus the moduli and imaginary parts of the eigenvalues (the
    resonances) and any ``extra`` frequencies. Sorted, unique.

    Examples
    --------
    >>> w = sweep_grid([[-1.0]], 10)
    >>> float(w[0]), bool(w[-1] >= 100.0), bool(1.0 in w)
    (0.0, True, True)
    """
    A = np.asarray(A, dtype=float)
    lam = np.linalg.eigvals(A) if A.size else np.zeros(0)
    mods = np.abs(lam)
    nz = mods[mods > 0]
    lo = 0.01 * (float(nz.min()) if nz.size else 1.0)
    hi = 100.0 * (float(nz.max()) if nz.size else 1.0)
    lo, hi = min(lo, 0.1), max(hi, 10.0)
    lo = max(lo, 1e-12 * hi)
    ndec = np.log10(hi / lo)
    npts = int(min(max(points_per_decade * ndec, 10), 4000))
    w = np.concatenate([[0.0], np.logspace(np.log10(lo), np.log10(hi), npts), nz,
                        np.abs(lam.imag[lam.imag != 0]), np.atleast_1d(np.asarray(extra, dtype=float))])
    w = w[np.isfinite(w) & (w >= 0)]
    return np.unique(w)


def _metric(an: _Analysis, src: str):
    return an.rho_G if src == "zero_of_G" else an.rho


def _refine(an: _Analysis, lo: float, hi: float, src: str = "") -> tuple[float, float, float]:
    """Minimise rho on ``[lo, hi]`` (bounded Brent); returns ``(omega, rho, lambda_min)``."""
    f = _metric(an, src)
    lo = max(lo, 0.0)
    if not hi > lo:
        r, lam = f([lo])
        return lo, float(r[0]), float(lam[0])
    res = minimize_scalar(lambda w: min(float(f([w])[0][0]), 1e3), bounds=(lo, hi), method="bounded",
                          options={"xatol": max(1e-13 * hi, 1e-300), "maxiter": 60})
    w = float(res.x)
    r, lam = f([w])
    return w, float(r[0]), float(lam[0])


def _scan(an: _Analysis, candidates: list[tuple[float, float, str]], grid: np.ndarray | None = None
          ) -> tuple[float, float, float, str, int]:
    """Evaluate rho at candidates, midpoints and a grid, and refine where it is small.

    ``candidates`` holds ``(omega, width, source)``: each candidate whose rho
    is below 0.5 is refined on ``omega +- width``; so are the (up to six
    lowest) local minima of rho along the sorted evaluation points. Returns
    the minimum ``(rho, omega, lambda_min, source, n_evaluations)`` in
    scaled units.
    """
    pts: list[tuple[float, str]] = [(0.0, "omega=0")]
    pts += [(c[0], c[2]) for c in candidates]
    ws = sorted({c[0] for c in candidates if c[0] > 0})
    if ws:
        allw = [0.0] + ws
        pts += [(float(np.sqrt(a * b)) if a > 0 else b / 2.0, "midpoint") for a, b in zip(allw[:-1], allw[1:])]
        pts.append((2.0 * ws[-1], "midpoint"))
    if grid is not None:
        pts += [(float(w), "grid") for w in grid]
    wv = np.array([p[0] for p in pts])
    rho, lam = an.rho(wv)
    gsel = np.array([p[1] == "zero_of_G" for p in pts])
    if np.any(gsel):
        rho[gsel], lam[gsel] = an.rho_G(wv[gsel])
    nev = int(wv.size)
    i = int(np.argmin(rho))
    best = (float(rho[i]), float(wv[i]), float(lam[i]), pts[i][1])
    jobs: list[tuple[float, float, str]] = []
    for (w, width, src), r in zip(candidates, rho[1:1 + len(candidates)]):
        if r < 0.5:
            jobs.append((w - width, w + width, src))
    order = np.argsort(wv, kind="stable")
    ws_sorted, rs_sorted = wv[order], rho[order]
    loc = [j for j in range(ws_sorted.size)
           if rs_sorted[j] < 0.5 and (j == 0 or rs_sorted[j] <= rs_sorted[j - 1])
           and (j == ws_sorted.size - 1 or rs_sorted[j] <= rs_sorted[j + 1])]
    loc = sorted(loc, key=lambda j: rs_sorted[j])[:6]
    for j in loc:
        lo = ws_sorted[j - 1] if j > 0 else 0.0
        hi = ws_sorted[j + 1] if j + 1 < ws_sorted.size else 2.0 * ws_sorted[j] + 1e-3
        jobs.append((float(lo), float(hi), pts[int(order[j])][1]))
    for lo, hi, src in jobs:
        wr, rr, lr = _refine(an, lo, hi, src)
        nev += 30
        if rr < best[0]:
            best = (rr, wr, lr, src)
    return best + (nev,)


def frequency_decision(an: _Analysis, w_s: float, src: str = "") -> dict[str, float]:
    """The Hermitian-part margin at ``w_s`` (scaled units) by dense solves, with its error bound.

    On ``G`` (the working realization, with the bound of
    :func:`~lmispr.certify.numerics.frequency.bounded_response` plus the similarity
    term of :meth:`WorkingRealization.transfer_bound`, so that it is a
    statement about the given system), or on the reduced system ``K`` when
    that is the decision metric (its bound amplified by
    ``1 + ||B2|| ||M2^-1 C2||``, the growth of rounding in forming ``K``).
    Returns the numbers of :func:`~lmispr.certify.numerics.frequency.hermitian_margin`
    and ``metric``.

    Examples
    --------
    >>> from lmispr.certify.numerics.analysis import _setup
    >>> an = _setup(([[-1.0]], [[1.0]], [[1.0]]), True, {})
    >>> m = frequency_decision(an, 0.0)
    >>> round(m["lam"], 12), bool(m["bound"] < 1e-14), m["metric"]
    (2.0, True, 'G')
    """
    reduced = an.ev_r is not None and src != "zero_of_G"
    if reduced:
        red = an.reduction
        n = red.A_r.shape[0]
        G, Mag, E = bounded_response(red.A_r, red.B_r, red.C_r, red.D_r, 1j * w_s)
        B2 = an.scaled.B @ red.W2
        E = E * (1.0 + float(np.linalg.norm(B2, 2) * np.linalg.norm(np.linalg.solve(red.M2, red.C2), 2)))
        E_est = E * (gamma_estimate(4 * n) / gamma(4 * n))
    else:
        W = an.data
        n = W.nstates
        w = float(an.scaling.omega_to_original(w_s))
        G, Mag, E, X, Y = bounded_response(W.A, W.B, W.C, W.D, 1j * w, solutions=True)
        sim = an.work.transfer_bound(X, Y)
        E_est = E * (gamma_estimate(4 * n) / gamma(4 * n)) + sim
        E = E + sim
    out = hermitian_margin(G, Mag, E, _RHO_FLOOR, E_est)
    out["metric"] = "reduced" if reduced else "G"
    return out


def frequency_verdict(an: _Analysis, w_s: float, src: str, strict: bool) -> tuple[dict[str, float], Decision]:
    """Decide the Hermitian part at ``w_s`` (scaled units) against the tolerance and its error bound.

    Strict: a violation is ``lambda <= 2 tol ||S Mag S||`` (the tolerance
    times the magnitude of the summed terms), decided by
    :func:`~lmispr.certify.numerics.decisions.decide` on the numbers of
    :func:`frequency_decision`; when the reduced system has a pole there (a
    zero of ``G``) and does not decide, ``G``'s own margin is tried
    (``m["metric"]`` says which decided). Non-strict: ``lambda < -2 tol mu``.
    Returns the numbers and the :class:`~lmispr.certify.numerics.decisions.Decision`
    (``holds`` False: a violation).

    Examples
    --------
    >>> from lmispr.certify.numerics.analysis import _setup
    >>> an = _setup(([[0.0, 1.0], [-1.0, -0.2]], [[0.0], [1.0]], [[0.0, 1.0]]), True, {})   # zero at DC
    >>> frequency_verdict(an, 0.0, "zero_of_G", True)[1].holds
    False
    """
    tol = an.tols["tol"]

    def one(source: str) -> tuple[dict[str, float], Decision]:
        m = frequency_decision(an, w_s, source)
        thr = 2.0 * tol * m["nmag"] if strict else -2.0 * tol * m["mu"]
        return m, decide(m["lam"], thr, m["bound"], estimate=m["estimate"])

    m, d = one(src)
    if strict and d.holds is not False and m["metric"] == "reduced":
        m2, d2 = one("zero_of_G")
        if d2.holds is False:
            m, d = m2, d2
    if d.holds is None and m["metric"] == "G" and not an.work.identity:
        # the bound of the working realization carries its similarity (large for a near-defective spectrum):
        # the same frequency in the given coordinates has a rounding bound of its own, without it
        mg = given_frequency_decision(an, w_s)
        thr = 2.0 * tol * mg["nmag"] if strict else -2.0 * tol * mg["mu"]
        dg = decide(mg["lam"], thr, mg["bound"], estimate=mg["estimate"])
        if dg.holds is not None:
            m, d = mg, dg
    return m, d


def given_frequency_decision(an: _Analysis, w_s: float) -> dict[str, float]:
    """:func:`frequency_decision` of ``G`` in the given coordinates (dense LU solves), without any similarity term.

    The working realization moves the ill-conditioning of the given
    coordinates into ``T``, and its bound then contains the similarity
    residual seen through ``||T^-1||``: for a near-defective spectrum (a
    series connection with a double pole, ``cond T ~ 1e8``) that swamps a
    plain violation. ``G(j w)`` by a backward-stable solve in the given
    coordinates has the bound of
    :func:`~lmispr.certify.numerics.frequency.bounded_response` alone, which depends on
    ``||(j w I - A)^-1||`` (an intrinsic quantity away from the poles), not
    on an eigenvector basis. ``metric`` is ``"G_given"``.

    Examples
    --------
    >>> from lmispr.certify.numerics.analysis import _setup
    >>> an = _setup(([[-1.0]], [[1.0]], [[1.0]]), True, {})
    >>> m = given_frequency_decision(an, 0.0)
    >>> round(m["lam"], 12), m["metric"]
    (2.0, 'G_given')
    """
    g = an.given
    n = g.nstates
    w = float(an.scaling.omega_to_original(w_s))
    G, Mag, E = bounded_response(g.A, g.B, g.C, g.D, 1j * w)
    out = hermitian_margin(G, Mag, E, _RHO_FLOOR, E * (gamma_estimate(4 * n) / gamma(4 * n)) if n else E)
    out["metric"] = "G_given"
    if n and not abs(out["lam"]) > out["bound"]:
        # the a-priori bound of the solve swamps the margin: correct G by its residual in extended precision
        # and bound the error a posteriori (badly scaled models, ||A|| = 1e14)
        ref = refined_response(g.A, g.B, g.C, g.D, 1j * w)
        if ref is not None:
            r = hermitian_margin(ref[0], ref[1], ref[2], _RHO_FLOOR, ref[2])
            # only a clear violation is taken from it: G + G^H negative beyond the bound. A margin that is
            # positive but below the tolerance stays undecided (the certificate decides), as before
            if r["bound"] < out["bound"] and r["lam"] + r["bound"] < 0:
                out = dict(r, metric="G_given", refined=True)
    return out


def _set_violation(an: _Analysis, w_s: float, rho: float, src: str, tol: float, source: str | None,
                   strict: bool) -> None:
    """Set the verdict of a test whose ``rho`` at ``w_s`` crossed its threshold (see :func:`frequency_verdict`).

    A decided violation refutes (``hermitian_part_not_positive_definite``
    for strict, ``hermitian_part_negative`` for non-strict tests); otherwise
    the test is undecided (``hermitian_part_margin_below_tol`` or
    ``hermitian_part_undecided``): ``G(jw) + G(jw)^H`` is then positive
    definite beyond rounding (only by less than the tolerance), or the bound
    swamps the margin, and the certificate decides.
    """
    d = _witness_decision(an, w_s, rho, src, source, tol, strict)
    if d.holds is False and not strict and not _beyond_pr_tolerance(an, w_s):
        # the witness was chosen in the metric relative to |G(j w)|; the frequency of the most negative
        # Hermitian part itself is tried before the test is left undecided
        w2 = _most_negative_frequency(an)
        below = an.evidence.get("pr_violation_below_tolerance")
        if w2 is None or w2 == w_s:
            an.holds, an.reason = None, "hermitian_part_undecided"
            return
        rho2 = float(an.rho_G([w2])[0][0])
        d = _witness_decision(an, w2, rho2, src, "most negative Hermitian part", tol, strict)
        # a frequency found by minimising a computed value is biased towards its rounding errors: this witness
        # must stand out of its bound by the decision factor, not only by the bound itself
        clear = d.value + DECISION_FACTOR * d.bound <= d.threshold
        if d.holds is False and not (clear and _beyond_pr_tolerance(an, w2)):
            an.holds, an.reason = None, "hermitian_part_undecided"
            return
        an.evidence["pr_violation_first_witness"] = below
    if d.holds is False:
        an.holds, an.reason = False, ("hermitian_part_not_positive_definite" if strict else "hermitian_part_negative")
    else:
        an.holds, an.reason = None, ("hermitian_part_margin_below_tol" if strict else "hermitian_part_undecided")


def _witness_decision(an: _Analysis, w_s: float, rho: float, src: str, source: str | None, tol: float,
                      strict: bool) -> Decision:
    """:func:`frequency_verdict` at ``w_s``, with the witness and the decision's numbers in the evidence."""
    an.evidence.update(an.witness(w_s, rho, src))
    an.evidence.update({"source": source or src, "threshold": tol if strict else -tol})
    m, d = frequency_verdict(an, w_s, src, strict)
    if m["metric"] in ("G", "G_given"):
        an.evidence["metric"] = "G"
    if m["metric"] == "G_given":
        an.evidence["witness_coordinates"] = "given"
    an.evidence.update({"lambda_scaled": m["lam"], "lambda_scaled_error_bound": m["bound"],
                        "lambda_scaled_threshold": d.threshold})
    return d


def _most_negative_frequency(an: _Analysis) -> float | None:
    """The scaled frequency where ``lambda_min(G + G^H)`` itself (not relative to ``|G|``) is smallest.

    On a logarithmic grid of 241 points over ``[1e-6, 1e6]`` (the scaled system has ``||A|| ~ 1``) and the
    poles' imaginary parts, refined by a bounded scalar search between the grid neighbours; None when no
    finite value is negative.
    """
    lam = an.work.eigenvalues / an.scaling.c
    grid = np.unique(np.concatenate([np.logspace(-6, 6, 241), np.abs(lam.imag[np.abs(lam.imag) > 0])]))
    vals = np.array(an.ev.lambda_min(grid), dtype=float)
    vals[~np.isfinite(vals)] = np.inf
    i = int(np.argmin(vals))
    if not vals[i] < 0:
        return None
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    if hi > lo:
        def f(x: float) -> float:
            v = float(an.ev.lambda_min([float(np.exp(x))])[0])
            return v if np.isfinite(v) else np.inf
        r = minimize_scalar(f, bounds=(float(np.log(lo)), float(np.log(hi))), method="bounded",
                            options={"xatol": 1e-6})
        if r.success and np.isfinite(r.fun) and r.fun < vals[i]:
            return float(np.exp(r.x))
    return float(grid[i])


def _beyond_pr_tolerance(an: _Analysis, w_s: float) -> bool:
    """Is ``lambda_min(G(j w) + G(j w)^H)`` below ``-2 tol`` times the reference gain of ``G``?

    A non-strict (PR) violation is decided in a metric scaled to the size of ``G`` *at that frequency*. Where
    ``G`` itself vanishes (a zero at ``s = 0`` of a velocity-output structure, ``G(0) = 0`` exactly in the
    model) that metric sees the rounding of the stored data as a violation: ``-1e-13`` at ``w = 4e-9`` for a
    mass-spring chain moved by a dense similarity, a system whose PR certificate passes the check. PR verdicts
    are made at a relative tolerance either way (the certificate's ``pr_rtol``), so a refutation also needs
    the Hermitian part negative beyond ``2 tol`` (``tol``, default 1e-9) of the reference gain
    ``gref / g^2`` (``max(1, ||D||)`` of the scaled realization, in the given units), evaluated in the given
    coordinates (:func:`~lmispr.certify.numerics.frequency.bounded_response`). Otherwise the test is
    undecided, with ``evidence["pr_violation_below_tolerance"]``.
    """
    g = an.given
    w = float(an.scaling.omega_to_original(w_s))
    try:
        G, _, E = bounded_response(g.A, g.B, g.C, g.D, 1j * w)
    except (np.linalg.LinAlgError, ValueError):
        return True                    # the frequency test decided; this extra test has nothing to add
    if not np.all(np.isfinite(G)):
        return True                    # at a pole: the frequency test decided without this number
    ref = 2.0 * float(an.tols["tol"]) * an.gref / an.scaling.g ** 2
    lam = _hermitian_min(G)
    snapped = _snap_marginal_poles(an, G, w)
    if snapped is None:
        an.evidence["pr_violation_below_tolerance"] = {"lambda_min": lam, "threshold": -ref, "omega": w,
                                                       "why": "at a marginal pole"}
        return False
    lam_s = _hermitian_min(snapped)
    # with a marginal pole moved, the rest of G must stand out of the evaluation's own error bound (it grows
    # like 1 / |w - Im lambda|^2 near the pole, where the rounding of the data is amplified): by the decision
    # factor, as the most negative frequency was searched for
    bnd = 2.0 * float(np.linalg.norm(E)) if snapped is not G else 0.0
    if lam < -ref and lam_s < -ref - DECISION_FACTOR * bnd:
        return True
    an.evidence["pr_violation_below_tolerance"] = {"lambda_min": lam, "lambda_min_axis_poles": lam_s,
                                                   "error_bound": bnd, "threshold": -ref, "omega": w}
    return False


def _hermitian_min(G: np.ndarray) -> float:
    """``lambda_min(G + G^H)``."""
    return float(np.linalg.eigvalsh(G + G.conj().T)[0])


def _snap_marginal_poles(an: _Analysis, G: np.ndarray, w: float) -> np.ndarray | None:
    """``G(j w)`` with every marginal pole moved onto the imaginary axis; None at such a pole.

    A marginal eigenvalue (``|Re lambda| <= hurwitz_tol rho(A)``) is on the axis by the tolerance convention,
    but its rounded real part ``a`` still adds ``Re r / (j w - lambda) ~ -r a / (w - Im lambda)^2`` to the
    Hermitian part near it: for a rigid-body mode
    whose minimal realization has its pole at ``+4e-10``, ``-0.67`` at ``w = 1e-6``. A non-strict violation
    must survive the term's removal: ``r_k = (C v_k)(w_k^H B) / (w_k^H v_k)`` from the eigenvectors of the
    working realization, and ``G - sum_k r_k (1 / (j w - lambda_k) - 1 / (j w - j Im lambda_k))``; ``G``
    itself (the same object) when no pole was moved.
    """
    lam = an.work.eigenvalues
    if not lam.size:
        return G
    thr = float(an.tols["hurwitz_tol"]) * float(np.max(np.abs(lam)))
    marg = [i for i in range(lam.size) if abs(lam[i].real) <= thr]       # on the axis by the Hurwitz tolerance
    if not marg:
        return G
    W = an.data
    try:
        ev, VL, VR = sla.eig(W.A, left=True, right=True)
    except (np.linalg.LinAlgError, ValueError):
        return None
    out = np.array(G, dtype=complex)
    free = np.ones(ev.size, dtype=bool)            # each eigenvalue of W.A matched once
    moved = False
    for i in marg:
        k = int(np.argmin(np.where(free, np.abs(ev - lam[i]), np.inf)))
        free[k] = False
        z = ev[k]
        d = 1j * w - 1j * z.imag
        if abs(d) <= 1e3 * max(abs(z.real), thr, 1e-300):
            return None                # at the pole itself: no value to decide with
        v, u = VR[:, k], VL[:, k]
        den = np.vdot(u, v)
        if not abs(den) > 1e-6 * float(np.linalg.norm(u) * np.linalg.norm(v)):
            # numerically defective (a Jordan block on the axis: a double integrator): no simple pole to move,
            # and no PR system has one; the violation is decided on G as it is
            continue
        r = np.outer(W.C @ v, u.conj() @ W.B) / den
        out -= r * (1.0 / (1j * w - z) - 1.0 / d)
        moved = True
    return out if moved else G


def _strict_violation(an: _Analysis, w_s: float, rho: float, src: str, tol: float, source: str | None = None) -> None:
    """:func:`_set_violation` of a strict test (``rho <= tol``)."""
    _set_violation(an, w_s, rho, src, tol, source, True)


def _pr_violation(an: _Analysis, w_s: float, rho: float, src: str, tol: float, source: str | None = None) -> None:
    """:func:`_set_violation` of a non-strict test (``rho < -tol``)."""
    _set_violation(an, w_s, rho, src, tol, source, False)


def sweep_test(sys: Any, *, strict: bool = True, points_per_decade: int = 40, **tolerances: float) -> AxisTest:
    """Necessary conditions plus a dense frequency sweep: it refutes, it never certifies.

    After :func:`necessary_conditions`, the normalised Hermitian part ``rho``
    (of the reduced system for strict tests with singular ``D + D'``, see
    :class:`_Analysis`) is evaluated on :func:`sweep_grid` (including the
    zeros of ``G`` for strict tests) and refined at its lowest local minima.
    ``holds`` is False with the frequency of a violation (``rho <= tol`` for
    strict, ``rho < -tol`` for non-strict tests), and otherwise None.

    Examples
    --------
    >>> from lmispr.certify.numerics.sweep import sweep_test
    >>> r = sweep_test(([[0.0, 1.0], [-1.0, -0.1]], [[0.0], [1.0]], [[-1.0, 1.0]]))
    >>> r.holds, r.reason
    (False, 'hermitian_part_not_positive_definite')
    """
    t0 = time.perf_counter()
    an = _setup(sys, strict, tolerances)
    go = _spr_necessary(an) if strict else _pr_necessary(an)
    if not go:
        if an.holds is None and an.reason == "marginally_stable" and not strict:
            pass            # a marginally stable system can still be refuted by the sweep
        else:
            return _result(an, t0)
    tol = an.tols["tol"]
    extra: list[float] = []
    cands: list[tuple[float, float, str]] = []
    if strict and an.reduction is not None and an.null_dim and an.reduction.A_r.size:
        z = np.linalg.eigvals(an.reduction.A_r)
        for zz in z:
            cands.append((abs(float(zz.imag)), max(10 * abs(float(zz.real)), 1e-6 * abs(zz), 1e-9), "zero_of_G"))
    grid = sweep_grid(an.scaled.A, points_per_decade, extra)
    rmin, wmin, lmin, src, nev = _scan(an, cands, grid)
    an.evidence["evaluations"] = nev
    viol = rmin <= tol if strict else rmin < -tol
    source = "sweep" if src in ("grid", "midpoint", "omega=0") else src
    if viol and strict:
        _strict_violation(an, wmin, rmin, src, tol, source)
    elif viol:
        _pr_violation(an, wmin, rmin, src, tol, source)
    else:
        an.holds = None
        an.reason = "no_violation_found"
        an.evidence.update({"min_rho": rmin, "omega_min_rho": float(an.scaling.omega_to_original(wmin))})
    return _result(an, t0)


def _working_evaluator(data: Any) -> tuple[Any, Any, FrequencyEvaluator]:
    """The scaled working realization of ``data``, its scaling and a frequency evaluator for it."""
    work = working_realization(data)
    sd, sc = scale_realization(work.system, balance=work.kind == "given")
    return sd, sc, FrequencyEvaluator(sd.A, sd.B, sd.C, sd.D, blocks=work.blocks if work.kind == "modal" else None)


def hermitian_part(sys: Any, w: Any) -> np.ndarray:
    """``G(j w) + G(j w)^H`` at the frequencies ``w``.

    Returns an array of shape ``(len(w), m, m)``, or ``(m, m)`` for a scalar
    ``w``. The evaluation uses the working realization
    (:mod:`lmispr.certify.numerics.working`), scaled by powers of two.

    Examples
    --------
    >>> from lmispr.certify import hermitian_part
    >>> hermitian_part(([[-1.0]], [[1.0]], [[1.0]]), 1.0)
    array([[1.+0.j]])
    """
    data = as_statespace_data(sys, "sys", square=True)
    scalar = np.ndim(w) == 0
    wv = as_real_vector(w, "w")
    sd, sc, ev = _working_evaluator(data)
    H = ev.hermitian(sc.omega_to_scaled(wv)) / sc.g ** 2
    _check_no_axis_pole(H, wv)
    return H[0] if scalar else H


def _check_no_axis_pole(values: np.ndarray, w: np.ndarray) -> None:
    """A non-finite frequency response means ``j w`` is (numerically) a pole of ``G``: say so."""
    bad = ~np.all(np.isfinite(values.reshape(values.shape[0], -1)), axis=1)
    if np.any(bad):
        raise ValueError(f"G(jw) is not finite at w = {float(w[np.argmax(bad)]):g}: "
                         "G has a pole on the imaginary axis there")


@dataclass(frozen=True)
class FrequencySweep:
    """The Hermitian part of ``G`` on a frequency grid (see :func:`frequency_sweep`).

    Attributes
    ----------
    omega : numpy.ndarray
        Frequencies (rad per unit time), sorted, including 0.
    lambda_min : numpy.ndarray
        ``lambda_min(G(j omega) + G(j omega)^H)``.
    sigma_max : numpy.ndarray
        ``sigma_max(G(j omega))``.
    rho : numpy.ndarray
        ``lambda_min / (2 sigma_max)`` (``cos(arg g)`` for a scalar ``g``).
    omega_star, lambda_star, rho_star : float
        Where ``rho`` is smallest (after refinement), and its values there:
        the frequency closest to violating positive realness in relative
        terms.
    omega_min_lambda, min_lambda : float
        Where ``lambda_min`` itself is smallest (after refinement), and the
        value (for a stable ``G``, half of it is the input feedforward
        passivity index).
    """

    omega: np.ndarray
    lambda_min: np.ndarray
    sigma_max: np.ndarray
    rho: np.ndarray
    omega_star: float
    lambda_star: float
    rho_star: float
    omega_min_lambda: float = float("nan")
    min_lambda: float = float("nan")


def frequency_sweep(sys: Any, w: Any = None, *, points_per_decade: int = 40, refine: bool = True) -> FrequencySweep:
    """The smallest eigenvalue of ``G(jw) + G(jw)^H`` on an adaptive grid.

    The default grid (:func:`sweep_grid`) spans two
    decades beyond the eigenvalues of ``A`` with ``points_per_decade``
    points per decade and includes ``w = 0`` and the resonances; with
    ``refine`` the lowest local minima of ``rho`` are located by bounded
    Brent iterations and added to the grid. A sweep supplies evidence and
    plots; it never certifies.

    Examples
    --------
    >>> from lmispr.certify import frequency_sweep
    >>> sw = frequency_sweep(([[0.0, 1.0], [-1.0, -0.1]], [[0.0], [1.0]], [[-1.0, 1.0]]))
    >>> bool(sw.rho_star < 0), round(sw.omega_star, 2)             # (s - 1)/(s^2 + 0.1 s + 1): g(0) = -1
    (True, 0.0)
    """
    from scipy.optimize import minimize_scalar

    data = as_statespace_data(sys, "sys", square=True)
    if w is None:
        points_per_decade = int(as_real_number(points_per_decade, "points_per_decade", positive=True, integer=True))
    sd, sc, ev = _working_evaluator(data)
    if w is None:
        ws = sweep_grid(sd.A, points_per_decade)
    else:
        wv = as_real_vector(w, "w")
        if np.any(wv < 0):
            raise ValueError(f"w must hold nonnegative frequencies, found {float(wv.min()):g}")
        ws = np.unique(np.asarray(sc.omega_to_scaled(wv)))

    def rho_of(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        lam, gain, mag = ev.lambda_min_and_gain(x)
        den = 2.0 * np.maximum(np.maximum(gain, _RHO_FLOOR * mag), 1e-300)
        return lam / den, lam, gain

    rho, lam, gain = rho_of(ws)
    if not np.all(np.isfinite(lam)):
        if w is not None:
            _check_no_axis_pole(lam[:, None], sc.omega_to_original(ws))
        keep = np.isfinite(lam)          # the default grid hit a pole on the axis: skip that point
        ws, rho, lam, gain = ws[keep], rho[keep], lam[keep], gain[keep]
    if refine and ws.size >= 3:
        extra = []
        for k_ in (0, 1):              # the minima of rho, then of lambda_min
            r = np.where(np.isfinite(rho), rho, np.inf) if k_ == 0 else np.where(np.isfinite(lam), lam, np.inf)
            loc = [j for j in range(1, ws.size - 1) if r[j] <= r[j - 1] and r[j] <= r[j + 1]]
            loc = sorted(loc, key=lambda j: r[j])[:6 if k_ == 0 else 3]
            for j in loc:
                res = minimize_scalar(lambda x: min(float(rho_of(np.array([x]))[k_][0]), 1e3 if k_ == 0 else 1e300),
                                      bounds=(ws[j - 1], ws[j + 1]), method="bounded",
                                      options={"xatol": 1e-12 * ws[j + 1]})
                extra.append(float(res.x))
        if extra:
            ex = np.array(extra)
            r2, l2, g2 = rho_of(ex)
            ws = np.concatenate([ws, ex])
            rho, lam, gain = np.concatenate([rho, r2]), np.concatenate([lam, l2]), np.concatenate([gain, g2])
            o = np.argsort(ws, kind="stable")
            ws, rho, lam, gain = ws[o], rho[o], lam[o], gain[o]
    finite = np.isfinite(rho)
    i = int(np.argmin(np.where(finite, rho, np.inf))) if np.any(finite) else 0
    j = int(np.argmin(np.where(np.isfinite(lam), lam, np.inf))) if np.any(np.isfinite(lam)) else 0
    g2 = sc.g ** 2
    return FrequencySweep(omega=sc.omega_to_original(ws), lambda_min=lam / g2, sigma_max=gain / g2, rho=rho,
                          omega_star=float(sc.omega_to_original(ws[i])), lambda_star=float(lam[i] / g2),
                          rho_star=float(rho[i]), omega_min_lambda=float(sc.omega_to_original(ws[j])),
                          min_lambda=float(lam[j] / g2))
