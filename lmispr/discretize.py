"""Discretisation of controllers, with the discrete-time SPR verdict of every result.

A digital controller runs ``x_{k+1} = A_d x_k + B_d y_k``, ``u_k = C_d x_k +
D_d y_k`` at a sample period ``dt``. Which maps keep the continuous design's
strict positive realness (:func:`lmispr.certify_spr` in discrete time: ``A_d``
Schur stable and ``G_d(e^{j theta}) + G_d^H > 0`` on the whole unit circle)?

``"tustin"`` (bilinear, optionally prewarped at ``prewarp_frequency``)
    ``s = (2/dt') (z - 1)/(z + 1)`` maps the unit circle onto the imaginary
    axis, so it keeps positive realness exactly; but it maps ``z = -1`` to
    ``s = infinity``, so a strictly proper SPR controller becomes
    ``G_d(-1) = G(infinity) = 0``: PR, *not* SPR (refuted at ``theta = pi``).
``"tustin-feedthrough"``
    Tustin plus the smallest feedthrough ``delta I`` for which
    :func:`~lmispr.certify_spr` issues a verified certificate, tried on the
    ladder ``delta = g 10^-k`` (``k = 9, 8, ..., 1``; ``g`` the largest
    gain of ``G_d`` on a grid of the circle), by the exact (Riccati) route
    without the LMI fallback unless ``certify`` says otherwise. Because
    the Tustin image is PR, ``G_d + delta I`` has ``G_d + G_d^H >= 2 delta
    I`` everywhere. Rungs below ``-min lambda_min(G_d + G_d^H) / 2`` on the
    grid are skipped (they cannot be SPR): a controller that is not PR
    gets the smallest rung above its deficit, and usually stays refuted.
``"gbt"`` (``alpha`` in ``(1/2, 1]``) and ``"backward-euler"`` (``alpha = 1``)
    The generalized bilinear map ``s = (z - 1) / (dt (alpha z + 1 - alpha))``
    maps the unit circle onto the circle through ``s = 0`` and
    ``s = 2 / (dt (2 alpha - 1))``, which lies in the closed right
    half-plane and touches the imaginary axis only at ``s = 0`` (``z = 1``).
    *Theorem*: for ``alpha > 1/2`` the map sends every continuous SPR ``G``
    to a discrete SPR ``G_d``. Proof: a pole ``lambda = sigma + j w``
    (``sigma < 0``) goes to ``z = (1 + (1 - alpha) lambda dt) / (1 - alpha
    lambda dt)``, and ``|1 - alpha lambda dt|^2 - |1 + (1 - alpha) lambda
    dt|^2 = -2 sigma dt + (2 alpha - 1) |lambda|^2 dt^2 > 0``, so ``|z| < 1``.
    For every unit vector ``v``, ``v' (G(s) + G(s)^H) v = 2 Re v^H G(s) v`` is
    harmonic in the open right half-plane, continuous and nonnegative on its
    closure, and positive on the imaginary axis (SPR); by the strong minimum
    principle it is positive at every finite point of the closed right
    half-plane. The image circle is compact and avoids infinity, so the
    minimum of ``lambda_min(G + G^H)`` over it is positive.
    ``G_d(-1) = G(2 / (dt (2 alpha - 1)))`` is the controller at a
    positive *real* frequency: for a strictly proper ``G = C B / s + ...``
    it is about ``C B dt (2 alpha - 1) / 2 > 0``. The price is accuracy:
    ``s(e^{j w dt}) = j w + (alpha - 1/2) w^2 dt + O(dt^2)``, a first-order
    error that Tustin (``alpha = 1/2``) does not have.
``"zoh"``
    The zero-order-hold equivalent: exact for piecewise-constant inputs, but
    it does not preserve positive realness (a strictly proper ``G`` stays
    strictly proper, ``D_d = 0``, and a strictly proper discrete system is
    never SPR -- or PR, unless it is zero; the mean of ``G_d`` over the
    circle is ``D_d``).
``"spr"``
    The recommended SPR-preserving map, :data:`SPR_METHOD` =
    ``"backward-euler"``: SPR by the theorem above for every SPR design
    (no search, no tuning), and on the study's designs it keeps the
    sampled loop stable to longer periods than Tustin plus feedthrough on
    every design (README, "Sampled data"); Tustin plus feedthrough keeps
    Tustin's ``J2`` and is the better choice for ``J2`` on some two-link
    designs, so both are reported there.

Every method returns a :class:`Discretization` holding the discrete controller,
its ``certify_spr`` certificate and the settings.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import control
import numpy as np

from .certify import Certificate, certify_spr
from .systems import StateSpaceData, as_real_number, as_sample_period, as_statespace_data

__all__ = ["METHODS", "SPR_METHOD", "Discretization", "discretize"]

#: The methods of :func:`discretize`.
METHODS = ("tustin", "tustin-feedthrough", "gbt", "backward-euler", "zoh", "spr")

#: The map that :func:`discretize` uses for ``method="spr"``.
SPR_METHOD = "backward-euler"

#: The feedthrough ladder of ``"tustin-feedthrough"``: ``delta = g * 10**-k``.
_LADDER = tuple(10.0 ** -k for k in range(9, 0, -1))


@dataclass(frozen=True, eq=False)
class Discretization:
    """A discretised controller and its discrete-time SPR verdict.

    Attributes
    ----------
    system : StateSpaceData
        ``(A_d, B_d, C_d, D_d)`` with ``dt`` set (``system.to_statespace()``
        gives a python-control object).
    method : str
        The method that produced it (``"spr"`` is resolved to
        :data:`SPR_METHOD`).
    dt : float
        The sample period (s).
    certificate : Certificate or None
        ``certify_spr(system)`` (discrete time); ``certificate.verify()``
        re-checks it. None only with ``certify=False``.
    feedthrough : float
        The ``delta`` added by ``"tustin-feedthrough"`` (0 otherwise).
    alpha : float or None
        The generalized-bilinear parameter (0.5 for Tustin, None for ZOH).
    prewarp_frequency : float or None
        The Tustin prewarp frequency (rad/s), if any.
    details : dict
        The feedthrough ladder tried, the gain ``g``, the continuous
        verdict, the seconds.
    """

    system: StateSpaceData
    method: str
    dt: float
    certificate: Certificate | None
    feedthrough: float = 0.0
    alpha: float | None = None
    prewarp_frequency: float | None = None
    details: Mapping[str, Any] = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        """The discrete SPR verdict (``"certified"``, ``"refuted"``, ``"inconclusive"``, or ``"not-checked"``)."""
        return "not-checked" if self.certificate is None else self.certificate.verdict.value

    @property
    def is_spr(self) -> bool:
        """True only when the discrete controller is certified SPR."""
        return self.certificate is not None and self.certificate.is_spr

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A_d, B_d, C_d, D_d)``."""
        s = self.system
        return s.A, s.B, s.C, s.D

    def __repr__(self) -> str:
        return (f"Discretization(method={self.method!r}, dt={self.dt:g}, n={self.system.nstates}, "
                f"verdict={self.verdict!r}, feedthrough={self.feedthrough:.3g})")


def _continuous(G: Any) -> StateSpaceData:
    if all(hasattr(G, k) for k in ("Ac", "Bc", "Cc")):
        Dc = getattr(G, "Dc", None)
        Bc, Cc = np.asarray(G.Bc, dtype=float), np.asarray(G.Cc, dtype=float)
        G = (G.Ac, Bc, Cc, np.zeros((Cc.shape[0], Bc.shape[1])) if Dc is None else Dc)
    return as_statespace_data(G, "G", square=True)


def _sample(c: StateSpaceData, dt: float, method: str, alpha: float | None, w0: float | None) -> StateSpaceData:
    sysc = control.ss(c.A, c.B, c.C, c.D)
    if method == "tustin":
        sd = control.sample_system(sysc, dt, method="bilinear", prewarp_frequency=w0)
    elif method == "gbt":
        sd = control.sample_system(sysc, dt, method="gbt", alpha=alpha)
    elif method == "backward-euler":
        sd = control.sample_system(sysc, dt, method="backward_diff")
    else:
        sd = control.sample_system(sysc, dt, method="zoh")
    mats = [np.asarray(M, dtype=float).reshape(shape) for M, shape in (
        (sd.A, c.A.shape), (sd.B, c.B.shape), (sd.C, c.C.shape), (sd.D, c.D.shape))]
    return StateSpaceData(*mats, dt)


def _circle_gain(d: StateSpaceData, n_grid: int = 64) -> tuple[float, float]:
    """The largest ``||G_d||`` and the smallest ``lambda_min(G_d + G_d^H)`` on a grid of ``[0, pi]``."""
    th = np.linspace(0.0, math.pi, n_grid)
    G = d.freqresp(th / (1.0 if d.dt is True else float(d.dt)))
    lam = np.linalg.eigvalsh(G + np.conj(np.swapaxes(G, 1, 2)))[:, 0]
    return float(np.max(np.linalg.norm(G, ord=2, axis=(1, 2)))), float(np.min(lam))


def _with_feedthrough(d: StateSpaceData, delta: float) -> StateSpaceData:
    return StateSpaceData(d.A, d.B, d.C, d.D + delta * np.eye(d.ninputs), d.dt)


def discretize(G: Any, dt: float, method: str = "spr", *, alpha: float | None = None,
               prewarp_frequency: float | None = None, feedthrough: float | None = None,
               certify: Mapping[str, Any] | bool | None = None) -> Discretization:
    """Discretise a continuous controller and certify the result in discrete time.

    Parameters
    ----------
    G : control.StateSpace, control.TransferFunction, tuple or DesignResult
        The continuous-time controller (an object with ``Ac, Bc, Cc`` such as
        a :class:`~lmispr.DesignResult` is taken as ``(Ac, Bc, Cc, 0)``).
    dt : float
        The sample period (s, > 0).
    method : str
        One of :data:`METHODS` (see the module docstring); default ``"spr"``,
        the SPR-preserving :data:`SPR_METHOD`.
    alpha : float, optional
        ``"gbt"`` only: the parameter in ``(1/2, 1]`` (default 1: backward
        Euler). Values at or below 1/2 do not preserve strictness.
    prewarp_frequency : float, optional
        ``"tustin"`` and ``"tustin-feedthrough"``: match the continuous
        response exactly at this frequency (rad/s, below the Nyquist
        frequency ``pi / dt``).
    feedthrough : float, optional
        ``"tustin-feedthrough"`` only: use this ``delta`` instead of searching
        the ladder (it is still certified unless ``certify=False``).
    certify : dict or False, optional
        Keywords for :func:`lmispr.certify_spr` (tolerances, ``method``), or
        False to skip the certification (``certificate`` is then None; a
        ``"tustin-feedthrough"`` without ``feedthrough`` uses the first rung
        of the ladder, ``1e-9 g``). For parameter scans only.

    Returns
    -------
    Discretization

    Raises
    ------
    ValueError, TypeError
        On a bad ``dt``, ``method``, ``alpha`` or ``prewarp_frequency``, or a
        discrete-time ``G``.

    Examples
    --------
    >>> import control
    >>> from lmispr import discretize
    >>> G = control.tf([1.0], [1.0, 1.0])                 # 1/(s + 1): SPR, strictly proper
    >>> discretize(G, 0.01, "tustin").verdict             # G_d(-1) = 0: PR, not SPR
    'refuted'
    >>> d = discretize(G, 0.01, "tustin-feedthrough")      # Tustin plus the smallest certified feedthrough
    >>> d.verdict, d.certificate.verify(), bool(0 < d.feedthrough < 1e-6)
    ('certified', True, True)
    >>> d = discretize(G, 0.01)                            # "spr": backward Euler, SPR by the theorem
    >>> d.method, d.verdict, d.certificate.verify()
    ('backward-euler', 'certified', True)
    >>> discretize(G, 0.01, "zoh").certificate.reason      # D_d = 0
    'strictly_proper'
    """
    t0 = time.perf_counter()
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, found {method!r}")
    dt = float(as_sample_period(dt, "dt")) if dt is not True else None
    if dt is None:
        raise ValueError("dt must be a positive number of seconds, found True")
    name = SPR_METHOD if method == "spr" else method
    c = _continuous(G)
    w0 = None
    if prewarp_frequency is not None:
        if name not in ("tustin", "tustin-feedthrough"):
            raise ValueError(f"prewarp_frequency applies to Tustin only, found method {name!r}")
        w0 = as_real_number(prewarp_frequency, "prewarp_frequency", positive=True)
        if not w0 < math.pi / dt:
            raise ValueError(f"prewarp_frequency must be below the Nyquist frequency pi/dt = {math.pi / dt:.6g} "
                             f"rad/s, found {w0:g}")
    if name == "gbt":
        a = 1.0 if alpha is None else as_real_number(alpha, "alpha")
        if not 0.5 < a <= 1.0:
            raise ValueError(f"alpha must be in (1/2, 1] (the SPR-preserving range), found {a:g}")
    elif alpha is not None:
        raise ValueError(f"alpha applies to method 'gbt' only, found method {name!r}")
    else:
        a = {"tustin": 0.5, "tustin-feedthrough": 0.5, "backward-euler": 1.0}.get(name)
    if feedthrough is not None:
        if name != "tustin-feedthrough":
            raise ValueError(f"feedthrough applies to 'tustin-feedthrough' only, found method {name!r}")
        feedthrough = as_real_number(feedthrough, "feedthrough", positive=True)
    kw = dict(certify) if isinstance(certify, Mapping) else {}
    base = "tustin" if name == "tustin-feedthrough" else name
    d = _sample(c, dt, base, a, w0)
    details: dict[str, Any] = {}
    delta = 0.0
    cert = None
    if name == "tustin-feedthrough" and (feedthrough is not None or certify is False):
        g = max(_circle_gain(d)[0], float(np.finfo(float).tiny))
        delta = float(feedthrough) if feedthrough is not None else _LADDER[0] * g
        d = _with_feedthrough(d, delta)
        details.update(gain=g, ladder=[])
        if certify is not False:
            cert = certify_spr((d.A, d.B, d.C, d.D), dt=dt, **kw)
    elif name == "tustin-feedthrough":
        g, lam = _circle_gain(d)
        g = max(g, float(np.finfo(float).tiny))
        details.update(gain=g, grid_min_lambda=lam, ladder=[])
        kw.setdefault("method", "hamiltonian")
        rungs = [f for f in _LADDER if 2.0 * f * g > -lam] or [_LADDER[-1]]
        for f in rungs:
            cand = _with_feedthrough(d, f * g)
            cert = certify_spr((cand.A, cand.B, cand.C, cand.D), dt=dt, **kw)
            details["ladder"].append({"delta": f * g, "verdict": cert.verdict.value})
            if cert.is_spr and cert.verify():
                d, delta = cand, f * g
                break
        else:
            d, delta = cand, rungs[-1] * g
    elif certify is not False:
        cert = certify_spr((d.A, d.B, d.C, d.D), dt=dt, **kw)
    details["seconds"] = time.perf_counter() - t0
    return Discretization(system=d, method=name, dt=dt, certificate=cert, feedthrough=float(delta), alpha=a,
                          prewarp_frequency=w0, details=details)
