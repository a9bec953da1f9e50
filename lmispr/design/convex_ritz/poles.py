"""The candidate Ritz poles: the paper's poles, the coarse pole grid of a plant and the pole bounds."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ...plant import GeneralizedPlant

__all__ = ['PAPER_POLES', 'pole_grid', 'default_pole_grid', 'pole_bounds', 'check_grid']


#: The poles ``a`` of the paper's Table 2 (single link, n = 1..5) and Table 4
#: (two-link arm, n = 1..5); every pole grid of this module contains them.
PAPER_POLES: tuple[float, ...] = (67.5816, 51.5546, 57.5076, 33.1138, 42.2523,
                                  104.4510, 105.7637, 105.4809, 105.4107, 105.4056)


def pole_grid(plant: GeneralizedPlant, n: int = 12, extra: Sequence[float] = PAPER_POLES) -> np.ndarray:
    """A coarse grid of candidate Ritz poles for ``plant``.

    The grid is ``n`` log-spaced values from a tenth of the smallest to ten
    times the largest nonzero natural frequency of the plant, merged with
    ``extra`` (by default :data:`PAPER_POLES`, the poles of the paper's
    Tables 2 and 4).

    Examples
    --------
    >>> import lmispr
    >>> g = pole_grid(lmispr.plants.pinned_beam(example=1), n=4)
    >>> bool(67.5816 in g), g.size
    (True, 14)
    """
    lam = np.abs(np.linalg.eigvals(plant.A))
    lam = lam[lam > 1e-9 * max(1.0, float(lam.max(initial=0.0)))]
    lo, hi = (0.1 * lam.min(), 10.0 * lam.max()) if lam.size else (0.1, 100.0)
    grid = np.geomspace(lo, hi, n) if n > 1 else np.array([np.sqrt(lo * hi)])
    return np.unique(np.concatenate([grid, np.asarray(extra, dtype=float)]))


def default_pole_grid(plant: GeneralizedPlant, quick: bool) -> np.ndarray:
    # quick: six log-spaced poles and the paper's first SISO and MIMO poles
    return pole_grid(plant, n=6, extra=(PAPER_POLES[0], PAPER_POLES[5])) if quick else pole_grid(plant)


def pole_bounds(plant: GeneralizedPlant) -> tuple[float, float]:
    g = pole_grid(plant, n=2, extra=())
    return float(g.min() * 1e-2), float(g.max() * 1e2)


def check_grid(grid: Any) -> np.ndarray:
    g = np.asarray(grid, dtype=float)
    if g.ndim != 1 or g.size == 0 or not np.all(np.isfinite(g) & (g > 0)):
        raise ValueError("a_grid must be a non-empty 1-D array of positive poles")
    return np.unique(g)
