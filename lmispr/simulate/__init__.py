"""Time-domain simulation of the controlled systems.

* :mod:`lmispr.simulate.linear` -- linear responses: the single-link regulation
  from a tip initial condition (:func:`simulate_initial`, paper Section 5);
* :mod:`lmispr.simulate.arm_loop` -- the closed loop of the nonlinear two-link
  arm: desired motion (:func:`quintic_profile`), rigid feedforward and SPR
  feedback, its right-hand side and model Jacobian;
* :mod:`lmispr.simulate.tracking` -- integrating that loop on the paper's
  manoeuvre (:func:`simulate_tracking`, :class:`TrackingResult`, Section 6);
* :mod:`lmispr.simulate.frozen` -- the loop linearised at configurations along
  the move (:func:`frozen_path_spectrum`).

Layers (calls only downward): ``frozen``, ``tracking`` -> ``arm_loop``;
``linear`` stands alone; all use :mod:`lmispr.h2`, :mod:`lmispr.plant`,
:mod:`lmispr.plants` and :mod:`lmispr.systems`.
"""

from .arm_loop import DEFAULT_MOVE_TIME as DEFAULT_MOVE_TIME
from .arm_loop import DEFAULT_T_FINAL as DEFAULT_T_FINAL
from .arm_loop import THETA_A as THETA_A
from .arm_loop import quintic_profile as quintic_profile
from .frozen import FrozenPathSpectrum as FrozenPathSpectrum
from .frozen import frozen_path_spectrum as frozen_path_spectrum
from .linear import InitialResponse as InitialResponse
from .linear import simulate_initial as simulate_initial
from .linear import true_tip_outputs as true_tip_outputs
from .tracking import TrackingResult as TrackingResult
from .tracking import simulate_tracking as simulate_tracking

__all__ = ["DEFAULT_MOVE_TIME", "DEFAULT_T_FINAL", "FrozenPathSpectrum", "InitialResponse", "THETA_A",
           "TrackingResult", "frozen_path_spectrum", "quintic_profile", "simulate_initial", "simulate_tracking",
           "true_tip_outputs"]
