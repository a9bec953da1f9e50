"""Nonlinear two-link tracking: integrating the closed loop of :mod:`lmispr.simulate.arm_loop`.

:func:`simulate_tracking` integrates the full nonlinear flexible two-link arm
(:class:`lmispr.plants.TwoLinkArm`: configuration-dependent mass matrix,
Coriolis and centrifugal terms, elastic stiffness) in closed loop with the
controller designed on its linearisation at ``theta_b``, as in Figs. 10, 12
and 14 of Forbes and Damaren (2011). The desired motion and the control law
are described in :mod:`lmispr.simulate.arm_loop`.

Integration
-----------
The state ``[q, q', xc]`` is integrated with SciPy's ``LSODA`` (Adams
methods while the problem is non-stiff, BDF once it is stiff, switched
automatically), stepped one step at a time so that a diverging run is
stopped cleanly (see :func:`simulate_tracking`). The problem is stiff: the
flexible modes reach 860 rad/s and the designed controllers have poles up
to ``6e4`` rad/s. The Jacobian of the stiff phases (``jac="model"``) is the
closed-loop linearisation at the current state: exact in the stiff terms
(``M^-1 K``, the feedback gains, ``Ac`` and the velocity dependence of
``f_non``), it omits only the slow position dependence of ``M``, ``f_non``
and ``J_theta``, which the Newton iteration absorbs; at rest it is the exact
Jacobian, the closed-loop matrix of the design model. The integration is
restarted at the end of the move, where the third derivative of the desired
motion jumps.

Default tolerances: ``rtol = 1e-6`` and absolute tolerances worth ``1e-7`` m
of tip motion per coordinate (see ``atol_position``). With the first-order
SPR controller of ``tests/test_tracking.py`` (``G = 500 / (s + 50) I``,
``Kp = 40 I`` N/m) they reproduce a ``rtol = 1e-9`` reference to ``2e-9`` m
in tip position and ``2e-6`` m/s in tip velocity over 10 s, and every metric
to at least five digits; a free 1 s motion with all modes excited drifts in
energy by ``4e-5`` relative. Measured in ``benchmarks/tracking.py``, LSODA
was the fastest of ``LSODA``, ``BDF`` and ``Radau`` at these tolerances
(``Radau`` is about 100 times more accurate per tolerance but four times
slower); explicit methods are impractical with the fast controller poles.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np
import scipy.integrate as si

from ..plants.single_link import _check_mu
from ..plants.two_link import THETA_B, TwoLinkArm
from ..systems import as_real_number
from .arm_loop import DEFAULT_MOVE_TIME, DEFAULT_T_FINAL, THETA_A, TrackingLoop, as_fixed_vector, coerce_loop

__all__ = ["TrackingResult", "simulate_tracking"]

_METHODS = ("LSODA", "Radau", "BDF", "RK45", "DOP853")
#: Tip errors below this (m) never count as growing in :attr:`TrackingResult.metrics` ``["stable"]``.
_GROWTH_FLOOR = 1e-4


# --------------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class TrackingResult:
    """The response of :func:`simulate_tracking`, sampled on a uniform time grid.

    All arrays have the time samples first. Positions are in m, angles in
    rad, torques in N m. If the run stopped early (``status != "completed"``)
    the arrays end at the stop time.

    Attributes
    ----------
    t : numpy.ndarray
        Times (s), shape ``(K,)``.
    rho, rho_dot : numpy.ndarray
        The true tip position and velocity (``mu = 1``), ``(K, 2)``.
    rho_d, rho_d_dot : numpy.ndarray
        The desired tip position ``F_r(theta_d)`` and velocity, ``(K, 2)``.
    tip_error, tip_rate_error : numpy.ndarray
        ``rho - rho_d`` and ``rho_dot - rho_d_dot``, ``(K, 2)``.
    rho_mu, rho_mu_dot : numpy.ndarray
        The fed-back mu-tip position and rate, ``(K, 2)``.
    theta, theta_dot, theta_d : numpy.ndarray
        Joint angles, rates and desired angles, ``(K, 2)``.
    q_e, q_e_dot : numpy.ndarray
        Elastic (modal) coordinates and rates, ``(K, 2 n)``.
    tau, tau_ff, tau_fb : numpy.ndarray
        Total, feedforward and feedback joint torques, ``(K, 2)``.
    xc : numpy.ndarray
        Controller states, ``(K, nc)``.
    energy : numpy.ndarray
        Mechanical energy ``1/2 q'' M q' + 1/2 q' K q`` of the arm (J).
    move_time, t_final : float
        The move time and the requested final time (s).
    payload_factor, mu : float
        The payload scaling of the simulated arm and the mu-tip parameter.
    status : str
        ``"completed"`` (reached ``t_final``), ``"diverged"`` (a state left
        the divergence bounds or became non-finite), ``"budget"`` (the step
        or wall-clock budget ran out) or ``"failed"`` (the solver failed,
        for example its step size collapsed).
    message : str
        Why the run stopped.
    settling_tol : float
        The error band of :attr:`metrics` ``["settling_time"]`` (m).
    stats : dict
        Solver statistics and settings: ``method``, ``rtol``, ``atol``
        (a list), ``jac``, ``n_steps``, ``nfev``, ``njev``, ``nlu``,
        ``seconds`` (wall-clock).
    """

    t: np.ndarray
    rho: np.ndarray
    rho_dot: np.ndarray
    rho_d: np.ndarray
    rho_d_dot: np.ndarray
    tip_error: np.ndarray
    tip_rate_error: np.ndarray
    rho_mu: np.ndarray
    rho_mu_dot: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_d: np.ndarray
    q_e: np.ndarray
    q_e_dot: np.ndarray
    tau: np.ndarray
    tau_ff: np.ndarray
    tau_fb: np.ndarray
    xc: np.ndarray
    energy: np.ndarray
    move_time: float
    t_final: float
    payload_factor: float
    mu: float
    status: str
    message: str
    settling_tol: float = 1e-3
    stats: Mapping[str, Any] = field(default_factory=dict)

    @property
    def completed(self) -> bool:
        """True when the integration reached ``t_final``."""
        return self.status == "completed"

    @property
    def stable(self) -> bool:
        """Finite, bounded and not growing (the ``stable`` entry of :attr:`metrics`)."""
        return bool(self.metrics["stable"])

    @property
    def metrics(self) -> dict[str, Any]:
        """Tracking metrics of the true tip (``mu = 1``), from the sampled response.

        * ``rms_tip_error``: ``sqrt(1/T int_0^T |rho - rho_d|^2 dt)`` over
          the move ``[0, T]`` (trapezoidal rule on the samples), m;
        * ``max_tip_error``: ``max_t |rho - rho_d|`` over the whole run, m;
        * ``final_tip_error``: ``|rho - rho_d|`` at ``t_final``, m;
        * ``residual_vibration``: the RMS tip speed ``|rho_dot|`` after the
          move, over ``[T, t_final]``, m/s;
        * ``settling_time``: the earliest time (s, from the start of the
          move) after which ``|rho - rho_d| <= settling_tol`` up to
          ``t_final``; ``inf`` if the error is outside the band at
          ``t_final``;
        * ``stable``: the run completed with finite states inside the
          divergence bounds, and the tip error is not growing at the end:
          its peak over the last third of the hold phase ``[T, t_final]``
          is at most ``max(peak over the first two thirds, 1e-4 m)``.

        If the run did not complete, ``final_tip_error`` and
        ``residual_vibration`` are NaN, ``settling_time`` is ``inf``,
        ``stable`` is False, and the other two use the samples up to the
        stop.

        Examples
        --------
        >>> from lmispr.simulate import simulate_tracking
        >>> r = simulate_tracking(None, None, None, t_final=0.5, move_time=0.5, feedforward="none")
        >>> sorted(r.metrics)[:3]
        ['final_tip_error', 'max_tip_error', 'residual_vibration']
        """
        t = self.t
        e = np.linalg.norm(self.tip_error, axis=1) if len(t) else np.zeros(0)
        T = self.move_time
        out: dict[str, Any] = {}
        mv = t <= T + 1e-12
        if np.count_nonzero(mv) >= 2:
            out["rms_tip_error"] = float(np.sqrt(si.trapezoid(e[mv] ** 2, t[mv]) / (t[mv][-1] - t[0])))
        else:
            out["rms_tip_error"] = float(e[0]) if len(e) else math.nan
        out["max_tip_error"] = float(np.max(e)) if len(e) else math.nan
        if not self.completed or not np.all(np.isfinite(e)):
            out.update(final_tip_error=math.nan, residual_vibration=math.nan, settling_time=math.inf,
                       stable=False)
            return out
        out["final_tip_error"] = float(e[-1])
        hold = t >= T - 1e-12
        speed = np.linalg.norm(self.rho_dot, axis=1)
        if np.count_nonzero(hold) >= 2:
            th = t[hold]
            out["residual_vibration"] = float(np.sqrt(si.trapezoid(speed[hold] ** 2, th) / (th[-1] - th[0])))
        else:
            out["residual_vibration"] = math.nan
        outside = np.flatnonzero(e > self.settling_tol)
        if len(outside) == 0:
            out["settling_time"] = float(t[0])
        elif outside[-1] == len(t) - 1:
            out["settling_time"] = math.inf
        else:
            out["settling_time"] = float(t[outside[-1] + 1])
        out["stable"] = _not_growing(t, e, T)
        return out


def _not_growing(t: np.ndarray, e: np.ndarray, move_time: float, floor: float = _GROWTH_FLOOR) -> bool:
    """Peak error over the last third of the hold phase <= max(peak over the rest of it, floor)."""
    t_end = t[-1]
    t0 = max(move_time, t[0])
    if t_end <= t0:
        return True
    w = (t_end - t0) / 3.0
    last = e[t >= t_end - w]
    prev = e[(t >= t0) & (t < t_end - w)]
    if len(last) == 0 or len(prev) == 0:
        return True
    return bool(np.max(last) <= max(np.max(prev), floor))


def _scaled_atol(arm: TwoLinkArm, Cc: np.ndarray, atol_position: float, atol_input: float) -> np.ndarray:
    """Absolute tolerances in physical units (see :func:`simulate_tracking`)."""
    n = arm.n_modes_per_link
    p = arm.params
    # Elastic coordinate i of link k moves the tip by about max(|phi_i(L)|, L |phi_i'(L)|) per unit.
    w1 = np.maximum(np.abs(arm.modes1.integrals.tip_value), p.L2 * np.abs(arm.modes1.integrals.tip_slope))
    w2 = np.abs(arm.modes2.integrals.tip_value)
    lever = np.concatenate([[p.L1 + p.L2, p.L2], w1, w2])
    atol_q = atol_position / np.maximum(lever, 1e-12)
    wmax = np.concatenate([[1.0, 1.0], arm.modes1.omega, arm.modes2.omega])
    atol_v = atol_q * np.maximum(wmax, 1.0)
    cn = np.abs(Cc).max(axis=0) if Cc.size else np.zeros(0)
    atol_xc = atol_input / np.maximum(cn, 1e-12)
    assert len(atol_q) == 2 + 2 * n
    return np.concatenate([atol_q, atol_v, atol_xc])


def simulate_tracking(arm: TwoLinkArm | None, controller: Any, Kp: Any = None, *,
                      t_final: float = DEFAULT_T_FINAL, move_time: float = DEFAULT_MOVE_TIME,
                      payload_factor: float = 1.0, mu: float = 0.8, feedforward: str = "nominal",
                      feedback_jacobian: str = "current", theta_a: Any = THETA_A, theta_b: Any = THETA_B,
                      q0: Any = None, qdot0: Any = None, n_points: int | None = None,
                      method: str = "LSODA", rtol: float = 1e-6, atol_position: float = 1e-7,
                      atol_input: float = 1e-6, jac: str = "model", max_step: float = math.inf,
                      divergence_bound: float = 1.0, max_steps: int = 200_000,
                      max_seconds: float = 600.0, settling_tol: float = 1e-3) -> TrackingResult:
    """Simulate the nonlinear two-link arm tracking the paper's manoeuvre under feedforward + SPR feedback.

    The desired motion is eq. (3) of Forbes and Damaren (2011) from
    ``theta_a = (0, 0)`` to ``theta_b = (-15 deg, -30 deg)`` in ``move_time``
    seconds, then held; the control law is ``tau = tau_ff + tau_fb`` of
    their Sec. 3.1 (see the module docstring). The arm starts at rest at
    ``theta_a`` with ``q_e = 0`` and zero controller state.

    Parameters
    ----------
    arm : TwoLinkArm or None
        The nominal arm (None: ``TwoLinkArm()``, Table 3 with two modes per
        link). The simulated arm is ``arm`` with both payloads scaled by
        ``payload_factor``.
    controller : DesignResult, tuple, control.StateSpace or None
        The strictly proper rate controller ``G = (Ac, Bc, Cc)`` (2 inputs,
        2 outputs, ``Ac`` Hurwitz), closed as ``u = -G (rho_mu' -
        rho_d')``; anything :func:`lmispr.systems.as_controller` accepts.
        None means no rate feedback.
    Kp : float or array_like, optional
        The proportional gain on ``rho_mu - rho_d`` (N/m): a positive scalar
        or an SPD 2 x 2 matrix. If None, ``controller.Kp`` when the
        controller has one (a ``DesignResult``), else no proportional
        feedback.
    t_final : float, optional
        Simulated time (s), default 10.
    move_time : float, optional
        ``t_b - t_a`` of eq. (3) (s), default 2. The paper does not give
        it; 2 s moves the 0.51 m manoeuvre at a peak tip speed of 0.5 m/s
        and makes the feedforward's model error visible.
    payload_factor : float, optional
        Factor (> 0) on both payload masses and inertias of the simulated
        arm (default 1).
    mu : float, optional
        The mu-tip parameter in ``[0, 1]`` (default 0.8, as in the paper).
    feedforward : {"nominal", "true", "none"}, optional
        Rigid inverse dynamics of the nominal ``arm`` (default), of the
        simulated (scaled-payload) arm, or no feedforward.
    feedback_jacobian : {"current", "rigid"}, optional
        ``J_theta(theta, q_e)`` (default) or ``J_theta(theta, 0)`` in
        ``tau_fb = J_theta' u``.
    theta_a, theta_b : array_like, optional
        Start and end joint angles (rad) of eq. (3).
    q0, qdot0 : array_like, optional
        Initial coordinates and rates, shape ``(2 + 2 n,)``; default rest
        at ``theta_a`` (for free-motion checks).
    n_points : int, optional
        Number of output samples on ``[0, t_final]`` (default: one every
        2 ms, which resolves the 860 rad/s modes without aliasing).
    method : {"LSODA", "Radau", "BDF", "RK45", "DOP853"}, optional
        The :mod:`scipy.integrate` solver (default ``"LSODA"``, the fastest
        at these tolerances in ``benchmarks/tracking.py``).
    rtol : float, optional
        Relative tolerance (default ``1e-6``).
    atol_position : float, optional
        Absolute tolerance expressed as tip displacement (m, default
        ``1e-7``): joint angle ``i`` gets ``atol_position / lever_i``,
        elastic coordinate ``j`` ``atol_position`` divided by its tip
        participation, and the rates the same times the mode frequency.
    atol_input : float, optional
        Absolute tolerance on the controller output ``u = -Cc xc`` (N,
        default ``1e-6``): state ``i`` gets ``atol_input / max|Cc[:, i]|``.
    jac : {"model", "fd"}, optional
        The Jacobian of the implicit solvers: the closed-loop model
        linearisation (default) or the solver's own finite differences.
    max_step : float, optional
        Largest step (s), default unbounded.
    divergence_bound : float, optional
        The run stops as ``"diverged"`` when the true tip error exceeds
        this (m, default 1, the arm's reach), a joint-angle error exceeds
        pi, a link's elastic tip deflection exceeds half its length, or a
        state is not finite.
    max_steps : int, optional
        Step budget (default 200000).
    max_seconds : float, optional
        Wall-clock budget (s, default 600).
    settling_tol : float, optional
        The error band of the settling time (m, default ``1e-3``).

    Returns
    -------
    TrackingResult

    Raises
    ------
    TypeError, ValueError
        On invalid arguments (wrong controller size, non-Hurwitz ``Ac``,
        ``Kp`` not SPD, unknown option).

    Examples
    --------
    A first-order SPR rate controller ``G = 500 / (s + 50) I`` with
    ``Kp = 40 I`` N/m:

    >>> import numpy as np
    >>> from lmispr.simulate import simulate_tracking
    >>> G = (-50.0 * np.eye(2), np.eye(2), 500.0 * np.eye(2))
    >>> r = simulate_tracking(None, G, 40.0, t_final=4.0, n_points=401)
    >>> r.status, r.stable
    ('completed', True)
    >>> bool(r.metrics["max_tip_error"] < 0.05)
    True
    """
    started = time.perf_counter()
    arm, Ac, Bc, Cc, Kpm = coerce_loop(arm, controller, Kp)
    mu = _check_mu(mu)
    t_final = as_real_number(t_final, "t_final", positive=True)
    move_time = as_real_number(move_time, "move_time", positive=True)
    pf = as_real_number(payload_factor, "payload_factor", positive=True)
    _check_choices(feedforward, feedback_jacobian, method, jac)
    rtol = as_real_number(rtol, "rtol", positive=True)
    atol_position = as_real_number(atol_position, "atol_position", positive=True)
    atol_input = as_real_number(atol_input, "atol_input", positive=True)
    divergence_bound = as_real_number(divergence_bound, "divergence_bound", positive=True)
    settling_tol = as_real_number(settling_tol, "settling_tol", positive=True)
    if max_step != math.inf:
        max_step = as_real_number(max_step, "max_step", positive=True)
    if max_seconds != math.inf:
        max_seconds = as_real_number(max_seconds, "max_seconds", positive=True)
    max_steps = int(as_real_number(max_steps, "max_steps", positive=True, integer=True))
    sim_arm = arm if pf == 1.0 else TwoLinkArm(arm.params.with_payload_factor(pf), arm.n_modes_per_link)
    ff_arm = {"nominal": arm, "true": sim_arm, "none": None}[feedforward]
    th_a = as_fixed_vector(theta_a, 2, "theta_a")
    th_b = as_fixed_vector(theta_b, 2, "theta_b")
    cl = TrackingLoop(sim_arm, ff_arm, Ac, Bc, Cc, Kpm, mu, move_time, th_a, th_b,
                      feedback_jacobian == "rigid")
    z0 = _initial_state(cl, th_a, q0, qdot0)
    if n_points is None:
        n_points = int(round(t_final / 2e-3)) + 1
    n_points = int(n_points)
    if n_points < 2:
        raise ValueError(f"n_points must be >= 2, found {n_points}")
    t_grid = np.linspace(0.0, t_final, n_points)
    atol = _scaled_atol(sim_arm, Cc, float(atol_position), float(atol_input))

    kw: dict[str, Any] = dict(rtol=float(rtol), atol=atol, max_step=float(max_step))
    if method in ("Radau", "BDF", "LSODA") and jac == "model":
        kw["jac"] = cl.jac
    budget = dict(max_steps=max_steps, max_seconds=max_seconds, started=started)
    status, message, Z, keep, counts = _integrate(cl, z0, t_grid, move_time, method, kw,
                                                  _divergence_test(cl, divergence_bound), budget)
    return _record(cl, t_grid[:keep], Z[:keep], move_time, t_final, pf, mu, status, message, settling_tol, dict(
        method=method, rtol=float(rtol), atol=atol.tolist(), jac=("model" if "jac" in kw else "fd") if method in ("Radau", "BDF", "LSODA") else "none",
        **counts, seconds=time.perf_counter() - started,
        feedforward=feedforward, feedback_jacobian=feedback_jacobian))


def _check_choices(feedforward: str, feedback_jacobian: str, method: str, jac: str) -> None:
    """The string options of :func:`simulate_tracking`."""
    if feedforward not in ("nominal", "true", "none"):
        raise ValueError(f"feedforward must be 'nominal', 'true' or 'none', found {feedforward!r}")
    if feedback_jacobian not in ("current", "rigid"):
        raise ValueError(f"feedback_jacobian must be 'current' or 'rigid', found {feedback_jacobian!r}")
    if method not in _METHODS:
        raise ValueError(f"method must be one of {_METHODS}, found {method!r}")
    if jac not in ("model", "fd"):
        raise ValueError(f"jac must be 'model' or 'fd', found {jac!r}")


def _initial_state(cl: TrackingLoop, th_a: np.ndarray, q0: Any, qdot0: Any) -> np.ndarray:
    """Rest at ``theta_a`` with ``q_e = 0`` and zero controller state, unless ``q0``/``qdot0`` are given."""
    N = cl.N
    z0 = np.zeros(cl.n)
    z0[:2] = th_a
    if q0 is not None:
        z0[:N] = as_fixed_vector(q0, N, "q0")
    if qdot0 is not None:
        z0[N:2 * N] = as_fixed_vector(qdot0, N, "qdot0")
    return z0


def _divergence_test(cl: TrackingLoop, divergence_bound: float) -> Callable[[float, np.ndarray], str]:
    """``(t, z) -> reason``: why the run counts as diverged at ``z`` ("" while it does not)."""
    sim_arm, N = cl.arm, cl.N
    half_L = 0.5 * np.array([sim_arm.params.L1, sim_arm.params.L2])
    tv1, tv2 = sim_arm.modes1.integrals.tip_value, sim_arm.modes2.integrals.tip_value
    i1, i2 = slice(2, 2 + sim_arm.n_modes_per_link), slice(2 + sim_arm.n_modes_per_link, N)

    def diverged(t: float, z: np.ndarray) -> str:
        if not np.all(np.isfinite(z)):
            return f"non-finite state at t = {t:.6g} s"
        des = cl.desired(t)
        th_d, rho_d = des[0], des[3]
        e = float(np.linalg.norm(cl.kin.tip_and_rates(z[:N], z[N:2 * N])[0] - rho_d))
        if e > divergence_bound:
            return f"tip error {e:.3g} m > divergence_bound = {divergence_bound:g} m at t = {t:.6g} s"
        de = float(np.max(np.abs(z[:2] - th_d)))
        if de > np.pi:
            return f"joint-angle error {de:.3g} rad > pi at t = {t:.6g} s"
        d = np.array([abs(tv1 @ z[i1]), abs(tv2 @ z[i2])])
        if np.any(d > half_L):
            return f"elastic tip deflection {d.max():.3g} m > half the link length at t = {t:.6g} s"
        return ""

    return diverged


def _integrate(cl: TrackingLoop, z0: np.ndarray, t_grid: np.ndarray, move_time: float, method: str,
               kw: dict[str, Any], diverged: Callable[[float, np.ndarray], str], budget: dict[str, Any]
               ) -> tuple[str, str, np.ndarray, int, dict[str, int]]:
    """Step the solver over the move and the hold, filling the grid; stop cleanly on divergence or budget.

    Returns the status, the message, the sampled states, the number of samples to keep and the
    solver counts.
    """
    n_points, t_final = len(t_grid), float(t_grid[-1])
    max_steps, max_seconds, started = budget["max_steps"], budget["max_seconds"], budget["started"]
    Z = np.full((n_points, cl.n), np.nan)
    Z[0] = z0
    Solver = getattr(si, method)
    status, message = "completed", f"reached t_final = {t_final:g} s"
    n_steps = nfev = njev = nlu = 0
    k = 1                       # next grid sample to fill
    t_now, z_now = 0.0, z0
    segments = [(0.0, min(move_time, t_final))]
    if move_time < t_final:
        segments.append((move_time, t_final))
    for (ta, tb) in segments:
        if status != "completed":
            break
        solver = Solver(cl.rhs, ta, z_now, tb, **kw)
        while solver.status == "running":
            msg = solver.step()
            n_steps += 1
            if solver.status == "failed":
                status, message = "failed", f"{method} failed at t = {solver.t:.6g} s: {msg}"
                break
            t_now, z_now = solver.t, solver.y
            j = k
            while j < n_points and t_grid[j] <= t_now + 1e-12 * max(1.0, t_now):
                j += 1
            if j > k:
                dense = solver.dense_output()
                Z[k:j] = dense(t_grid[k:j]).T if j - k > 1 else dense(t_grid[k])[None, :]
                k = j
            why = "" if (n_steps % 8 and np.all(np.isfinite(z_now))) else diverged(t_now, z_now)
            if why:
                status, message = "diverged", why
                break
            if n_steps >= max_steps:
                status, message = "budget", f"step budget max_steps = {max_steps} exhausted at t = {t_now:.6g} s"
                break
            if time.perf_counter() - started > max_seconds:
                status, message = "budget", (f"wall-clock budget max_seconds = {max_seconds:g} s exhausted "
                                             f"at t = {t_now:.6g} s")
                break
        nfev += int(solver.nfev)
        njev += int(solver.njev)
        nlu += int(solver.nlu)
    if status == "completed":
        Z[-1] = z_now
        k = n_points
    # Keep the samples that were reached (and, on a stop, are finite).
    keep = k
    if status != "completed":
        fin = np.all(np.isfinite(Z[:keep]), axis=1)
        keep = int(np.argmin(fin)) if not np.all(fin) else keep
        keep = max(keep, 1)
    return status, message, Z, keep, dict(n_steps=n_steps, nfev=nfev, njev=njev, nlu=nlu)


def _record(cl: TrackingLoop, t: np.ndarray, Z: np.ndarray, move_time: float, t_final: float, pf: float,
            mu: float, status: str, message: str, settling_tol: float, stats: dict) -> TrackingResult:
    K, N = len(t), cl.N
    names = ("rho", "rho_dot", "rho_d", "rho_d_dot", "rho_mu", "rho_mu_dot", "theta_d", "tau_ff", "tau_fb", "tau")
    rec = {k: np.empty((K, 2)) for k in names}
    energy = np.empty(K)
    for i in range(K):
        s = cl.signals(float(t[i]), Z[i])
        for k in names:
            rec[k][i] = s[k]
        energy[i] = cl.arm.energy(s["q"], s["v"])
    arrays = dict(rec)
    arrays.update(tip_error=rec["rho"] - rec["rho_d"], tip_rate_error=rec["rho_dot"] - rec["rho_d_dot"],
                  theta=Z[:, :2].copy(), theta_dot=Z[:, N:N + 2].copy(), q_e=Z[:, 2:N].copy(),
                  q_e_dot=Z[:, N + 2:2 * N].copy(), xc=Z[:, 2 * N:].copy(), energy=energy)
    for a in arrays.values():
        a.setflags(write=False)
    t = t.copy()
    t.setflags(write=False)
    return TrackingResult(t=t, move_time=move_time, t_final=t_final, payload_factor=pf, mu=mu, status=status,
                          message=message, settling_tol=float(settling_tol), stats=stats, **arrays)


