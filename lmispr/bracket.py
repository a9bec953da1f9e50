"""The last point of a property along an ordered scan, refined geometrically at the first failure.

Used for stability and performance limits that are found by scanning a
logarithmic grid and bisecting between the last good and the first bad point:
the tip-mass stability interval of the study (:mod:`studies.robustness`) and
the sample-period limits of :mod:`lmispr.simulate.sampled`.
"""

from __future__ import annotations

import math
from typing import Callable, Iterable

__all__ = ["geometric_boundary"]


def geometric_boundary(ok: Callable[[float], bool], points: Iterable[float], start: float | None = None,
                       rtol: float = 1e-2) -> tuple[float, bool]:
    """The last point where ``ok`` holds before the first point of ``points`` where it fails.

    ``points`` are positive and ordered (increasing or decreasing). Between the
    last good point (``start`` when given: a point known to hold) and the first
    failure, the boundary is bisected geometrically until the two ends are
    within a factor ``1 + rtol``; the good end is returned.

    Parameters
    ----------
    ok : callable
        The property, ``ok(x) -> bool``.
    points : iterable of float
        The scan, in the order in which it is walked.
    start : float, optional
        A point where ``ok`` is known to hold, before the first of ``points``.
    rtol : float
        Relative resolution of the bisection.

    Returns
    -------
    value : float
        The last good point (NaN when the first point fails and there is no
        ``start``).
    reached_end : bool
        True when ``ok`` held at every point of the scan (the boundary, if
        any, lies beyond it).

    Examples
    --------
    >>> v, end = geometric_boundary(lambda x: x < 3.0, [1.0, 2.0, 4.0, 8.0], rtol=1e-9)
    >>> round(v, 6), end
    (3.0, False)
    >>> geometric_boundary(lambda x: x > 0.5, [2.0, 1.0], start=4.0)
    (1.0, True)
    """
    tol = math.log1p(rtol)
    last = None if start is None else float(start)
    for x in points:
        if ok(x):
            last = float(x)
            continue
        if last is None:
            return float("nan"), False
        a, b = last, float(x)  # a good, b bad
        while abs(math.log(b / a)) > tol:
            mid = math.sqrt(a * b)
            if ok(mid):
                a = mid
            else:
                b = mid
        return a, False
    return (float("nan") if last is None else last), True
