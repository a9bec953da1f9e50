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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["PlainMargin", "plain_kyp_margin"]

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
