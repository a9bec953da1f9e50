"""The paper's nonconvex route: SPR parameterizations optimised by SQP with exact gradients.

Forbes and Damaren (2011), Sections 5 (SISO) and 6 (MIMO), minimise the
closed-loop ``J2`` over three controller parameterizations with an SQP method.
Here each design is one function call returning a certified
:class:`~lmispr.design.result.DesignResult`:

* :func:`design_third_order`, method ``paper-third-order``: Section 5.1
  (SISO) and 6.1 (MIMO, third-order blocks on the diagonal);
* :func:`design_ritz`, method ``paper-ritz``: Section 5.2 (SISO) and 6.2
  (MIMO, ``g(s) Z``), with the design-space expansion ``n = 1..5``;
* :func:`design_state_space`, method ``paper-state-space``: Sections 5.3
  and 6.3, the full-order KYP-constructed controller.

Optimiser
---------
SciPy's SLSQP on ``J2^2`` normalised by its value at the start, with the
exact gradient (:func:`lmispr.parameterizations.j2_and_gradient`: the adjoint
Lyapunov gradient of ``J2^2`` chained with the parameterization's Jacobian),
``ftol = 1e-8`` (``1e-5`` for the MIMO third-order design, as in the paper).
Linear variables are scaled by their magnitude at the start. Positivity
(``a, b, c, k``, Hurwitz and SPR margins, ``Kp``, ``Z``, ``Q``, ``R``,
``Qc``) is built into the parameterizations (logarithms and ``U D U'``
factors), so SLSQP sees only box bounds, plus, for the Ritz design, the
linear frequency-domain SPR constraints.

Unstable evaluations. If a trial point gives an unstable closed loop (or a
Riccati failure), the objective returns the finite, smooth penalty
``1e6 (1 + ||y - y_s||^2)`` with its exact gradient, where ``y_s`` is the
last stable point in scaled coordinates: far above every stable value, so
SLSQP's line search backtracks towards ``y_s``. It never raises.

Multi-start. Every design starts from documented, deterministic points
derived from a first-order seed (:func:`first_order_seed`: a coarse log grid
over ``(a, h1 / a, Kp)`` scaled by the plant's frequencies and gains), plus
``seed``-driven perturbations. ``quick=True`` uses one start and looser
iteration limits (for CI: a few seconds).

Certification. Every returned controller goes through
:func:`lmispr.certify.certify_spr` (``certify=True``, the default); its
verdict is in ``result.verdict``. For the third-order and state-space designs
the local optima of all starts are certified in increasing ``J2`` and the best
CERTIFIED one is returned (the others are listed in
``info["certification_fallback"]``); a controller that is not CERTIFIED is
flagged in ``result.message``, never presented as SPR.
"""

from typing import Callable

from ..result import DesignResult
from .bounds import FREQUENCY_DECADES as FREQUENCY_DECADES
from .bounds import design_bounds as design_bounds
from .bounds import kp_bounds as kp_bounds
from .driver import PENALTY as PENALTY
from .driver import OptimizationRun as OptimizationRun
from .driver import SQPSettings as SQPSettings
from .driver import UnstableStart as UnstableStart
from .driver import optimize as optimize
from .hinf import design_ritz_hinf as design_ritz_hinf
from .hinf import design_state_space_hinf as design_state_space_hinf
from .hinf import design_third_order_hinf as design_third_order_hinf
from .hinf import optimize_hinf as optimize_hinf
from .ritz import design_ritz as design_ritz
from .ritz import ritz_evolution_table as ritz_evolution_table
from .seed import first_order_seed as first_order_seed
from .state_space import design_state_space as design_state_space
from .third_order import design_third_order as design_third_order

__all__ = [
    "design_third_order",
    "design_ritz",
    "design_state_space",
    "design_third_order_hinf",
    "design_ritz_hinf",
    "design_state_space_hinf",
    "optimize_hinf",
    "ritz_evolution_table",
    "first_order_seed",
    "optimize",
    "OptimizationRun",
    "kp_bounds",
    "design_bounds",
    "SQPSettings",
    "PENALTY",
    "UnstableStart",
    "FREQUENCY_DECADES",
    "METHODS",
]

#: The study's entry points, by method id.
METHODS: dict[str, Callable[..., DesignResult]] = {
    "paper-third-order": design_third_order,
    "paper-ritz": design_ritz,
    "paper-state-space": design_state_space,
    "paper-third-order-hinf": design_third_order_hinf,
    "paper-ritz-hinf": design_ritz_hinf,
    "paper-state-space-hinf": design_state_space_hinf,
}
