"""Nonlinear two-link tracking with the controller on a computer: sample and hold at period ``h``.

:func:`simulate_sampled_tracking` runs the manoeuvre of
:func:`lmispr.simulate.simulate_tracking` (the same desired motion, feedforward,
mu-tip feedback and arm; see :mod:`lmispr.simulate.arm_loop`) with the control
law evaluated only at ``t_k = k h``:

.. math::

    e_k = \\dot\\rho_\\mu(t_k) - \\dot\\rho_d(t_k), \\quad
    u_k = -K_p(\\rho_\\mu(t_k) - \\rho_d(t_k)) - (C_d \\xi_k + D_d e_k), \\quad
    \\xi_{k+1} = A_d \\xi_k + B_d e_k,

    \\tau(t) = \\tau_{ff}(t_k) + J_\\theta(q(t_k))^T u_k \\quad (t_k \\le t < t_{k+1}),

so the whole torque, feedforward included, is computed at the sample and held
(no computation delay). ``(A_d, B_d, C_d, D_d)`` is the continuous design
discretised by :func:`lmispr.discretize` (default the SPR-preserving
``"spr"`` map). Between samples the arm (no controller states any more, modes
up to about 860 rad/s, not stiff) is integrated with SciPy's ``DOP853``,
restarted at every sample because the held torque jumps there.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np
import scipy.integrate as si

from ..discretize import Discretization, discretize
from ..plants.single_link import _check_mu
from ..plants.two_link import THETA_B, TwoLinkArm
from ..systems import as_real_number
from .arm_loop import DEFAULT_MOVE_TIME, DEFAULT_T_FINAL, THETA_A, TrackingLoop, as_fixed_vector, coerce_loop
from .tracking import TrackingResult, _divergence_test, _initial_state, _record, _scaled_atol

__all__ = ["simulate_sampled_tracking"]


def _law(cl: TrackingLoop, t: float, q: np.ndarray, v: np.ndarray, xi: np.ndarray, Kp: np.ndarray,
         mats: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(tau, tau_ff, tau_fb, xi_next)`` of the digital law at the sample ``t``."""
    Ad, Bd, Cd, Dd = mats
    _, _, _, rho_d, rho_d_dot, tau_ff = cl.desired(t)
    rho, Fr, Jt, Jt_v, Je_v = cl.kin.tip_and_rates(q, v)
    mu = cl.mu
    e = Jt_v + mu * Je_v - rho_d_dot
    u = -(Kp @ (mu * rho + (1.0 - mu) * Fr - rho_d))
    if Ad.shape[0]:
        u = u - Cd @ xi
        xi = Ad @ xi + Bd @ e
    u = u - Dd @ e
    tau_fb = Jt.T @ u
    return tau_ff + tau_fb, tau_ff, tau_fb, xi


def simulate_sampled_tracking(arm: TwoLinkArm | None, controller: Any, Kp: Any = None, *, sample_period: float,
                              method: str = "spr", t_final: float = DEFAULT_T_FINAL,
                              move_time: float = DEFAULT_MOVE_TIME, payload_factor: float = 1.0, mu: float = 0.8,
                              feedforward: str = "nominal", theta_a: Any = THETA_A, theta_b: Any = THETA_B,
                              q0: Any = None, qdot0: Any = None, output_every: int | None = None, rtol: float = 1e-6,
                              atol_position: float = 1e-7, divergence_bound: float = 1.0, max_seconds: float = 600.0,
                              settling_tol: float = 1e-3) -> TrackingResult:
    """The paper's two-link manoeuvre with a sampled (zero-order-hold) controller.

    Parameters
    ----------
    arm : TwoLinkArm or None
        The nominal arm (None: ``TwoLinkArm()``).
    controller : DesignResult, tuple, control.StateSpace or Discretization
        The continuous rate controller (discretised with ``method`` at
        ``sample_period``), or an already discretised one (its ``dt`` must
        equal ``sample_period``).
    Kp : float or array_like, optional
        The proportional gain (default ``controller.Kp`` when it has one).
    sample_period : float
        ``h`` (s); 1e-3, 2e-3 and 5e-3 are the 1 kHz, 500 Hz and 200 Hz cases.
    method : str
        The :func:`lmispr.discretize` method (default ``"spr"``).
    t_final, move_time, payload_factor, mu, feedforward, theta_a, theta_b, q0, qdot0 :
        As in :func:`lmispr.simulate.simulate_tracking` (``feedforward`` in
        ``{"nominal", "true", "none"}``).
    output_every : int, optional
        Record every this many samples (default: about every 2 ms, and at
        least every sample); the output times are sample instants, where the
        state is exact up to the integrator's tolerance.
    rtol, atol_position : float
        ``DOP853`` tolerances between samples: relative (default 1e-6) and
        absolute, expressed as tip motion (m, default 1e-7), as in
        :func:`~lmispr.simulate.simulate_tracking`.
    divergence_bound, max_seconds, settling_tol :
        As in :func:`~lmispr.simulate.simulate_tracking`.

    Returns
    -------
    TrackingResult
        ``tau``, ``tau_ff`` and ``tau_fb`` are the held values; ``xc`` holds
        the discrete controller state ``xi_k`` (held); ``stats`` records the
        sample period, the method and the controller's discrete SPR verdict.

    Examples
    --------
    >>> import numpy as np
    >>> from lmispr.simulate.sampled_tracking import simulate_sampled_tracking
    >>> G = (-50.0 * np.eye(2), np.eye(2), 500.0 * np.eye(2))       # 500/(s + 50) I, Kp = 40 I
    >>> r = simulate_sampled_tracking(None, G, 40.0, sample_period=2e-3, t_final=2.0)
    >>> r.status, r.stats["discrete_verdict"], bool(r.metrics["max_tip_error"] < 0.05)
    ('completed', 'certified', True)
    """
    started = time.perf_counter()
    h = as_real_number(sample_period, "sample_period", positive=True)
    disc = controller if isinstance(controller, Discretization) else None
    if disc is not None:
        if abs(disc.dt - h) > 1e-12 * h:
            raise ValueError(f"the discretised controller has dt = {disc.dt}, but sample_period = {h}")
        Ad, Bd, Cd, Dd = disc.matrices
        arm, _, _, _, Kpm = coerce_loop(arm, None, Kp)
    else:
        arm, Ac, Bc, Cc, Kpm = coerce_loop(arm, controller, Kp)
        disc = discretize((Ac, Bc, Cc), h, method) if Ac.size else None
        Ad, Bd, Cd, Dd = disc.matrices if disc is not None else (np.zeros((0, 0)), np.zeros((0, 2)),
                                                                 np.zeros((2, 0)), np.zeros((2, 2)))
    mu = _check_mu(mu)
    t_final = as_real_number(t_final, "t_final", positive=True)
    move_time = as_real_number(move_time, "move_time", positive=True)
    pf = as_real_number(payload_factor, "payload_factor", positive=True)
    if feedforward not in ("nominal", "true", "none"):
        raise ValueError(f"feedforward must be 'nominal', 'true' or 'none', found {feedforward!r}")
    sim_arm = arm if pf == 1.0 else TwoLinkArm(arm.params.with_payload_factor(pf), arm.n_modes_per_link)
    ff_arm = {"nominal": arm, "true": sim_arm, "none": None}[feedforward]
    empty = np.zeros((0, 0))
    th_a, th_b = as_fixed_vector(theta_a, 2, "theta_a"), as_fixed_vector(theta_b, 2, "theta_b")
    cl = TrackingLoop(sim_arm, ff_arm, empty, np.zeros((0, 2)), np.zeros((2, 0)), np.zeros((2, 2)), mu, move_time,
                      th_a, th_b, False)
    z0 = _initial_state(cl, th_a, q0, qdot0)
    n_samples = int(math.floor(t_final / h + 1e-9))
    every = max(1, int(round(2e-3 / h))) if output_every is None else int(output_every)
    if every < 1:
        raise ValueError(f"output_every must be >= 1, found {output_every}")
    t_grid = h * np.arange(0, n_samples + 1, every)
    rtol = as_real_number(rtol, "rtol", positive=True)
    atol = _scaled_atol(sim_arm, np.zeros((2, 0)), as_real_number(atol_position, "atol_position", positive=True), 1.0)
    status, message, Z, held, keep = _run(cl, z0, (Ad, Bd, Cd, Dd), Kpm, h, t_grid, rtol, atol,
                                          _divergence_test(cl, divergence_bound), started, max_seconds)
    res = _record(cl, t_grid[:keep], Z[:keep], move_time, t_final, pf, mu, status, message, settling_tol, dict(
        method="DOP853", rtol=rtol, atol=atol.tolist(), sample_period=h, discretization=disc.method if disc else None,
        discrete_verdict=disc.verdict if disc else None, seconds=time.perf_counter() - started,
        feedforward=feedforward))
    tau, tau_ff, tau_fb, xi = (np.ascontiguousarray(a[:keep]) for a in held)
    for a in (tau, tau_ff, tau_fb, xi):
        a.setflags(write=False)
    return replace(res, tau=tau, tau_ff=tau_ff, tau_fb=tau_fb, xc=xi)


def _run(cl: TrackingLoop, z0: np.ndarray, mats: tuple[np.ndarray, ...], Kp: np.ndarray, h: float,
         t_grid: np.ndarray, rtol: float, atol: np.ndarray, diverged: Any, started: float,
         max_seconds: float) -> tuple[str, str, np.ndarray, tuple, int]:
    """Integrate between samples with the held torque; fill the output grid (states and held signals)."""
    N, arm, K = cl.N, cl.arm, cl.K
    nc = mats[0].shape[0]
    z = np.array(z0, dtype=float)
    xi = np.zeros(nc)
    Z = np.full((t_grid.size, 2 * N), np.nan)
    tau_h, ff_h, fb_h = (np.full((t_grid.size, 2), np.nan) for _ in range(3))
    xi_h = np.full((t_grid.size, nc), np.nan)
    n_samples = int(round(float(t_grid[-1]) / h))
    t_final = float(t_grid[-1])
    every = int(round((t_grid[1] - t_grid[0]) / h)) if t_grid.size > 1 else 1
    j, first = 0, None
    status, message = "completed", f"reached t_final = {t_final:g} s"
    tau = np.zeros(2)
    for k in range(n_samples):
        tk, tk1 = k * h, (k + 1) * h
        tau, tff, tfb, xi_next = _law(cl, tk, z[:N], z[N:], xi, Kp, mats)
        if k % every == 0 and j < t_grid.size:
            Z[j], tau_h[j], ff_h[j], fb_h[j], xi_h[j] = z, tau, tff, tfb, xi
            j += 1

        def rhs(t: float, y: np.ndarray, tau=tau) -> np.ndarray:
            q, v = y[:N], y[N:]
            r = arm.nonlinear_terms(q, v) - K @ q
            r[:2] += tau
            return np.concatenate([v, np.linalg.solve(arm.mass_matrix(q), r)])

        solver = si.DOP853(rhs, tk, z, tk1, rtol=rtol, atol=atol,
                           first_step=None if first is None else min(first, tk1 - tk))
        while solver.status == "running":
            solver.step()
            if solver.status == "failed":
                return "failed", f"DOP853 failed at t = {solver.t:.6g} s", Z, (tau_h, ff_h, fb_h, xi_h), max(j, 1)
        # the step size the controller proposes next (not the last step, which was cut at the sample)
        first = min(float(getattr(solver, "h_abs", h) or h), h)
        z, xi = solver.y, xi_next
        why = diverged(tk1, z)
        if why:
            status, message = "diverged", why
            break
        if time.perf_counter() - started > max_seconds:
            status = "budget"
            message = f"wall-clock budget max_seconds = {max_seconds:g} s exhausted at t = {tk1:.6g} s"
            break
    if status == "completed":
        Z[-1] = z
        tau_h[-1], ff_h[-1], fb_h[-1], xi_h[-1] = _law(cl, t_final, z[:N], z[N:], xi, Kp, mats)
        j = t_grid.size
    return status, message, Z, (tau_h, ff_h, fb_h, xi_h), max(j, 1)
