"""The closed loop of the nonlinear two-link arm: rigid feedforward plus SPR feedback (paper, Secs. 3.1 and 6).

This module holds the model that :func:`lmispr.simulate.simulate_tracking`
integrates: the desired motion, the tip kinematics and the closed-loop
right-hand side with its model Jacobian (:class:`TrackingLoop`).

:func:`simulate_tracking` integrates the full nonlinear flexible two-link arm
(:class:`lmispr.plants.TwoLinkArm`: configuration-dependent mass matrix,
Coriolis and centrifugal terms, elastic stiffness) in closed loop with the
controller designed on its linearisation at ``theta_b``, as in Figs. 10, 12
and 14 of Forbes and Damaren (2011).

Desired motion (eq. (3))
------------------------
``theta_d(t) = theta_a + p(s) (theta_b - theta_a)`` with ``s = t / T``
clipped to ``[0, 1]``, ``p(s) = 10 s^3 - 15 s^4 + 6 s^5`` and ``T`` the move
time, from ``theta_a = (0, 0)`` to ``theta_b = (-15 deg, -30 deg)``, then
held. The desired tip motion is ``rho_d = F_r(theta_d)`` and
``rho_d' = J_r(theta_d) theta_d'`` (rigid kinematics).

Control law
-----------
``tau = tau_ff + tau_fb`` with

* ``tau_ff = M_thetatheta(theta_d, 0) theta_d'' - f_non,theta(theta_d, 0,
  theta_d', 0)``: the rigid inverse dynamics along the desired motion;
* ``tau_fb = J_theta' u`` with ``u = -Kp (rho_mu - rho_d) - Cc xc`` and
  ``xc' = Ac xc + Bc (rho_mu' - rho_d')``, that is ``u = -[Kp (rho_mu -
  rho_d) + G (rho_mu' - rho_d')]``, the loop ``u = -G y`` of the design
  model, whose input is ``u = J_theta^-T tau``.

The fed-back signals are the paper's mu-tip: the rate of eq. (2),
``rho_mu' = J_theta(q) theta' + mu J_e(q) q_e'``
(:meth:`~lmispr.plants.TwoLinkArm.mu_tip_rate`), and the position
``rho_mu = mu rho_{mu=1} + (1 - mu) F_r(theta)``
(:meth:`~lmispr.plants.TwoLinkArm.mu_tip_position`).

``J_theta`` in ``tau_fb = J_theta' u`` is by default the joint-angle block of
the true tip Jacobian at the current state, ``J_theta(theta, q_e)``
(:meth:`~lmispr.plants.TwoLinkArm.rigid_jacobian` of the full ``q``). It is
the matrix of eq. (2) (so that ``u' rho_mu' = tau' theta' + mu u' J_e
q_e'``, the power balance behind the passivity of ``u -> rho_mu'``), and at
rest at ``theta_b`` it is the ``J_theta`` with which
:meth:`~lmispr.plants.TwoLinkArm.linearize` builds ``u = J_theta^-T tau``.
``feedback_jacobian="rigid"`` uses ``J_theta(theta, 0)`` instead; the two
differ by ``O(q_e)`` and linearise to the same design model.

Payload mismatch
----------------
``payload_factor`` scales both payloads (masses and inertias) of the
*simulated* arm; the feedforward by default keeps the nominal model
(``feedforward="nominal"``), as a real controller that does not know the
payload would, so the 1.5x runs test robustness to a model error in both
the feedforward and the feedback. ``feedforward="true"`` uses the scaled
model, ``feedforward="none"`` switches it off.

"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..plant import as_kp
from ..plants.two_link import TwoLinkArm
from ..systems import as_controller

__all__ = ["THETA_A", "DEFAULT_MOVE_TIME", "DEFAULT_T_FINAL", "quintic_profile", "TipKinematics", "TrackingLoop",
           "as_fixed_vector", "coerce_loop"]

#: The start configuration of the paper's manoeuvre, ``(0, 0)`` rad.
THETA_A = (0.0, 0.0)
#: The default move time ``t_b - t_a`` (s); the paper does not state it.
DEFAULT_MOVE_TIME = 2.0
#: The default simulated time (s).
DEFAULT_T_FINAL = 10.0


def quintic_profile(t: Any, move_time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The normalised quintic of eq. (3) and its first two time derivatives.

    ``p(s) = 10 s^3 - 15 s^4 + 6 s^5`` with ``s = t / move_time`` clipped to
    ``[0, 1]``; it rises from 0 to 1 with zero rate and acceleration at both
    ends.

    Parameters
    ----------
    t : float or array_like
        Time (s).
    move_time : float
        The move time ``t_b - t_a`` (s, > 0).

    Returns
    -------
    p, p_dot, p_ddot : numpy.ndarray
        ``p``, ``dp/dt`` (1/s) and ``d2p/dt2`` (1/s^2), shaped like ``t``.

    Examples
    --------
    >>> p, pd, pdd = quintic_profile([0.0, 1.0, 2.0, 3.0], 2.0)
    >>> p.tolist(), pd.tolist()
    ([0.0, 0.5, 1.0, 1.0], [0.0, 0.9375, 0.0, 0.0])
    """
    T = float(move_time)
    s = np.clip(np.asarray(t, dtype=float) / T, 0.0, 1.0)
    p = s**3 * (10.0 + s * (-15.0 + 6.0 * s))
    pd = 30.0 * s**2 * (1.0 - s) ** 2 / T
    pdd = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / T**2
    return p, pd, pdd



class TipKinematics:
    """Fused tip kinematics of a :class:`TwoLinkArm` (one trigonometric evaluation per call).

    The same formulas as :meth:`TwoLinkArm.tip_position`, :meth:`~TwoLinkArm.tip_jacobian` and
    :meth:`~TwoLinkArm.forward_kinematics` (tests check agreement to rounding), without the input
    validation and with the shared rotations computed once: the right-hand side calls it at every
    evaluation.
    """

    def __init__(self, arm: TwoLinkArm) -> None:
        p, n = arm.params, arm.n_modes_per_link
        self.L1, self.L2 = float(p.L1), float(p.L2)
        self.t1 = np.array(arm.modes1.integrals.tip_value, dtype=float)
        self.s1 = np.array(arm.modes1.integrals.tip_slope, dtype=float)
        self.t2 = np.array(arm.modes2.integrals.tip_value, dtype=float)
        self.i1, self.i2 = slice(2, 2 + n), slice(2 + n, 2 + 2 * n)
        self.N = 2 + 2 * n

    def tip(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``rho_{mu=1}(q)``, the tip Jacobian ``[J_theta, J_e]`` and ``F_r(theta)``."""
        q1, q2 = q[self.i1], q[self.i2]
        th1 = q[0]
        c1, s1 = math.cos(th1), math.sin(th1)
        tau1 = float(self.t1 @ q1)
        a2 = th1 + q[1] + float(self.s1 @ q1)
        c2, s2 = math.cos(a2), math.sin(a2)
        w2 = float(self.t2 @ q2)
        L1, L2 = self.L1, self.L2
        r1x, r1y = L1 * c1 - tau1 * s1, L1 * s1 + tau1 * c1
        r2x, r2y = L2 * c2 - w2 * s2, L2 * s2 + w2 * c2
        J = np.empty((2, self.N))
        J[0, 0], J[1, 0] = -(r1y + r2y), r1x + r2x
        J[0, 1], J[1, 1] = -r2y, r2x
        J[0, self.i1] = -s1 * self.t1 - r2y * self.s1
        J[1, self.i1] = c1 * self.t1 + r2x * self.s1
        J[0, self.i2] = -s2 * self.t2
        J[1, self.i2] = c2 * self.t2
        c12, s12 = math.cos(th1 + q[1]), math.sin(th1 + q[1])
        Fr = np.array([L1 * c1 + L2 * c12, L1 * s1 + L2 * s12])
        return np.array([r1x + r2x, r1y + r2y]), J, Fr

    def tip_and_rates(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                                    np.ndarray]:
        """``rho_{mu=1}``, ``F_r(theta)``, ``J_theta(q)``, ``J_theta theta'`` and ``J_e q_e'`` from scalars only.

        The right-hand side needs ``J_theta`` and the two rate terms, not the full Jacobian.
        """
        i1, i2 = self.i1, self.i2
        q1, q2, v1, v2 = q[i1], q[i2], v[i1], v[i2]
        th1, th12 = q[0], q[0] + q[1]
        c1, s1 = math.cos(th1), math.sin(th1)
        tau1 = float(self.t1 @ q1)
        a2 = th12 + float(self.s1 @ q1)
        c2, s2 = math.cos(a2), math.sin(a2)
        w2 = float(self.t2 @ q2)
        L1, L2 = self.L1, self.L2
        r1x, r1y = L1 * c1 - tau1 * s1, L1 * s1 + tau1 * c1
        r2x, r2y = L2 * c2 - w2 * s2, L2 * s2 + w2 * c2
        Jt = np.array([[-(r1y + r2y), -r2y], [r1x + r2x, r2x]])
        dt1, ds1, dt2 = float(self.t1 @ v1), float(self.s1 @ v1), float(self.t2 @ v2)
        Je_v = np.array([-s1 * dt1 - r2y * ds1 - s2 * dt2, c1 * dt1 + r2x * ds1 + c2 * dt2])
        Fr = np.array([L1 * c1 + L2 * math.cos(th12), L1 * s1 + L2 * math.sin(th12)])
        return np.array([r1x + r2x, r1y + r2y]), Fr, Jt, Jt @ v[:2], Je_v

    def rigid(self, th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``F_r(theta)`` and the rigid Jacobian ``J_theta(theta, 0)``."""
        c1, s1 = math.cos(th[0]), math.sin(th[0])
        c12, s12 = math.cos(th[0] + th[1]), math.sin(th[0] + th[1])
        L1, L2 = self.L1, self.L2
        Fr = np.array([L1 * c1 + L2 * c12, L1 * s1 + L2 * s12])
        Jr = np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])
        return Fr, Jr


class TrackingLoop:
    """The closed-loop right-hand side, its model Jacobian and the recorded signals."""

    def __init__(self, arm: TwoLinkArm, ff_arm: TwoLinkArm | None, Ac, Bc, Cc, Kp, mu: float,
                 move_time: float, theta_a: np.ndarray, theta_b: np.ndarray, rigid_fb: bool) -> None:
        self.arm, self.ff_arm = arm, ff_arm
        self.kin = TipKinematics(arm)
        self.Ac, self.Bc, self.Cc, self.Kp = Ac, Bc, Cc, Kp
        self.mu, self.T = mu, move_time
        self.theta_a, self.theta_b, self.dtheta = theta_a, theta_b, theta_b - theta_a
        self.rigid_fb = rigid_fb
        self.N = N = arm.n_coordinates
        self.nc = Ac.shape[0]
        self.n = 2 * N + self.nc
        self.K = arm.stiffness_matrix()
        self._qe0 = np.zeros(N - 2)
        Fr_a, _ = self.kin.rigid(theta_a)
        Fr_b, _ = self.kin.rigid(theta_b)
        z2 = np.zeros(2)
        self._rest_a = (theta_a, z2, z2, Fr_a, z2, z2)
        self._rest_b = (theta_b, z2, z2, Fr_b, z2, z2)
        self._last: tuple[float, tuple] | None = None

    # desired motion -----------------------------------------------------------
    def desired(self, t: float) -> tuple:
        """``theta_d, theta_d', theta_d'', rho_d, rho_d', tau_ff`` at ``t``."""
        if t <= 0.0:
            return self._rest_a
        if t >= self.T:
            return self._rest_b
        if self._last is not None and self._last[0] == t:
            return self._last[1]
        p, pd, pdd = quintic_profile(t, self.T)
        th = self.theta_a + float(p) * self.dtheta
        thd = float(pd) * self.dtheta
        thdd = float(pdd) * self.dtheta
        rho_d, Jr = self.kin.rigid(th)
        out = (th, thd, thdd, rho_d, Jr @ thd, self.feedforward(th, thd, thdd))
        self._last = (t, out)
        return out

    def feedforward(self, th: np.ndarray, thd: np.ndarray, thdd: np.ndarray) -> np.ndarray:
        """Rigid inverse dynamics ``M_thetatheta(theta_d, 0) theta_d'' - f_non,theta(theta_d, theta_d')``."""
        if self.ff_arm is None:
            return np.zeros(2)
        a = self.ff_arm
        q = np.concatenate([th, self._qe0])
        v = np.concatenate([thd, self._qe0])
        M = a.mass_matrix(q)
        return M[:2, :2] @ thdd - a.nonlinear_terms(q, v)[:2]

    # signals ----------------------------------------------------------------------
    def _core(self, t: float, z: np.ndarray):
        N, mu = self.N, self.mu
        q, v, xc = z[:N], z[N:2 * N], z[2 * N:]
        th_d, _, _, rho_d, rho_d_dot, tau_ff = self.desired(t)
        rho, Fr, Jt, Jt_v, Je_v = self.kin.tip_and_rates(q, v)
        rho_mu = mu * rho + (1.0 - mu) * Fr
        rho_mu_dot = Jt_v + mu * Je_v
        u = -(self.Kp @ (rho_mu - rho_d))
        if self.nc:
            u -= self.Cc @ xc
        Jfb = self.kin.rigid(q[:2])[1] if self.rigid_fb else Jt
        tau_fb = Jfb.T @ u
        return q, v, xc, rho, Jt_v + Je_v, rho_mu, rho_mu_dot, th_d, rho_d, rho_d_dot, tau_ff, tau_fb

    def signals(self, t: float, z: np.ndarray) -> dict[str, np.ndarray]:
        q, v, xc, rho, rho_dot, rho_mu, rho_mu_dot, th_d, rho_d, rho_d_dot, tau_ff, tau_fb = self._core(t, z)
        return dict(q=q, v=v, xc=xc, rho=rho, rho_dot=rho_dot, rho_d=rho_d, rho_d_dot=rho_d_dot,
                    rho_mu=rho_mu, rho_mu_dot=rho_mu_dot, theta_d=th_d, tau_ff=tau_ff, tau_fb=tau_fb,
                    tau=tau_ff + tau_fb)

    def rhs(self, t: float, z: np.ndarray) -> np.ndarray:
        N = self.N
        q, v, xc, _, _, _, rho_mu_dot, _, _, rho_d_dot, tau_ff, tau_fb = self._core(t, z)
        arm = self.arm
        r = arm.nonlinear_terms(q, v) - self.K @ q
        r[:2] += tau_ff + tau_fb
        dz = np.empty(self.n)
        dz[:N] = v
        dz[N:2 * N] = np.linalg.solve(arm.mass_matrix(q), r)
        if self.nc:
            dz[2 * N:] = self.Ac @ xc + self.Bc @ (rho_mu_dot - rho_d_dot)
        return dz

    def jac(self, t: float, z: np.ndarray) -> np.ndarray:
        """The closed-loop linearisation at ``z`` without the slow position terms (see the module notes)."""
        N, nc, arm, mu = self.N, self.nc, self.arm, self.mu
        q, v = z[:N], z[N:2 * N]
        _, J, _ = self.kin.tip(q)
        Jmu = J.copy()
        Jmu[:, 2:] *= mu                      # d rho_mu / dq = d rho_mu' / dq', to O(q_e)
        Jfb = self.kin.rigid(q[:2])[1] if self.rigid_fb else J[:, :2]
        Minv = np.linalg.inv(arm.mass_matrix(q))
        MinvB = Minv[:, :2]                   # M^-1 Bhat
        # f_non is quadratic in q', so the central difference is exact up to rounding.
        h = 1e-6 * max(1.0, float(np.max(np.abs(v))))
        dfdv = np.empty((N, N))
        for i in range(N):
            dv = np.zeros(N)
            dv[i] = h
            dfdv[:, i] = (arm.nonlinear_terms(q, v + dv) - arm.nonlinear_terms(q, v - dv)) / (2 * h)
        G = np.zeros((self.n, self.n))
        G[:N, N:2 * N] = np.eye(N)
        G[N:2 * N, :N] = -Minv @ self.K - MinvB @ (Jfb.T @ self.Kp @ Jmu)
        G[N:2 * N, N:2 * N] = Minv @ dfdv
        if nc:
            G[N:2 * N, 2 * N:] = -MinvB @ (Jfb.T @ self.Cc)
            G[2 * N:, N:2 * N] = self.Bc @ Jmu
            G[2 * N:, 2 * N:] = self.Ac
        return G



def as_fixed_vector(x: Any, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), found {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, found {a.tolist()}")
    return a.copy()


def coerce_loop(arm: Any, controller: Any, Kp: Any) -> tuple[TwoLinkArm, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    if arm is None:
        arm = TwoLinkArm()
    if not isinstance(arm, TwoLinkArm):
        raise TypeError(f"arm must be a lmispr.plants.TwoLinkArm, found {type(arm).__name__}")
    if controller is None:
        Ac, Bc, Cc = np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0))
    else:
        Ac, Bc, Cc = as_controller(controller)
        if Bc.shape[1] != 2 or Cc.shape[0] != 2:
            raise ValueError(f"controller must have 2 inputs and 2 outputs (the two-link arm's rho_mu' and u), "
                             f"found {Bc.shape[1]} inputs and {Cc.shape[0]} outputs")
        eig = np.linalg.eigvals(Ac) if Ac.size else np.zeros(0)
        if np.any(eig.real >= 0):
            raise ValueError(f"controller.Ac must be Hurwitz, found max Re eig {eig.real.max():.6g}")
    if Kp is None:
        Kp = getattr(controller, "Kp", None)
    Kpm = np.zeros((2, 2)) if Kp is None else as_kp(Kp, 2)
    return arm, Ac, Bc, Cc, Kpm
