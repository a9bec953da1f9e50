"""Sampled-data loops: the continuous plant, a zero-order hold and a digital controller at period ``h``.

The loop of the study's conventions (README, "Conventions") run by a computer:
at ``t_k = k h`` the computer reads the position ``Cp x(t_k)`` and the sampled
measurement ``y_k``, and holds the command

.. math::

    u(t) = u_k = -K_p C_p x(t_k) - (C_d \\xi_k + D_d y_k), \\qquad
    \\xi_{k+1} = A_d \\xi_k + B_d y_k, \\qquad t_k \\le t < t_{k+1},

so the proportional prewrap is digital too, and ``J2`` penalises the held total
command through ``z = C_1 x + D_{12} u``.

**The measurement** (a documented convention). The continuous noise ``D_21 w``
is white, so its instantaneous samples have infinite variance; the sampler is
taken as an ideal sampler of the state part plus an integrate-and-dump
(anti-alias) average of the noise over the last period:

.. math::

    y_k = C_2 x(t_k) + v_k, \\qquad v_k = \\frac1h \\int_{t_{k-1}}^{t_k} D_{21} w(t)\\,dt,
    \\qquad E[v_k v_k^T] = D_{21} D_{21}^T / h .

With the plant's assumption ``D_21 B_1' = 0`` the noise ``v_k`` is independent
of the process noise and of ``x(t_k)`` (it acts on the plant only through later
commands), so the sampled loop is driven by two independent white sequences.

**Exact discretisation.** Over one period, with ``Phi = e^{A h}``,
``Gamma = int_0^h e^{A s} ds B_2`` and
``W = int_0^h e^{A s} B_1 B_1^T e^{A^T s} ds`` (Van Loan's block exponentials,
:func:`scipy.linalg.expm`), the state at the samples obeys
``x_{k+1} = Phi x_k + Gamma u_k + w_k`` with ``E[w_k w_k^T] = W``, and the
closed loop ``eta_k = (x_k, xi_k)`` is ``eta_{k+1} = F eta_k + G_v v_k +
(w_k, 0)``. It is stable when ``F`` is Schur stable (the spectral radius is
reported), and its stationary covariance ``X`` solves the discrete Lyapunov
equation ``X = F X F' + G_v V G_v' + diag(W, 0)``.

**Intersample behaviour: the J2.** ``J2`` is the root of the average power of
``z`` over one period in the (cyclo)stationary state,

.. math::

    J_2^2 = \\frac1h\\, E \\int_{t_k}^{t_k + h} \\|z(t)\\|^2 dt
          = \\frac1h \\left[\\operatorname{tr}(Z\\, \\Sigma_q)
            + \\operatorname{tr}\\Big(C_1 \\int_0^h W(\\tau) d\\tau\\, C_1^T\\Big)\\right],

with ``q_k = (x_k, u_k)``, ``Sigma_q`` its covariance, ``Z = int_0^h e^{M' t}
[C_1, D_12]' [C_1, D_12] e^{M t} dt``, ``M = [[A, B_2], [0, 0]]`` (the hold),
and ``W(tau)`` the covariance of the process noise accumulated over
``[t_k, t_k + tau]``. This is the sampled-data H2 norm of a periodic system,
averaged over the sampling period (Chen and Francis, *Optimal Sampled-Data
Control Systems*, 1995, ch. 12), for the sampler above. As ``h -> 0`` with
Tustin's controller it tends to the continuous ``J2``
(:func:`lmispr.h2_norm`); the tests check that, and check ``J2`` against a
brute-force fine-grid simulation of the impulse responses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np
import scipy.linalg as sla

from ..bracket import geometric_boundary
from ..discretize import SPR_METHOD, discretize
from ..h2 import h2_norm
from ..plant import GeneralizedPlant, as_kp
from ..systems import StateSpaceData, as_real_number, as_statespace_data

__all__ = ["SampledH2", "SamplePeriodLimits", "gramian_integrals", "sampled_h2", "sample_period_limits"]

#: A sampled loop counts as stable when its spectral radius is below ``1 - SCHUR_RTOL``.
SCHUR_RTOL = 1e-10


@dataclass(frozen=True)
class SampledH2:
    """The sampled-data loop at one period.

    Attributes
    ----------
    J2 : float
        The sampled-data ``J2`` (module docstring); ``inf`` when unstable.
    stable : bool
        Whether the lifted closed loop ``F`` is Schur stable.
    spectral_radius : float
        ``max |lambda(F)|``.
    dt : float
        The sample period (s).
    F : numpy.ndarray
        The closed loop at the samples, state ``(x_k, xi_k)``.
    """

    J2: float
    stable: bool
    spectral_radius: float
    dt: float
    F: np.ndarray


def _expm_blocks(M: np.ndarray, h: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    E = sla.expm(M * h)
    return E[:n, :n], E[:n, n:]


def gramian_integrals(A: Any, Q: Any, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``W(h) = int_0^h e^{A s} Q e^{A' s} ds`` and ``S(h) = int_0^h W(tau) d tau``, by Van Loan.

    ``int_0^h F(s) ds`` for ``F(s) = e^{A s} Q e^{A' s}`` is ``E12 E11'`` of
    ``expm([[A, Q], [0, -A']] h)``; applied to ``A_hat = [[A, I], [0, A]]``
    (``e^{A_hat s} = [[e^{As}, s e^{As}], [0, e^{As}]]``) and ``Q_hat =
    diag(0, Q)`` it also gives ``int_0^h s F(s) ds``, and
    ``S(h) = h W(h) - int_0^h s F(s) ds``. No Lyapunov equation is solved,
    so ``A`` may be singular or unstable (rigid-body modes).

    Examples
    --------
    >>> W, S = gramian_integrals([[0.0]], [[2.0]], 0.5)       # W = 2 h, S = h^2
    >>> float(W[0, 0]), float(S[0, 0])
    (1.0, 0.25)
    """
    A = np.asarray(A, dtype=float)
    Q = np.asarray(Q, dtype=float)
    n = A.shape[0]
    Ah = np.block([[A, np.eye(n)], [np.zeros((n, n)), A]])
    Qh = np.block([[np.zeros((n, n)), np.zeros((n, n))], [np.zeros((n, n)), Q]])
    M = np.block([[Ah, Qh], [np.zeros((2 * n, 2 * n)), -Ah.T]])
    E11, E12 = _expm_blocks(M, h, 2 * n)
    I2 = E12 @ E11.T
    I2 = 0.5 * (I2 + I2.T)
    W = I2[n:, n:]
    sF = I2[:n, n:]
    S = h * W - 0.5 * (sF + sF.T)
    return 0.5 * (W + W.T), 0.5 * (S + S.T)


def _output_integral(A: np.ndarray, B2: np.ndarray, C1: np.ndarray, D12: np.ndarray, h: float) -> np.ndarray:
    """``int_0^h e^{M' t} [C1, D12]' [C1, D12] e^{M t} dt`` with ``M = [[A, B2], [0, 0]]`` (Van Loan)."""
    n, m = B2.shape
    N = n + m
    M = np.zeros((N, N))
    M[:n, :n], M[:n, n:] = A, B2
    Ch = np.hstack([C1, D12])
    big = np.block([[-M.T, Ch.T @ Ch], [np.zeros((N, N)), M]])
    E = sla.expm(big * h)
    Z = E[N:, N:].T @ E[:N, N:]
    return 0.5 * (Z + Z.T)


def _discrete_controller(controller: Any, dt: float | None) -> tuple[StateSpaceData, float]:
    sysd = getattr(controller, "system", controller)
    if isinstance(sysd, StateSpaceData) and sysd.is_discrete:
        d = sysd
    else:
        d = as_statespace_data(sysd, "controller", dt=dt, allow_discrete=True)
    if not d.is_discrete or d.dt is True:
        raise ValueError("controller must be a discrete-time system with a numeric sample period (a Discretization, "
                         f"or matrices with dt=), found dt = {d.dt}")
    h = float(d.dt)
    if dt is not None and abs(float(dt) - h) > 1e-12 * h:
        raise ValueError(f"dt = {dt} was given, but the controller has dt = {h}")
    return d, h


def sampled_h2(plant: GeneralizedPlant, controller: Any, Kp: Any = None, *, dt: float | None = None) -> SampledH2:
    """The sampled-data loop with a zero-order hold: stability and ``J2`` (module docstring).

    Parameters
    ----------
    plant : GeneralizedPlant
        The continuous plant; its ``D21 B1'`` must be zero.
    controller : Discretization, StateSpaceData or tuple
        The discrete controller ``(A_d, B_d, C_d, D_d)`` with its period
        (``lmispr.discretize(...)``, or matrices with ``dt=``), closed as
        ``u_k = -(C_d xi_k + D_d y_k)``.
    Kp : float or array_like, optional
        The proportional gain on ``Cp x(t_k)``, applied by the same computer.
    dt : float, optional
        The sample period of a controller given as matrices.

    Returns
    -------
    SampledH2

    Examples
    --------
    >>> import lmispr
    >>> from lmispr.simulate.sampled import sampled_h2
    >>> plant = lmispr.plants.single_link()
    >>> g = ([[-67.5816]], [[1.0]], [[147.0903]])
    >>> fine = sampled_h2(plant, lmispr.discretize(g, 1e-5, "tustin"), 2.1565)     # J2_sd - J2 = O(dt)
    >>> fine.stable, bool(abs(fine.J2 / lmispr.h2_norm(plant, g, 2.1565) - 1) < 1e-3)
    (True, True)
    """
    if not isinstance(plant, GeneralizedPlant):
        raise TypeError(f"plant must be a lmispr.GeneralizedPlant, found {type(plant).__name__}")
    d, h = _discrete_controller(controller, dt)
    if d.ninputs != plant.p or d.noutputs != plant.m:
        raise ValueError(f"controller must have {plant.p} inputs (measurements) and {plant.m} outputs (controls), "
                         f"found {d.ninputs} and {d.noutputs}")
    cross = plant.D21 @ plant.B1.T
    if np.linalg.norm(cross) > 1e-9 * max(np.linalg.norm(plant.D21) * np.linalg.norm(plant.B1), 1e-300):
        raise ValueError("the sampled-data J2 assumes independent measurement noise, D21 B1' = 0; found "
                         f"||D21 B1'|| = {np.linalg.norm(cross):.3g}")
    A, B1, B2, C1, D12, C2, D21 = (plant.A, plant.B1, plant.B2, plant.C1, plant.D12, plant.C2, plant.D21)
    n, m = B2.shape
    Ad, Bd, Cd, Dd = d.A, d.B, d.C, d.D
    nc = Ad.shape[0]
    if Kp is None:
        KCp = np.zeros((m, n))
    else:
        if plant.Cp is None:
            raise ValueError(f"Kp was given but plant {plant.name!r} has no position output Cp")
        KCp = as_kp(Kp, m) @ plant.Cp
    # x_{k+1} = Phi x_k + Gam u_k + w_k
    Mh = np.zeros((n + m, n + m))
    Mh[:n, :n], Mh[:n, n:] = A, B2
    E = sla.expm(Mh * h)
    Phi, Gam = E[:n, :n], E[:n, n:]
    Kx, Kxi, Kv = -KCp - Dd @ C2, -Cd, -Dd
    F = np.block([[Phi + Gam @ Kx, Gam @ Kxi], [Bd @ C2, Ad]])
    Gv = np.vstack([Gam @ Kv, Bd])
    rad = float(np.max(np.abs(np.linalg.eigvals(F)))) if F.size else 0.0
    if not rad < 1.0 - SCHUR_RTOL:
        return SampledH2(float("inf"), False, rad, h, F)
    W, S = gramian_integrals(A, B1 @ B1.T, h)
    V = D21 @ D21.T / h
    Q = Gv @ V @ Gv.T
    Q[:n, :n] += W
    X = sla.solve_discrete_lyapunov(F, 0.5 * (Q + Q.T))
    X = 0.5 * (X + X.T)
    Qt = np.block([[np.eye(n), np.zeros((n, nc))], [Kx, Kxi]])
    Rt = np.vstack([np.zeros((n, Kv.shape[1])), Kv])
    Sq = Qt @ X @ Qt.T + Rt @ V @ Rt.T
    Z = _output_integral(A, B2, C1, D12, h)
    J2sq = (float(np.trace(Z @ Sq)) + float(np.trace(C1 @ S @ C1.T))) / h
    if not (J2sq >= 0 and math.isfinite(J2sq)):
        return SampledH2(float("nan"), True, rad, h, F)
    return SampledH2(math.sqrt(J2sq), True, rad, h, F)


@dataclass(frozen=True)
class SamplePeriodLimits:
    """The largest sample periods of a design (see :func:`sample_period_limits`).

    Attributes
    ----------
    dt_max_stable : float
        The largest period, verified stable, below the first unstable one
        (s); ``inf``-like grid end when stable up to ``dt_hi``.
    dt_max_5pct : float
        The largest period, below the first one that violates it, with
        ``J2_sd <= 1.05 J2_continuous``.
    J2_continuous : float
        :func:`lmispr.h2_norm` of the continuous loop.
    stable_at_grid_end, pct_at_grid_end : bool
        True when the criterion held up to ``dt_hi`` (the true limit lies beyond).
    method : str
        The discretisation.
    evaluations : int
        The sampled loops evaluated.
    J2_at : dict
        ``dt -> J2_sd`` at the requested periods (``report_periods``).
    """

    dt_max_stable: float
    dt_max_5pct: float
    J2_continuous: float
    stable_at_grid_end: bool
    pct_at_grid_end: bool
    method: str
    evaluations: int
    J2_at: Mapping[float, float]


def _first_failure(ok: Callable[[float], bool], grid: np.ndarray, rtol: float) -> tuple[float, bool]:
    """The last ``dt`` verified ``ok`` below the first grid point that fails, refined by bisection."""
    return geometric_boundary(ok, grid, rtol=rtol)


def sample_period_limits(plant: GeneralizedPlant, controller: Any, Kp: Any = None, *, method: str = "spr",
                         dt_lo: float = 1e-5, dt_hi: float = 1.0, points_per_octave: int = 2,
                         rtol: float = 0.01, J2_tol: float = 0.05,
                         report_periods: tuple[float, ...] = (1e-3, 2e-3, 5e-3)) -> SamplePeriodLimits:
    """``dt_max_stable`` and ``dt_max_5pct`` of a continuous design under a discretisation.

    The periods ``dt_lo * 2^(k / points_per_octave)`` up to ``dt_hi`` are scanned
    upwards; at the first that fails a criterion, the boundary is bisected
    (geometrically) between it and the last that passed until their ratio is
    below ``1 + rtol``; the reported value is the last one verified. So the
    value is the end of the interval of good periods that starts at
    ``dt_lo``: a band of failures narrower than the grid spacing below it is
    not seen.

    Parameters
    ----------
    plant : GeneralizedPlant
    controller : tuple or DesignResult
        The continuous controller ``(Ac, Bc, Cc)``.
    Kp : float or array_like, optional
    method : str
        The :func:`lmispr.discretize` method (default ``"spr"``), used with
        ``certify=False``: the verdict is not needed for the scan
        (``"tustin-feedthrough"`` then uses Tustin plus ``1e-9 g``, the
        first rung of its ladder).
    dt_lo, dt_hi : float
        The scan range (s).
    points_per_octave : int
    rtol : float
        Relative width of the final bracket.
    J2_tol : float
        ``dt_max_5pct`` uses ``J2_sd <= (1 + J2_tol) J2_continuous``.
    report_periods : tuple of float
        Periods at which ``J2_sd`` is also returned.

    Returns
    -------
    SamplePeriodLimits

    Examples
    --------
    >>> import lmispr
    >>> from lmispr.simulate.sampled import sample_period_limits
    >>> lim = sample_period_limits(lmispr.plants.single_link(), ([[-67.5816]], [[1.0]], [[147.0903]]), 2.1565)
    >>> bool(lim.dt_max_5pct < lim.dt_max_stable), lim.method
    (True, 'backward-euler')
    """
    dt_lo = as_real_number(dt_lo, "dt_lo", positive=True)
    dt_hi = as_real_number(dt_hi, "dt_hi", positive=True)
    if not dt_hi > dt_lo:
        raise ValueError(f"dt_hi must exceed dt_lo, found {dt_hi:g} <= {dt_lo:g}")
    J2c = h2_norm(plant, controller, Kp)
    cache: dict[float, SampledH2] = {}
    name = SPR_METHOD if method == "spr" else method

    def at(h: float) -> SampledH2:
        h = float(h)
        if h not in cache:
            dz = discretize(controller, h, name, certify=False)
            cache[h] = sampled_h2(plant, dz, Kp)
        return cache[h]

    k = int(math.floor(points_per_octave * math.log2(dt_hi / dt_lo)))
    grid = dt_lo * 2.0 ** (np.arange(k + 1) / points_per_octave)
    st, st_end = _first_failure(lambda h: at(h).stable, grid, rtol)
    pct, pct_end = _first_failure(lambda h: at(h).stable and at(h).J2 <= (1.0 + J2_tol) * J2c, grid, rtol)
    J2_at = {float(p): at(p).J2 for p in report_periods}
    return SamplePeriodLimits(st, pct, float(J2c), st_end, pct_end, name, len(cache), J2_at)
