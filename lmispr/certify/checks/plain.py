"""The plain double-precision KYP check a user runs in their own coordinates.

:func:`plain_kyp_margin` forms the KYP matrix of ``P`` in double precision,
exactly as a user would with numpy, and takes its eigenvalues with
``numpy.linalg.eigvalsh``: no scaling, no error bounds, no exact arithmetic.
It is *not* the certifier's check (that one is
:func:`lmispr.certify.checks.kyp.check_kyp_certificate`, with stated rounding
bounds); it answers a different question: will a user who takes ``cert.P``
and runs the obvious check in the coordinates they gave see it pass? The
certifier uses it to decide when to refine ``P`` in the given coordinates
(:mod:`lmispr.certify.continuous.given`) and reports it in
``evidence["given_refinement"]``.

:func:`rounding_units` says *why* such a check can fail for a valid
certificate: it measures the given-coordinates margin of ``P`` in units of the
rounding of the products that form the KYP matrix, computed without forming
that matrix in the given coordinates (from the working realization, where it
is well conditioned). Below 1, a single rounding of relative size ``u`` in
each product ``P_ik A_kj`` can move the computed ``lambda_max`` across 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["PlainMargin", "RobustPlain", "plain_kyp_margin", "robust_plain_pass", "rounding_units"]

#: The relative residual ``||P B - C'|| / (||P|| ||B|| + ||C||)`` a plain check accepts for ``D = 0``.
PLAIN_EQ_RTOL = 1e-8


@dataclass(frozen=True)
class PlainMargin:
    """The plain check of one ``P``.

    Attributes
    ----------
    passes : bool
        ``lambda_min(P) > 0``, ``lambda_max`` of the KYP matrix ``< 0`` and, for
        ``D = 0``, the equality residual at most ``PLAIN_EQ_RTOL`` (1e-8), all as
        computed in double precision.
    lmin_P, lmax_kyp : float
        The computed extreme eigenvalues (for ``D = 0`` the KYP matrix is
        ``P A + A' P``; otherwise the full block with ``P B - C'`` and
        ``-(D + D')``).
    equality_residual : float
        The relative residual of ``P B = C'`` (0 when ``D != 0``).
    """

    passes: bool
    lmin_P: float
    lmax_kyp: float
    equality_residual: float


def plain_kyp_margin(A: Any, B: Any, C: Any, D: Any, P: Any) -> PlainMargin:
    """The strict KYP inequality of ``P`` checked the plain way, in double precision.

    Parameters
    ----------
    A, B, C, D : array_like
        The realization, in the coordinates the check is made in.
    P : array_like
        The candidate certificate (symmetrised first).

    Returns
    -------
    PlainMargin

    Examples
    --------
    >>> plain_kyp_margin([[-1.0]], [[1.0]], [[2.0]], [[0.0]], [[2.0]]).passes
    True
    >>> plain_kyp_margin([[-1.0]], [[1.0]], [[2.0]], [[0.0]], [[1.0]]).passes     # P B != C'
    False
    """
    A, B, C, D, P = (np.asarray(X, dtype=float) for X in (A, B, C, D, P))
    n = A.shape[0]
    if n == 0:
        return PlainMargin(True, np.inf, -np.inf, 0.0)
    P = 0.5 * (P + P.T)
    if not np.all(np.isfinite(P)):
        return PlainMargin(False, float("nan"), float("nan"), float("nan"))
    lP = float(np.linalg.eigvalsh(P)[0])
    L = P @ A + A.T @ P
    E = P @ B - C.T
    if np.all(D == 0):
        lM = float(np.linalg.eigvalsh(0.5 * (L + L.T))[-1])
        den = float(np.linalg.norm(P, 2) * np.linalg.norm(B, 2) + np.linalg.norm(C, 2))
        res = float(np.linalg.norm(E, 2)) / max(den, 1e-300)
        ok = lP > 0 and lM < 0 and res <= PLAIN_EQ_RTOL
    else:
        M = np.block([[L, E], [E.T, -(D + D.T)]])
        lM = float(np.linalg.eigvalsh(0.5 * (M + M.T))[-1])
        res = 0.0
        ok = lP > 0 and lM < 0
    return PlainMargin(bool(ok), lP, lM, res)


#: The number of seeded symmetric permutations of the state (other summation orders of the same check) that
#: :func:`robust_plain_pass` tries, and the fraction of them that must pass.
ROBUST_ORDERS = 16
ROBUST_FRACTION = 0.875


@dataclass(frozen=True)
class RobustPlain:
    """The plain check in the given order and in ``orders`` other summation orders.

    Attributes
    ----------
    passes : bool
        The check passes in the given order *and* in at least
        ``ROBUST_FRACTION`` (7/8) of the other orders.
    given : PlainMargin
        The check in the given order (what a user who runs it sees here).
    fraction : float
        The fraction of the permuted orders in which it passes (nan when not
        run, because the given order already fails).
    """

    passes: bool
    given: PlainMargin
    fraction: float


def robust_plain_pass(A: Any, B: Any, C: Any, D: Any, P: Any, orders: int = ROBUST_ORDERS,
                      seed: int = 0) -> RobustPlain:
    """Does the plain check pass whatever the order of summation, not only in this BLAS's?

    The computed eigenvalue of a plain check is exact for a matrix within
    rounding of the KYP matrix; which matrix depends on the order in which
    the products are summed, hence on the BLAS kernel and the machine. When
    the margin is below that rounding (``rounding_units`` well below 1), the
    check passes or fails by how the rounding falls, so a single pass on this
    machine says little about a user's. This runs the same check on
    ``orders`` seeded symmetric permutations of the state (``P[p][:, p]``,
    ``A[p][:, p]``, ``B[p]``, ``C[:, p]``: the same eigenvalues in exact
    arithmetic, other summation orders in floating point) and calls it a pass
    only if the given order passes and at least 7/8 of the others do.

    Examples
    --------
    >>> r = robust_plain_pass([[-1.0]], [[1.0]], [[2.0]], [[0.0]], [[2.0]])
    >>> r.passes, r.fraction
    (True, 1.0)
    """
    A, B, C, D, P = (np.asarray(X, dtype=float) for X in (A, B, C, D, P))
    first = plain_kyp_margin(A, B, C, D, P)
    n = A.shape[0]
    if not first.passes or n < 2 or orders <= 0:
        return RobustPlain(bool(first.passes), first, float("nan") if not first.passes else 1.0)
    rng = np.random.default_rng(seed)
    ok = 0
    for _ in range(int(orders)):
        q = rng.permutation(n)
        ok += plain_kyp_margin(A[np.ix_(q, q)], B[q], C[:, q], D, P[np.ix_(q, q)]).passes
    frac = ok / float(orders)
    return RobustPlain(bool(frac >= ROBUST_FRACTION), first, frac)


#: The unit roundoff of IEEE double precision.
_U = float(np.finfo(float).eps) / 2.0


def rounding_units(given: Any, P: Any, working: Any, T: Any, P_working: Any) -> float | None:
    """The given-coordinates margin of a certificate in units of the rounding of its KYP matrix.

    For ``D = 0`` the KYP matrix is ``L = P A + A' P`` (for ``D + D' > 0``, the
    full block). Forming ``P A`` in double precision perturbs entry ``(i, j)``
    by up to a small multiple of ``u (|P| |A|)_ij`` (``u = 2^-53``). With ``N``
    the nonnegative matrix of those magnitudes (``|P||A| + (|P||A|)'``, and for
    the full block ``|P||B| + |C'|`` and ``|D| + |D'|``) and ``W = diag(N 1)``
    (so that ``|x' E x| <= c x' W x`` for every perturbation ``|E| <= c N``),
    the returned number is

        ``rho = lambda_min(W^-1/2 (-M) W^-1/2) / u``,

    the margin of ``-M`` in the metric of its own rounding. It is computed
    without forming ``M`` in the given coordinates: ``-M = T^-T (-M_w) T^-1``
    with ``M_w`` the KYP matrix of ``P_working`` in the working realization
    (``x_given = T x_working``), so ``rho u = 1 / sigma_max(W^1/2 T S R^-1)^2``
    with ``S (-M_w) S = R' R`` (``S`` the Jacobi scaling, ``R`` its Cholesky
    factor).

    It is therefore the margin of the *mapped working certificate*
    ``T^-T P_working T^-1`` on the system exactly similar to the working one.
    When the certificate transfers (``certificate_transfers``) that is the
    stored ``P`` on the stored data to within about 1 % (measured against
    256-bit arithmetic); when it does not, the stored ``P``'s own margin can
    differ from it, even in sign.

    What it says. Forming ``M`` (two products, a sum and the symmetrisation)
    perturbs it by ``E`` with ``|E| <= (gamma_n + 2u) N`` entrywise, so
    ``|x' E x| <= (gamma_n + 2u) x' W x``: when ``rho`` exceeds ``n + 2`` (and
    the margin also exceeds the eigenvalue solver's backward error, of order
    ``n u ||M||``), a double-precision check in the given coordinates passes
    whatever the order of summation. Well below 1, roundings of relative size
    ``u`` in the products can move the computed ``lambda_max`` across 0, and
    even rounding an exact certificate to doubles can break it: the plain
    check then passes or fails by chance (``verify(rigorous=True)`` decides
    for the stored floats). In between, it usually passes, because the error
    seen by the top eigenvector is far below the worst case.

    Parameters
    ----------
    given, working : StateSpaceData
        The system as given and in the working realization.
    P, P_working : array_like
        The certificate in both coordinate systems.
    T : array_like
        The similarity, ``x_given = T x_working``.

    Returns
    -------
    float or None
        ``rho``; None when the working KYP matrix is not numerically negative
        definite (a non-strict certificate, or ``D + D'`` singular but not 0),
        or the data are not finite.

    Examples
    --------
    >>> from lmispr.systems import as_statespace_data
    >>> g = as_statespace_data(([[-1.0]], [[1.0]], [[2.0]]))
    >>> rho = rounding_units(g, [[2.0]], g, [[1.0]], [[2.0]])
    >>> bool(rho > 1e15)                        # -2 P A = 4: 4 / (4 u) = 1 / u
    True
    """
    A, B, C, D = (np.asarray(x, dtype=float) for x in (given.A, given.B, given.C, given.D))
    Aw, Bw, Cw = (np.asarray(x, dtype=float) for x in (working.A, working.B, working.C))
    P, Pw, T = (np.asarray(x, dtype=float) for x in (P, P_working, T))
    n, m = B.shape
    if not all(np.all(np.isfinite(x)) for x in (P, Pw, T)):
        return None
    Pw = 0.5 * (Pw + Pw.T)
    Lw = Pw @ Aw + Aw.T @ Pw
    if np.all(D == 0):
        Mw = Lw
    else:
        Ew = Pw @ Bw - Cw.T
        Mw = np.block([[Lw, Ew], [Ew.T, -(D + D.T)]])
    w, K = _rounding_weights(A, B, C, D, P, T)
    Mw = -0.5 * (Mw + Mw.T)
    dg = np.diag(Mw)
    if not np.all(dg > 0):
        return None
    s = 1.0 / np.sqrt(dg)
    if not np.all(np.isfinite(w)) or not np.all(w > 0) or not np.all(np.isfinite(Mw)):
        return None
    from scipy.linalg import solve_triangular

    try:
        R = np.linalg.cholesky(s[:, None] * Mw * s[None, :]).T      # S (-M_w) S = R' R
        # -M_w = (R S^-1)' (R S^-1): Y = W^1/2 K S R^-1
        Y = solve_triangular(R, ((np.sqrt(w)[:, None] * K) * s[None, :]).T, trans="T", lower=False).T
        smax = float(np.linalg.norm(Y, 2))
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.isfinite(smax) or smax <= 0:
        return None
    return 1.0 / (_U * smax * smax)


def _rounding_weights(A: Any, B: Any, C: Any, D: Any, P: Any, T: Any) -> tuple[np.ndarray, np.ndarray]:
    """The diagonal metric of the rounding of the KYP matrix of ``P``, and the map from working coordinates.

    Returns ``w = N 1`` (the row sums of the magnitudes ``N`` of the products
    forming the KYP matrix; see :func:`rounding_units`) and ``K``: ``T`` for
    ``D = 0``, ``blkdiag(T, I)`` for the full block. The metric of the rounding
    in working coordinates is ``K' diag(w) K``.

    Examples
    --------
    >>> w, K = _rounding_weights([[-1.0]], [[1.0]], [[2.0]], [[0.0]], [[2.0]], [[1.0]])
    >>> w.tolist(), K.tolist()
    ([4.0], [[1.0]])
    """
    A, B, C, D, P, T = (np.asarray(x, dtype=float) for x in (A, B, C, D, P, T))
    n, m = B.shape
    aP = np.abs(P)
    F = aP @ np.abs(A)
    if np.all(D == 0):
        return (F + F.T).sum(axis=1), T
    G = aP @ np.abs(B) + np.abs(C.T)
    N = np.block([[F + F.T, G], [G.T, np.abs(D) + np.abs(D.T)]])
    K = np.block([[T, np.zeros((n, m))], [np.zeros((m, n)), np.eye(m)]])
    return N.sum(axis=1), K
