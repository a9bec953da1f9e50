"""Robustness of a designed loop: the tip-mass sweep of the study.

:func:`tip_mass_sweep` closes the nominal controller on plants rebuilt with
``tip_mass_factor = f`` on the grid of :class:`RobustnessSettings`; stability
comes from :func:`closed_loop_h2` (the diagonally balanced closed loop) and the
stable interval from :func:`stability_interval` (grid scan and bisection).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Callable, Sequence

import numpy as np

from lmispr.bracket import geometric_boundary
from lmispr.plants.family import DEFAULT_TIP_MASS_FACTORS

from .registry import PlantSpec

__all__ = ["RobustnessSettings", "closed_loop_h2", "stability_interval", "tip_mass_sweep"]

@dataclass(frozen=True)
class RobustnessSettings:
    """The tip-mass robustness sweep.

    Parameters
    ----------
    f_min, f_max : float
        Ends of the log grid of tip-mass factors (default 0.1 and 10).
    n_grid : int
        Grid points, log-spaced (default 41; ``quick()`` uses 17). The
        factors 1 and 1.5 are always added. A band of instability narrower
        than the grid spacing between two stable grid points is not seen.
    rtol : float
        Relative width at which the bisection for a stability boundary
        stops: it ends when the stable and the unstable factor differ by a
        ratio below ``1 + rtol`` (default 1e-3; ``quick()`` uses 1e-2).
    fidelity_modes : tuple of int
        The modes per link of the higher-fidelity plants on which each
        manipulator design is also closed (default ``(6, 10)``; see
        :mod:`studies.fidelity`; empty: none).

    Examples
    --------
    >>> RobustnessSettings.quick().grid().round(2).tolist()
    [0.1, 0.13, 0.18, 0.24, 0.32, 0.42, 0.56, 0.75, 1.0, 1.33, 1.5, 1.78, 2.37, 3.16, 4.22, 5.62, 7.5, 10.0]
    """

    f_min: float = 0.1
    f_max: float = 10.0
    n_grid: int = 41
    rtol: float = 1e-3
    fidelity_modes: tuple[int, ...] = (6, 10)

    def __post_init__(self) -> None:
        if not (0 < self.f_min < 1.0 < self.f_max and np.isfinite(self.f_max)):
            raise ValueError(f"the tip-mass grid must satisfy 0 < f_min < 1 < f_max, found "
                             f"f_min={self.f_min!r}, f_max={self.f_max!r}")
        if int(self.n_grid) < 2:
            raise ValueError(f"n_grid must be >= 2, found {self.n_grid!r}")
        if not 0 < self.rtol < 1:
            raise ValueError(f"rtol must be in (0, 1), found {self.rtol!r}")

    @classmethod
    def quick(cls) -> "RobustnessSettings":
        """The coarse grid of ``--quick``."""
        return cls(n_grid=17, rtol=1e-2)

    def grid(self) -> np.ndarray:
        """The sorted grid, including 1 and 1.5."""
        g = np.logspace(np.log10(self.f_min), np.log10(self.f_max), int(self.n_grid))
        return np.unique(np.concatenate([g, [1.0, 1.5]]))


def stability_interval(is_stable: Callable[[float], bool], grid: Sequence[float], f0: float = 1.0,
                       rtol: float = 1e-3) -> tuple[float, float, bool, bool]:
    """The interval of stable tip-mass factors around ``f0``, by grid scan and bisection.

    On each side of ``f0`` the grid is scanned outwards until the first
    unstable factor; the boundary is then bisected (geometrically) between
    it and the last stable factor until their ratio is below ``1 + rtol``.
    The reported end is the last factor *verified* stable. Instability that
    appears and disappears between two grid points is not detected.

    Parameters
    ----------
    is_stable : callable
        ``f -> bool``.
    grid : sequence of float
        Positive factors (any order).
    f0 : float
        The nominal factor (default 1).
    rtol : float
        Bisection tolerance on the factor ratio.

    Returns
    -------
    f_lo, f_hi : float
        The stable ends (NaN, NaN if ``f0`` itself is unstable).
    lo_at_grid_end, hi_at_grid_end : bool
        True when the loop is stable up to the end of the grid on that
        side, so the true boundary lies beyond it (or does not exist).

    Examples
    --------
    >>> stability_interval(lambda f: 0.3 < f < 4.0, [0.1, 1.0, 10.0], rtol=1e-6)
    (0.30000..., 3.99999..., False, False)
    >>> stability_interval(lambda f: True, [0.1, 1.0, 10.0])
    (0.1, 10.0, True, True)
    """
    if not is_stable(f0):
        return float("nan"), float("nan"), False, False
    g = np.asarray(sorted(set(float(x) for x in grid)))
    lo, lo_end = geometric_boundary(is_stable, g[g < f0][::-1], start=f0, rtol=rtol)
    hi, hi_end = geometric_boundary(is_stable, g[g > f0], start=f0, rtol=rtol)
    return lo, hi, lo_end, hi_end


def closed_loop_h2(plant: Any, controller: Any, Kp: Any = None) -> tuple[float, bool]:
    """Stability and ``J2`` of a closed loop, on its diagonally balanced realization.

    ``J2`` is invariant under a state similarity, but a test of the form
    "spectral abscissa below ``-1e-12 ||Azw||``" is not: a large prewrap
    gain (``Kp ~ 1e4``) inflates ``||Azw||_1`` to ``~1e7`` through a few
    entries, and a loop whose abscissa is ``-1e-5`` would be declared
    unstable. The closed loop of :func:`lmispr.h2.closed_loop` is therefore
    balanced first by a power-of-two diagonal similarity
    (:func:`scipy.linalg.matrix_balance`, exact in floating point); it is
    stable when its abscissa is below ``-STABILITY_RTOL * max(1,
    ||Azw_bal||_1)`` (the margin of :func:`lmispr.h2_norm`, relative to the
    balanced norm), and then ``J2 = sqrt(trace(Bzw' P Bzw))`` with the
    observability Gramian ``P`` of :func:`lmispr.h2.lyapunov_pair`.

    Returns
    -------
    J2 : float
        ``inf`` when unstable; NaN when the loop is stable but so close to
        the imaginary axis that the Gramian is not positive semidefinite to
        working precision (``lambda_min(P) < -1e-8 max |lambda(P)|``), so no
        J2 can be trusted.
    stable : bool

    Examples
    --------
    >>> import lmispr
    >>> plant = lmispr.plants.single_link()
    >>> g = ([[-67.5816]], [[1.0]], [[147.0903]])
    >>> J2, stable = closed_loop_h2(plant, g, 2.1565)
    >>> stable, bool(abs(J2 / lmispr.h2_norm(plant, g, 2.1565) - 1) < 1e-10)
    (True, True)
    """
    import scipy.linalg as sla

    from lmispr.h2 import STABILITY_RTOL, closed_loop, lyapunov_pair

    Azw, Bzw, Czw = closed_loop(plant, controller, Kp)
    Ab, (scale, _) = sla.matrix_balance(Azw, permute=False, separate=True)
    Bb, Cb = Bzw / scale[:, None], Czw * scale[None, :]
    P, _, abscissa = lyapunov_pair(Ab, Bb, Cb, need_controllability=False)
    if not abscissa < -STABILITY_RTOL * max(1.0, float(np.linalg.norm(Ab, 1))):
        return float("inf"), False
    lam = np.linalg.eigvalsh(P)
    J2sq = float(np.trace(Bb.T @ P @ Bb))
    if lam[0] < -1e-8 * max(float(np.max(np.abs(lam))), np.finfo(float).tiny) or not J2sq >= 0:
        return float("nan"), True
    return float(np.sqrt(J2sq)), True


@lru_cache(maxsize=512)
def _plant_at(spec: PlantSpec, factor: float):
    # A worker process sweeps many controllers on the same plants; cache them.
    return spec.build_with_tip_mass(factor)


def tip_mass_sweep(spec: PlantSpec, controller: Any, Kp: Any, settings: RobustnessSettings) -> dict[str, Any]:
    """Close the nominal controller on plants rebuilt with ``tip_mass_factor = f``.

    Stability and ``J2(f)`` come from :func:`closed_loop_h2` (the balanced
    closed loop; ``J2`` is ``inf`` when unstable and NaN when stable but
    too close to the imaginary axis for a trustworthy J2).
    On the two-link arm the constructor's ``tip_mass_factor`` scales both
    payloads.

    Parameters
    ----------
    spec : PlantSpec
        A manipulator plant (``manipulator=True``).
    controller : tuple or object with Ac, Bc, Cc
        The controller designed on the nominal plant.
    Kp : float or array_like or None
        Its proportional gain.
    settings : RobustnessSettings

    Returns
    -------
    dict
        ``f`` and ``J2`` (the grid and J2 there, ``inf`` where unstable),
        ``stable`` (booleans), ``stable_tip_mass_min``/``_max`` (see
        :func:`stability_interval`), ``min_at_grid_end``/``max_at_grid_end``,
        ``J2_tip_mass_1.5``, ``J2_tip_mass_set`` (``J2`` at the robust designs' factors
        :data:`lmispr.plants.DEFAULT_TIP_MASS_FACTORS`, keyed by the factor as a
        string) and ``J2_tip_mass_worst`` (their maximum), the grid ends and ``rtol``, and
        ``evaluations`` (the number of closed loops evaluated).

    Examples
    --------
    >>> from studies.registry import default_registry
    >>> spec = default_registry().plants["single-link"]
    >>> g = ([[-67.5816]], [[1.0]], [[147.0903]])
    >>> s = tip_mass_sweep(spec, g, 2.1565, RobustnessSettings.quick())
    >>> s["min_at_grid_end"], s["max_at_grid_end"]      # the SPR loop is stable on the whole grid
    (True, True)
    >>> import lmispr
    >>> heavy = lmispr.plants.single_link(tip_mass_factor=1.5)
    >>> bool(abs(s["J2_tip_mass_1.5"] / lmispr.h2_norm(heavy, g, 2.1565) - 1) < 1e-9)
    True
    """
    cache: dict[float, tuple[float, bool]] = {}

    def at(f: float) -> tuple[float, bool]:
        f = float(f)
        if f not in cache:
            cache[f] = closed_loop_h2(_plant_at(spec, f), controller, Kp)
        return cache[f]

    grid = settings.grid()
    points = [at(f) for f in grid]
    lo, hi, lo_end, hi_end = stability_interval(lambda f: at(f)[1], grid, 1.0, settings.rtol)
    return {
        "f": grid.tolist(), "J2": [j for j, _ in points], "stable": [bool(st) for _, st in points],
        "stable_tip_mass_min": lo, "stable_tip_mass_max": hi,
        "min_at_grid_end": bool(lo_end), "max_at_grid_end": bool(hi_end),
        "J2_tip_mass_1.5": at(1.5)[0],
        "J2_tip_mass_set": {str(float(f)): at(f)[0] for f in DEFAULT_TIP_MASS_FACTORS},
        "J2_tip_mass_worst": max(at(f)[0] for f in DEFAULT_TIP_MASS_FACTORS),
        "f_min": settings.f_min, "f_max": settings.f_max,
        "rtol": settings.rtol, "evaluations": len(cache),
    }
