"""Linear time responses of the controlled manipulators.

:func:`simulate_initial` is the single-link linear regulation response of the
paper's Section 5 (Figs. 3, 6 and 8): the closed loop of the proportional
prewrap and the SPR rate controller released from a tip initial condition.
The nonlinear two-link tracking of Section 6 is :mod:`lmispr.simulate.tracking`.

Conventions are those of ARCHITECTURE.md: the controller ``G = (Ac, Bc, Cc)``
is strictly proper and closes the loop as ``u = -G y`` after the prewrap
``u = -Kp Cp x``, so the total input is ``u = -Kp Cp x - Cc xc``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

from ..h2 import STABILITY_RTOL
from ..plant import GeneralizedPlant, as_kp
from ..systems import as_controller, as_matrix, as_real_number, as_real_vector

__all__ = ["InitialResponse", "simulate_initial", "true_tip_outputs"]


@dataclass(frozen=True)
class InitialResponse:
    """The result of :func:`simulate_initial`.

    Attributes
    ----------
    t : numpy.ndarray
        Times (s), shape ``(N,)``.
    rho, rho_dot : numpy.ndarray
        The true tip position (m) and velocity (m/s), ``mu = 1``.
    rho_mu : numpy.ndarray
        The fed-back mu-tip position ``Cp x`` (m); NaN-filled when the plant
        has no ``Cp``.
    u : numpy.ndarray
        The total control input ``-Kp Cp x - Cc xc``, shape ``(N, m)``
        (``u = tau / J_theta`` on the single-link arm).
    x, xc : numpy.ndarray
        Plant and controller states, shapes ``(N, n)`` and ``(N, nc)``.
    x0 : numpy.ndarray
        The initial closed-loop state ``[x(0); xc(0)]``.
    stable : bool
        Whether the closed-loop matrix is Hurwitz, with the margin of
        :func:`lmispr.h2_norm` (``max Re eig < -1e-12 max(1, ||Acl||_1)``).
    spectral_abscissa : float
        ``max Re eig`` of the closed-loop matrix.
    """

    t: np.ndarray
    rho: np.ndarray
    rho_dot: np.ndarray
    rho_mu: np.ndarray
    u: np.ndarray
    x: np.ndarray
    xc: np.ndarray
    x0: np.ndarray
    stable: bool
    spectral_abscissa: float


def true_tip_outputs(plant: GeneralizedPlant) -> tuple[np.ndarray, np.ndarray]:
    """The rows ``c_pos``, ``c_vel`` with ``rho = c_pos x`` and ``rho' = c_vel x`` (true tip).

    The single-link plant's performance output is ``z = [w_p rho; w_r rho';
    w_u u]`` with the weights in ``plant.metadata["weights"]``, so the true
    tip rows are the first two rows of ``C1`` divided by their weights.
    When a weight is zero the rows are rebuilt from the mu-tip output ``Cp``
    and ``mu`` instead (``Cp = [L, mu phi(L)', 0]``).

    Raises
    ------
    ValueError
        If the plant is not a SISO single-link-type plant with this
        metadata.

    Examples
    --------
    >>> import lmispr
    >>> cp, cv = true_tip_outputs(lmispr.plants.single_link())
    >>> float(cp[0]), float(cv[3])
    (1.0, 1.0)
    """
    md = plant.metadata
    w = md.get("weights") if isinstance(md, dict) else None
    if not plant.is_siso or plant.n % 2 or not isinstance(w, dict):
        raise ValueError(f"plant {plant.name!r} is not a single-link manipulator model: simulate_initial needs a "
                         f"SISO plant with state [q; q'] and metadata['weights'] (found n={plant.n}, m={plant.m}, "
                         f"p={plant.p}, weights={'present' if isinstance(w, dict) else 'absent'})")
    N = plant.n // 2
    wp, wr = float(w.get("tip_position", 0.0)), float(w.get("tip_rate", 0.0))
    if wp > 0 and wr > 0:
        return plant.C1[0] / wp, plant.C1[1] / wr
    mu = float(md.get("mu", 0.0))
    if plant.Cp is None or not mu > 0:
        raise ValueError(f"plant {plant.name!r}: the true tip output cannot be recovered (zero tip weights and "
                         f"no Cp with mu > 0)")
    tip = plant.Cp[0, :N].copy()
    tip[1:] /= mu
    zero = np.zeros(N)
    return np.concatenate([tip, zero]), np.concatenate([zero, tip])


def simulate_initial(plant: GeneralizedPlant, controller: Any, Kp: Any = None, x0: Any = None,
                     rho0: tuple[float, float] = (np.pi / 4, 1.0), t_final: float = 10.0,
                     n_points: int = 2001) -> InitialResponse:
    """Linear single-link regulation response from a tip initial condition.

    The loop is closed without disturbance or noise::

        x'  = (A - B2 Kp Cp) x - B2 Cc xc
        xc' = Ac xc + Bc C2 x

    and integrated exactly on a uniform grid: with ``Phi = expm(Acl dt)``
    the state obeys ``X_{k+1} = Phi X_k``, which has no truncation error and
    no stiffness problem whatever the controller's bandwidth.

    **Initial state.** Unless ``x0`` is given, the arm starts as a rigid body
    with the tip at ``rho0 = (rho(0), rho'(0))`` (the paper uses
    ``(pi/4 m, 1 m/s)``, Section 5): ``theta(0) = rho(0) / L``,
    ``theta'(0) = rho'(0) / L``, all elastic coordinates and rates zero and
    the controller state zero. Here ``L`` is the hub-angle coefficient of
    the true-tip output (the link length), so that the true tip of the
    initial state is exactly ``rho0``.

    Parameters
    ----------
    plant : GeneralizedPlant
        A single-link plant (state ``[theta, q_e, theta', q_e']`` and
        ``metadata["weights"]``), for example ``lmispr.plants.single_link()``
        or the same with ``tip_mass_factor=1.5``.
    controller : tuple or object with Ac, Bc, Cc
        The strictly proper controller (a ``DesignResult`` works).
    Kp : float or array_like, optional
        The proportional gain on ``Cp x``; None applies none.
    x0 : array_like, optional
        The plant state (length ``n``) or the closed-loop state (length
        ``n + nc``) at ``t = 0``; overrides ``rho0``.
    rho0 : tuple of float
        True tip position (m) and velocity (m/s) at ``t = 0``.
    t_final : float
        Final time (s), default 10.
    n_points : int
        Number of time samples, default 2001.

    Returns
    -------
    InitialResponse

    Raises
    ------
    ValueError
        On a plant that is not single-link-like, a controller of the wrong
        shape, a bad ``x0``, ``t_final <= 0`` or ``n_points < 2``.

    Examples
    --------
    >>> import numpy as np, lmispr
    >>> plant = lmispr.plants.single_link()
    >>> g = ([[-67.5816]], [[1.0]], [[147.0903]])          # paper Table 2, n = 1
    >>> r = simulate_initial(plant, g, Kp=2.1565, t_final=20.0)
    >>> round(float(r.rho[0]), 4), round(float(r.rho_dot[0]), 4), r.stable
    (0.7854, 1.0, True)
    >>> bool(abs(r.rho[-1]) < 1e-3)
    True
    """
    if not isinstance(plant, GeneralizedPlant):
        raise TypeError(f"plant must be a GeneralizedPlant, found {type(plant).__name__}")
    t_final = as_real_number(t_final, "t_final", positive=True)
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 2:
        raise ValueError(f"n_points must be an integer >= 2, found {n_points!r}")
    c_pos, c_vel = true_tip_outputs(plant)
    Acl, K, Cc = _regulation_loop(plant, controller, Kp)
    n, nc = plant.n, Cc.shape[1]
    z0 = _initial_state(plant, nc, c_pos, x0, rho0)

    t = np.linspace(0.0, float(t_final), int(n_points))
    Phi = sla.expm(Acl * (t[1] - t[0]))
    Z = np.empty((t.size, n + nc))
    Z[0] = z0
    for k in range(1, t.size):
        Z[k] = Phi @ Z[k - 1]
    X, XC = Z[:, :n], Z[:, n:]
    u = -(XC @ Cc.T)
    rho_mu = np.full(t.size, np.nan)
    if plant.Cp is not None:
        rho_mu = X @ plant.Cp[0]
        if K is not None:
            u = u - (X @ plant.Cp.T) @ K.T
    abscissa = float(np.max(np.linalg.eigvals(Acl).real))
    # The stability criterion of lmispr.h2_norm, so that a response called
    # stable here has a finite J2 there.
    stable = abscissa < -STABILITY_RTOL * max(1.0, float(np.linalg.norm(Acl, 1)))
    return InitialResponse(t=t, rho=X @ c_pos, rho_dot=X @ c_vel, rho_mu=rho_mu, u=u, x=X, xc=XC, x0=z0,
                           stable=bool(stable), spectral_abscissa=abscissa)


def _regulation_loop(plant: GeneralizedPlant, controller: Any, Kp: Any) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """The closed-loop matrix of :func:`simulate_initial`, the prewrap gain (None: none) and ``Cc``."""
    Ac, Bc, Cc = as_controller(controller)
    if Bc.shape[1] != plant.p or Cc.shape[0] != plant.m:
        raise ValueError(f"controller must map {plant.p} measurement(s) to {plant.m} input(s), "
                         f"found Bc with {Bc.shape[1]} columns and Cc with {Cc.shape[0]} rows")
    A = plant.A
    K = None
    if Kp is not None:
        if plant.Cp is None:
            raise ValueError(f"Kp was given but plant {plant.name!r} has no position output Cp")
        K = as_kp(Kp, plant.m)
        A = A - plant.B2 @ K @ plant.Cp
    return np.block([[A, -plant.B2 @ Cc], [Bc @ plant.C2, Ac]]), K, Cc


def _initial_state(plant: GeneralizedPlant, nc: int, c_pos: np.ndarray, x0: Any,
                   rho0: tuple[float, float]) -> np.ndarray:
    """The closed-loop state at ``t = 0`` of :func:`simulate_initial` (rigid body at ``rho0`` unless ``x0``)."""
    n = plant.n
    if x0 is None:
        L = float(c_pos[0])
        if not L > 0:
            raise ValueError(f"the true-tip output of {plant.name!r} has no hub-angle term; give x0 explicitly")
        N = n // 2
        z0 = np.zeros(n + nc)
        r0 = as_real_vector(rho0, "rho0")
        if r0.size != 2:
            raise ValueError(f"rho0 must be (tip position, tip rate), found {r0.size} value(s)")
        z0[0] = r0[0] / L
        z0[N] = r0[1] / L
        return z0
    z0 = as_matrix(x0, "x0").ravel()
    if z0.size == n:
        z0 = np.concatenate([z0, np.zeros(nc)])
    elif z0.size != n + nc:
        raise ValueError(f"x0 must have {n} (plant) or {n + nc} (plant + controller) entries, found {z0.size}")
    if not np.all(np.isfinite(z0)):
        raise ValueError("x0 must be finite")
    return z0
