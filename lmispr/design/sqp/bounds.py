"""Box bounds of the paper designs: the prewrap cap, the frequency band and the plant's reference scales."""

from __future__ import annotations

import numpy as np

from ...parameterizations import Parameterization, RitzParameterization, ThirdOrderParameterization
from ...plant import GeneralizedPlant

__all__ = ['kp_bounds', 'FREQUENCY_DECADES', 'design_bounds', 'plant_scales']


def kp_bounds(par: Parameterization, kp_max: float | None) -> list[tuple[float | None, float | None]]:
    """``par.bounds()`` with the log pivots of ``Kp`` capped at ``log(kp_max)``.

    For SISO this is exactly ``Kp <= kp_max``; for MIMO it bounds the
    pivots of ``Kp = U diag(exp(d)) U'`` (so ``Kp_11 <= kp_max``).

    Examples
    --------
    >>> from lmispr.parameterizations import RitzParameterization
    >>> kp_bounds(RitzParameterization(N=1), 10.0)[-1][1] == float(np.log(10.0))
    True
    """
    box = list(par.bounds())
    if kp_max is None or not par.has_kp:
        return box
    kp_max = float(kp_max)
    if not (np.isfinite(kp_max) and kp_max > 0):
        raise ValueError(f"kp_max must be a positive finite gain or None, found {kp_max!r}")
    start = par.size - (par.m * (par.m + 1)) // 2
    for i in range(start, start + par.m):
        lo, hi = box[i]
        box[i] = (lo, min(float(np.log(kp_max)), np.inf if hi is None else hi))
    return box


#: Controller frequencies (the Ritz pole, the third-order poles) are kept within
#: ``w_ref 10^(+-FREQUENCY_DECADES)`` of the plant's reference frequency.
FREQUENCY_DECADES = 4.0


def design_bounds(par: Parameterization, plant: GeneralizedPlant, kp_max: float | None = None
                  ) -> list[tuple[float | None, float | None]]:
    """The box bounds used by the designs: :func:`kp_bounds` plus a frequency band.

    The Ritz pole ``a`` and, for each third-order block, ``a`` (at most the
    sum of the pole magnitudes) and ``c^(1/3)`` (their geometric mean) are
    kept in ``[w_ref 10^-4, w_ref 10^4]`` (``a`` up to ``3 w_ref 10^4``),
    with ``w_ref`` the geometric mean of the plant's modal frequencies.
    Without it a pole can run off to ``1e9`` rad/s, where the realization
    is too ill-conditioned to certify.

    Examples
    --------
    >>> import lmispr
    >>> from lmispr.parameterizations import RitzParameterization
    >>> lo, hi = design_bounds(RitzParameterization(N=1, has_kp=False), lmispr.plants.pinned_beam(1))[0]
    >>> bool(np.exp(hi) / np.exp(lo) > 1e7)
    True
    """
    box = kp_bounds(par, kp_max)
    w = plant_scales(plant)["w_ref"]
    lo, hi = np.log(w) - FREQUENCY_DECADES * np.log(10.0), np.log(w) + FREQUENCY_DECADES * np.log(10.0)
    if isinstance(getattr(par, "base", par), RitzParameterization):      # also the first-order seed family
        box[0] = (float(lo), float(hi))
    elif isinstance(par, ThirdOrderParameterization):
        for i in range(par.m):
            box[6 * i] = (float(lo), float(hi + np.log(3.0)))
            box[6 * i + 2] = (float(3 * lo), float(3 * hi))
    return box


def plant_scales(plant: GeneralizedPlant) -> dict[str, float]:
    """Reference frequency, rate-feedback gain and position gain of a plant.

    * ``w_ref``: the geometric mean of the nonzero modal frequencies
      ``|eig(A)|`` (those above ``1e-6`` of the largest);
    * ``d_ref = w_ref / ||C2 B2||``: the rate gain whose rigid-body pole sits
      at ``w_ref`` (``C2 B2`` is the high-frequency gain of the rate output);
    * ``k_ref = w_ref^2 / ||Cp A B2||`` for the prewrap (1 without ``Cp``).
    """
    lam = np.abs(np.linalg.eigvals(plant.A))
    big = float(np.max(lam)) if lam.size else 1.0
    nz = lam[lam > 1e-6 * max(big, 1e-300)]
    w_ref = float(np.exp(np.mean(np.log(nz)))) if nz.size else 1.0
    cb = float(np.linalg.norm(plant.C2 @ plant.B2, 2))
    d_ref = w_ref / cb if cb > 0 else 1.0
    k_ref = 1.0
    if plant.Cp is not None:
        cab = float(np.linalg.norm(plant.Cp @ plant.A @ plant.B2, 2))
        k_ref = w_ref ** 2 / cab if cab > 0 else 1.0
    return {"w_ref": w_ref, "d_ref": d_ref, "k_ref": k_ref}
