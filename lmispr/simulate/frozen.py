"""Frozen-configuration diagnostics of the two-link tracking loop.

configurations along the move. With an SPR controller every frozen loop is
stable (``u -> rho_mu'`` is passive at every configuration); a controller
that is not SPR, such as the unconstrained H2-optimal one, can be stable at
``theta_b`` and unstable on the way there, which the nonlinear run shows as
vibration that grows during the move.

"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..h2 import closed_loop
from ..plants.single_link import _check_mu
from ..plants.two_link import THETA_B, TwoLinkArm
from ..systems import as_real_vector
from .arm_loop import THETA_A, as_fixed_vector, coerce_loop

__all__ = ["FrozenPathSpectrum", "frozen_path_spectrum"]


@dataclass(frozen=True, eq=False)
class FrozenPathSpectrum:
    """The result of :func:`frozen_path_spectrum`.

    Attributes
    ----------
    fractions : numpy.ndarray
        Path fractions ``s`` (``theta = theta_a + s (theta_b - theta_a)``).
    theta : numpy.ndarray
        The configurations (rad), shape ``(k, 2)``.
    abscissa : numpy.ndarray
        ``max Re eig`` of the closed loop linearised there (1/s); NaN where
        ``J_theta`` is singular.
    frequency : numpy.ndarray
        ``|Im|`` of that rightmost eigenvalue (rad/s).
    """

    fractions: np.ndarray
    theta: np.ndarray
    abscissa: np.ndarray
    frequency: np.ndarray

    @property
    def stable_everywhere(self) -> bool:
        """True when every finite abscissa is negative."""
        a = self.abscissa[np.isfinite(self.abscissa)]
        return bool(len(a) and np.all(a < 0))


def frozen_path_spectrum(arm: TwoLinkArm | None, controller: Any, Kp: Any = None, *,
                         fractions: Any = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0),
                         payload_factor: float = 1.0, mu: float = 0.8, theta_a: Any = THETA_A,
                         theta_b: Any = THETA_B) -> FrozenPathSpectrum:
    """Closed-loop stability of the loop linearised at rest at configurations along the move.

    A diagnostic for :func:`simulate_tracking`: the design model is the
    linearisation at ``theta_b`` only, and the nonlinear run visits every
    configuration between ``theta_a`` and ``theta_b``. An SPR controller on
    the passive map ``u -> rho_mu'`` keeps every frozen loop stable; a
    controller that is not SPR need not (an unstable frozen loop predicts
    vibration growth while the arm passes there). The linearisation is
    :meth:`TwoLinkArm.linearize` with ``u = J_theta^-T tau`` at each
    configuration, closed with ``(Ac, Bc, Cc)`` after the ``Kp`` prewrap
    (:func:`lmispr.h2.closed_loop`).

    Parameters
    ----------
    arm, controller, Kp, payload_factor, mu, theta_a, theta_b
        As in :func:`simulate_tracking`.
    fractions : array_like, optional
        Path fractions in ``[0, 1]``; ``theta_2 = 0`` (``J_theta``
        singular, the start of the paper's move) gives NaN.

    Returns
    -------
    FrozenPathSpectrum

    Examples
    --------
    >>> import numpy as np
    >>> G = (-50.0 * np.eye(2), np.eye(2), 500.0 * np.eye(2))
    >>> fp = frozen_path_spectrum(None, G, 40.0, fractions=(0.0, 0.5, 1.0))
    >>> bool(np.isnan(fp.abscissa[0])), fp.stable_everywhere
    (True, True)
    """
    arm, Ac, Bc, Cc, Kpm = coerce_loop(arm, controller, Kp)
    pf = float(payload_factor)
    if not (np.isfinite(pf) and pf > 0):
        raise ValueError(f"payload_factor must be positive and finite, found {pf:g}")
    mu = _check_mu(mu)
    sim_arm = arm if pf == 1.0 else TwoLinkArm(arm.params.with_payload_factor(pf), arm.n_modes_per_link)
    th_a, th_b = as_fixed_vector(theta_a, 2, "theta_a"), as_fixed_vector(theta_b, 2, "theta_b")
    s = as_real_vector(fractions, "fractions")
    if np.any((s < 0) | (s > 1)):
        raise ValueError(f"fractions must lie in [0, 1], found {s[(s < 0) | (s > 1)][0]:g}")
    theta = th_a[None, :] + s[:, None] * (th_b - th_a)[None, :]
    alpha = np.full(len(s), np.nan)
    freq = np.full(len(s), np.nan)
    K = Kpm if np.any(Kpm) else None
    for i, th in enumerate(theta):
        try:
            plant = sim_arm.linearize(th, mu=mu)
        except ValueError:           # J_theta singular at this configuration (theta_2 = 0): NaN
            continue
        ev = np.linalg.eigvals(closed_loop(plant, (Ac, Bc, Cc), K).Azw)
        j = int(np.argmax(ev.real))
        alpha[i], freq[i] = ev[j].real, abs(ev[j].imag)
    for a in (s, theta, alpha, freq):
        a.setflags(write=False)
    return FrozenPathSpectrum(fractions=s, theta=theta, abscissa=alpha, frequency=freq)
