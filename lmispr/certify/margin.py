"""The SPR abscissa: the largest shift ``eps`` with ``G(s - eps)`` positive real."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..systems import as_real_number, as_statespace_data
from .analysis import DEFAULTS
from .exact import spr_test
from .realization import scale_realization

__all__ = [
    "spr_margin",
]


def spr_margin(sys: Any, *, rtol: float = 1e-6, **tolerances: float) -> float:
    """The SPR abscissa: the largest ``eps`` such that ``G(s - eps)`` is positive real.

    ``G`` is SPR exactly when the margin is positive (Tao and Ioannou's
    definition); ``G(s - eps)`` is then SPR for every ``0 <= eps`` below the
    margin. A negative value is the smallest shift ``G(s + |eps|)`` that
    would make ``G`` SPR, and ``-inf`` means that no shift does (for example
    ``D + D'`` not positive semidefinite, or ``CB`` not symmetric positive
    definite). For a static gain the margin is ``inf`` if ``D + D' > 0``.
    Computed by bisection with the exact test (:func:`lmispr.certify.exact.spr_test`)
    to ``rtol`` relative to ``||A||``; tolerances as in :func:`certify_spr`.

    Examples
    --------
    >>> from lmispr.certify import spr_margin
    >>> round(spr_margin(([[-2.0]], [[1.0]], [[1.0]])), 4)                       # 1/(s + 2)
    2.0
    >>> round(spr_margin(([[-1.0, 0.0], [0.0, -3.0]], [[1.0], [1.0]], [[1.0, 1.0]])), 4)  # limited by the pole
    1.0
    """
    data = as_statespace_data(sys, "sys", square=True)
    rtol = as_real_number(rtol, "rtol", positive=True)
    ht = {k: v for k, v in tolerances.items()}
    for k in ht:
        if k not in DEFAULTS:
            raise TypeError(f"unknown tolerance {k!r}; expected one of {', '.join(DEFAULTS)}")
    A, B, C, D = data.A, data.B, data.C, data.D
    n = A.shape[0]
    if n == 0:
        return float("inf") if spr_test(data, **ht).holds else float("-inf")
    eye = np.eye(n)

    def ok(e: float) -> bool:
        return spr_test((A + e * eye, B, C, D), **ht).holds is True

    alpha = float(np.max(np.linalg.eigvals(A).real))
    sd, sc = scale_realization(data)
    scale = max(float(np.linalg.norm(sd.A, 1)) * sc.c, 1e-300)
    hi = -alpha
    if ok(0.0):
        lo = 0.0
    else:
        step = max(1e-3 * scale, abs(alpha))
        lo = None
        e = -step
        for _ in range(40):
            if ok(e):
                lo = e
                break
            hi = e
            e *= 2.0
        if lo is None:
            return float("-inf")
    while hi - lo > rtol * scale:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return float(lo)
