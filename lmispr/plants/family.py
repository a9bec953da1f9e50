"""Rebuilding a manipulator plant with another payload: the tip-mass family of a nominal plant."""

from __future__ import annotations

from typing import Sequence

from ..plant import GeneralizedPlant
from ..systems import as_real_number
from .single_link import single_link
from .two_link import two_link

__all__ = ["tip_mass_variant", "tip_mass_family", "DEFAULT_TIP_MASS_FACTORS"]

#: The tip-mass factors of the robust designs (the design card's robustness range).
DEFAULT_TIP_MASS_FACTORS: tuple[float, ...] = (0.5, 1.0, 1.5, 2.0)


def tip_mass_variant(plant: GeneralizedPlant, factor: float) -> GeneralizedPlant:
    """``plant`` rebuilt with its payload scaled by ``factor`` (relative to the plant's own payload).

    Works for the plants of :func:`lmispr.plants.single_link` and
    :func:`lmispr.plants.two_link`, whose ``metadata`` records the model
    parameters; the modes are recomputed for the new payload.

    Raises
    ------
    ValueError
        If ``plant`` is not one of the two manipulators, or ``factor`` is not positive.

    Examples
    --------
    >>> import lmispr
    >>> p = tip_mass_variant(lmispr.plants.single_link(), 2.0)
    >>> p.metadata["parameters"]["tip_mass_factor"]
    2.0
    """
    f = as_real_number(factor, "factor", positive=True)
    md = plant.metadata or {}
    if plant.name == "single-link" and "parameters" in md:
        f0 = float(md["parameters"].get("tip_mass_factor", 1.0))
        return single_link(n_modes=int(md["n_modes"]), mu=float(md["mu"]), tip_mass_factor=f0 * f,
                           weights=md.get("weights"))
    if plant.name == "two-link" and "n_modes_per_link" in md:
        f0 = float(md.get("tip_mass_factor", 1.0))
        return two_link(n_modes_per_link=int(md["n_modes_per_link"]), mu=float(md["mu"]), tip_mass_factor=f0 * f,
                        weights=md.get("weights"))
    raise ValueError(f"plant must be lmispr.plants.single_link() or two_link() (with their metadata) to be "
                     f"rebuilt with another tip mass, found {plant.name!r}")


def tip_mass_family(plant: GeneralizedPlant, factors: Sequence[float] = DEFAULT_TIP_MASS_FACTORS
                    ) -> list[GeneralizedPlant]:
    """:func:`tip_mass_variant` at each factor (a factor of 1 returns ``plant`` itself).

    Examples
    --------
    >>> import lmispr
    >>> [p.n for p in tip_mass_family(lmispr.plants.single_link(), (0.5, 1.0))]
    [6, 6]
    """
    if len(factors) == 0:
        raise ValueError("factors must hold at least one tip-mass factor, found none")
    return [plant if float(f) == 1.0 else tip_mass_variant(plant, f) for f in factors]
