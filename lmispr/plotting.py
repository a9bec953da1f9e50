"""Plots: Bode, singular-value and Hermitian-part plots, responses, robustness curves, J2 against H-infinity.

matplotlib is imported inside the functions, so importing this module is cheap.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Iterable, Mapping, Sequence

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

__all__ = [
    "VERDICT_COLORS",
    "frequency_grid",
    "frequency_response",
    "plot_bode",
    "plot_hermitian_part",
    "plot_initial_response",
    "plot_j2_hinf",
    "plot_ranking_bars",
    "plot_tip_mass_robustness",
    "plot_tradeoff",
]

#: Bar colours of :func:`plot_ranking_bars`, by certification verdict.
VERDICT_COLORS = {"certified": "#2a9d3f", "refuted": "#d1495b", "inconclusive": "#edae49",
                  "not-checked": "#8d99ae", "error": "#222222"}


def plot_hermitian_part(sys: Any, ax: Any = None, w: Any = None, *, sigma_max: bool = False,
                        sigma_ax: Any = None, label: str | None = None, mark_min: bool = True,
                        points_per_decade: int = 40, **plot_kwargs: Any) -> Any:
    """Plot ``lambda_min(G(jw) + G(jw)^H)`` against ``w`` (the paper's Fig. 9, bottom).

    An SPR system stays strictly above zero at every frequency (the curve
    decays towards zero at high frequency when ``D = 0``). The frequencies
    come from :func:`lmispr.certify.frequency_sweep` (an adaptive grid with
    the minima refined) unless ``w`` is given. ``w = 0`` is not drawn on the
    logarithmic axis; its value is shown in the title when ``mark_min`` is
    set.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction or tuple
        The system (square).
    ax : matplotlib.axes.Axes, optional
        Axes for the Hermitian part (created if omitted).
    w : array_like, optional
        Frequencies in rad per unit time.
    sigma_max : bool
        Also plot the largest singular value of ``G(jw)`` (Fig. 9, top), on
        ``sigma_ax`` or, when ``ax`` is omitted, on a new upper subplot.
    sigma_ax : matplotlib.axes.Axes, optional
        Axes for the singular value.
    label : str, optional
        Line label.
    mark_min : bool
        Mark the minimum of ``lambda_min / (2 sigma_max)`` and the zero line.
    points_per_decade : int
        Grid density when ``w`` is omitted.
    **plot_kwargs
        Passed to ``Axes.semilogx``.

    Returns
    -------
    matplotlib.axes.Axes or tuple of Axes
        ``ax``, or ``(sigma_ax, ax)`` when ``sigma_max`` is set.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from lmispr.plotting import plot_hermitian_part
    >>> ax = plot_hermitian_part(([[-1.0]], [[1.0]], [[1.0]]))
    >>> ax.get_ylabel()
    'lambda_min(G + G^H)'
    """
    import matplotlib.pyplot as plt

    from .certify import frequency_sweep

    sw = frequency_sweep(sys, w, points_per_decade=points_per_decade, refine=w is None)
    pos = sw.omega > 0
    if sigma_max and ax is None and sigma_ax is None:
        fig, (sigma_ax, ax) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.6))
    elif ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.semilogx(sw.omega[pos], sw.lambda_min[pos], label=label, **plot_kwargs)
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("lambda_min(G + G^H)")
    ax.grid(True, which="both", alpha=0.3)
    if mark_min:
        ax.axhline(0.0, color="k", lw=0.8)
        if sw.omega_star > 0:
            ax.plot([sw.omega_star], [sw.lambda_star], "o", ms=4, color="C3")
        ax.set_title(f"min rho = {sw.rho_star:.3g} at w = {sw.omega_star:.4g}; "
                     f"lambda_min(w=0) = {sw.lambda_min[0]:.4g}", fontsize=9)
    if sigma_max:
        if sigma_ax is None:
            sigma_ax = ax.twinx()
        sigma_ax.loglog(sw.omega[pos], sw.sigma_max[pos], label=label, **plot_kwargs)
        sigma_ax.set_ylabel("sigma_max(G)")
        sigma_ax.grid(True, which="both", alpha=0.3)
        return sigma_ax, ax
    return ax


# --------------------------------------------------------------------------- frequency responses
def _controller(c: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from .systems import as_controller

    return as_controller(c)


def frequency_response(controller: Any, w: np.ndarray) -> np.ndarray:
    """Frequency response ``G(jw) = Cc (jw I - Ac)^-1 Bc`` of a strictly proper controller.

    Parameters
    ----------
    controller : control.StateSpace, control.TransferFunction or tuple
        The controller ``(Ac, Bc, Cc)`` (anything
        :func:`lmispr.systems.as_controller` accepts).
    w : array_like
        Frequencies in rad/s.

    Returns
    -------
    numpy.ndarray
        Complex array of shape ``(len(w), m, p)``.

    Examples
    --------
    >>> import numpy as np
    >>> from lmispr.plotting import frequency_response
    >>> G = frequency_response(([[-2.0]], [[1.0]], [[4.0]]), np.array([0.0, 2.0]))
    >>> np.round(G[:, 0, 0], 6).tolist()
    [(2+0j), (1-1j)]
    """
    from .systems import as_statespace_data

    Ac, Bc, Cc = _controller(controller)
    ss = as_statespace_data((Ac, Bc, Cc, np.zeros((Cc.shape[0], Bc.shape[1]))))
    return ss.freqresp(np.asarray(w, dtype=float))


def frequency_grid(controllers: Iterable[Any], n: int = 500, decades_beyond: float = 1.5) -> np.ndarray:
    """A logarithmic frequency grid (rad/s) covering the poles of all ``controllers``.

    The grid runs from ``decades_beyond`` decades below the slowest pole to
    as many above the fastest, within ``[1e-3, 1e8]``; it is ``[1e-2, 1e4]``
    if there are no nonzero poles.

    Parameters
    ----------
    controllers : iterable
        Controllers ``(Ac, Bc, Cc)`` (anything
        :func:`lmispr.systems.as_controller` accepts).
    n : int
        Number of points.
    decades_beyond : float
        Margin in decades on either side of the pole magnitudes.

    Returns
    -------
    numpy.ndarray
        ``n`` logarithmically spaced frequencies.

    Examples
    --------
    >>> from lmispr.plotting import frequency_grid
    >>> w = frequency_grid([([[-10.0]], [[1.0]], [[1.0]])], n=5, decades_beyond=1.0)
    >>> float(w[0]), float(w[-1])
    (1.0, 100.0)
    """
    mags = []
    for c in controllers:
        Ac, _, _ = _controller(c)
        if Ac.size:
            lam = np.abs(np.linalg.eigvals(Ac))
            mags.extend(lam[lam > 0].tolist())
    if not mags:
        lo, hi = -2.0, 4.0
    else:
        lo = math.floor(math.log10(min(mags)) - decades_beyond)
        hi = math.ceil(math.log10(max(mags)) + decades_beyond)
        lo, hi = max(lo, -3.0), min(hi, 8.0)
        if hi <= lo:
            hi = lo + 1.0
    return np.logspace(lo, hi, int(n))


# --------------------------------------------------------------------------- plotting primitives
def plot_bode(ax_mag: "Axes", ax_phase: "Axes", controller: Any, w: np.ndarray, label: str | None = None,
              **style: Any) -> None:
    """Bode diagram of a SISO controller: ``|g|`` in dB and the phase in degrees.

    Parameters
    ----------
    ax_mag, ax_phase : matplotlib.axes.Axes
        Axes for the magnitude and the (unwrapped) phase.
    controller : control.StateSpace, control.TransferFunction or tuple
        A SISO controller ``(Ac, Bc, Cc)``.
    w : array_like
        Frequencies in rad/s.
    label : str, optional
        Line label.
    **style
        Passed to ``Axes.semilogx``.

    Raises
    ------
    ValueError
        If the controller is not SISO.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import numpy as np
    >>> from matplotlib.figure import Figure
    >>> from lmispr.plotting import plot_bode
    >>> fig = Figure(); a, b = fig.subplots(2, 1)
    >>> plot_bode(a, b, ([[-2.0]], [[1.0]], [[4.0]]), np.logspace(-1, 2, 50), label="4/(s+2)")
    >>> a.get_ylabel(), b.get_ylabel()
    ('magnitude (dB)', 'phase (deg)')
    """
    g = frequency_response(controller, w)
    if g.shape[1:] != (1, 1):
        raise ValueError(f"plot_bode needs a SISO controller, found {g.shape[1]} x {g.shape[2]}")
    g = g[:, 0, 0]
    with np.errstate(divide="ignore"):
        ax_mag.semilogx(w, 20 * np.log10(np.abs(g)), label=label, **style)
    ax_phase.semilogx(w, np.degrees(np.unwrap(np.angle(g))), label=label, **style)
    ax_mag.set_ylabel("magnitude (dB)")
    ax_phase.set_ylabel("phase (deg)")
    ax_phase.set_xlabel("frequency (rad/s)")
    for ax in (ax_mag, ax_phase):
        ax.grid(True, which="both", alpha=0.3)


def plot_initial_response(ax_pos: "Axes", ax_vel: "Axes", response: Any, label: str | None = None,
                          clip: float | None = None, **style: Any) -> None:
    """True tip position and velocity of a :class:`lmispr.simulate.InitialResponse`.

    Parameters
    ----------
    ax_pos, ax_vel : matplotlib.axes.Axes
        Axes for the tip position and the tip velocity.
    response : lmispr.simulate.InitialResponse
        Any object with arrays ``t``, ``rho`` and ``rho_dot``.
    label : str, optional
        Line label.
    clip : float, optional
        Limit of the plotted magnitude: the curves stop at the first sample
        where ``|rho| > clip`` or ``|rho_dot| > 10 clip`` (an unstable
        response is cut off there instead of dwarfing the others).
    **style
        Passed to ``Axes.plot``.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from matplotlib.figure import Figure
    >>> from lmispr.plotting import plot_initial_response
    >>> t = np.linspace(0.0, 5.0, 51)
    >>> r = SimpleNamespace(t=t, rho=np.exp(t), rho_dot=np.exp(t))
    >>> fig = Figure(); a, b = fig.subplots(2, 1)
    >>> plot_initial_response(a, b, r, label="unstable", clip=10.0)
    >>> float(a.get_lines()[0].get_xdata()[-1])       # cut off before exp(t) > 10
    2.3
    """
    t, p, v = response.t, np.asarray(response.rho, float), np.asarray(response.rho_dot, float)
    if clip is not None:
        bad = (np.abs(p) > clip) | (np.abs(v) > clip * 10)
        if np.any(bad):
            k = int(np.argmax(bad))
            t, p, v = t[:k], p[:k], v[:k]
    ax_pos.plot(t, p, label=label, **style)
    ax_vel.plot(t, v, label=label, **style)
    ax_pos.set_ylabel("tip position (m)")
    ax_vel.set_ylabel("tip velocity (m/s)")
    ax_vel.set_xlabel("time (s)")
    for ax in (ax_pos, ax_vel):
        ax.grid(True, alpha=0.3)


def plot_tip_mass_robustness(ax_J2: "Axes", ax_band: "Axes", sweeps: Mapping[str, Mapping[str, Any]],
                             colors: Mapping[str, Any] | None = None) -> None:
    """J2 against the tip-mass factor (top) and the stable interval of each controller (bottom).

    Parameters
    ----------
    ax_J2, ax_band : matplotlib.axes.Axes
        Axes for ``J2(f)`` (log-log) and for the stable intervals (one row
        per controller; unstable grid points are marked ``x``).
    sweeps : mapping
        Label -> a tip-mass sweep dict with ``f`` (the grid) and ``J2`` (J2
        there, ``inf``/``None`` where unstable), and optionally ``stable``
        (booleans), ``stable_tip_mass_min``/``stable_tip_mass_max`` and the
        flags ``min_at_grid_end``/``max_at_grid_end`` (the format of the
        study harness's tip-mass sweep).
    colors : mapping, optional
        Label -> a matplotlib colour.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> from matplotlib.figure import Figure
    >>> from lmispr.plotting import plot_tip_mass_robustness
    >>> s = {"f": [0.5, 1.0, 2.0], "J2": [1.0, 1.2, float("inf")], "stable": [True, True, False],
    ...      "stable_tip_mass_min": 0.5, "stable_tip_mass_max": 1.0,
    ...      "min_at_grid_end": True, "max_at_grid_end": False}
    >>> fig = Figure(); a, b = fig.subplots(2, 1, sharex=True)
    >>> plot_tip_mass_robustness(a, b, {"rate": s}, {"rate": "C0"})
    >>> [t.get_text() for t in b.get_yticklabels()]
    ['rate']
    """
    colors = dict(colors or {})
    labels = list(sweeps)
    for i, lab in enumerate(labels):
        s = sweeps[lab]
        f = np.asarray(s["f"], float)
        J = np.array([np.nan if (j is None or not math.isfinite(j)) else j for j in s["J2"]], float)
        c = colors.get(lab)
        ax_J2.loglog(f, J, "o-", ms=3, label=lab, color=c)
        lo, hi = s.get("stable_tip_mass_min"), s.get("stable_tip_mass_max")
        if lo is not None and hi is not None and math.isfinite(lo) and math.isfinite(hi):
            ax_band.plot([lo, hi], [i, i], lw=6, solid_capstyle="butt", color=c)
            for end, flag in ((lo, s.get("min_at_grid_end")), (hi, s.get("max_at_grid_end"))):
                ax_band.plot([end], [i], marker=">" if end == hi and flag else "<" if flag else "|",
                             color="k", ms=8)
        unstable = f[~np.asarray(s.get("stable", np.isfinite(J)), bool)]
        ax_band.plot(unstable, np.full(unstable.shape, i), "x", color="#d1495b", ms=5)
    ax_J2.axvline(1.0, color="k", lw=0.8, ls=":")
    ax_J2.axvline(1.5, color="k", lw=0.8, ls="--")
    ax_J2.set_ylabel("J2")
    ax_J2.grid(True, which="both", alpha=0.3)
    ax_band.set_xscale("log")
    ax_band.set_yticks(range(len(labels)))
    ax_band.set_yticklabels(labels, fontsize=8)
    ax_band.set_ylim(-0.7, len(labels) - 0.3)
    ax_band.axvline(1.0, color="k", lw=0.8, ls=":")
    ax_band.set_xlabel("tip-mass factor f")
    ax_band.grid(True, which="both", axis="x", alpha=0.3)


def plot_ranking_bars(ax: "Axes", methods: Sequence[str], ratios: Sequence[float], verdicts: Sequence[str],
                      title: str | None = None) -> None:
    """Horizontal bars of the SPR price ``100 (J2 / J2(h2-optimal) - 1)`` in percent, coloured by verdict.

    Bars start at the H2 optimum (0 %), so that designs within a fraction of
    a percent of each other stay distinguishable; each bar is labelled with
    its ratio. An unstable design (``inf``) is drawn hatched at the right
    edge, a failed one (NaN or ``None``) as an empty labelled slot. Colours
    are :data:`VERDICT_COLORS`.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    methods : sequence of str
        Bar labels, drawn top to bottom.
    ratios : sequence of float
        ``J2 / J2(h2-optimal)`` of each method.
    verdicts : sequence of str
        The certification verdict of each method (a key of
        :data:`VERDICT_COLORS`; others are drawn grey).
    title : str, optional
        Axes title.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> from matplotlib.figure import Figure
    >>> from lmispr.plotting import plot_ranking_bars
    >>> ax = Figure().subplots()
    >>> plot_ranking_bars(ax, ["h2-optimal", "spr", "bad"], [1.0, 1.003, float("inf")],
    ...                   ["not-checked", "certified", "refuted"], title="beam1")
    >>> ax.get_xlabel(), len(ax.patches), round(float(ax.patches[1].get_width()), 6)
    ('J2 above the H2 optimum (%)', 3, 0.3)
    """
    r = np.array([np.nan if v is None else float(v) for v in ratios], float)
    pct = 100.0 * (r - 1.0)
    finite = pct[np.isfinite(pct)]
    right = max(float(np.max(finite)), 1e-3) * 1.15 if finite.size else 10.0
    left = min(0.0, float(np.min(finite)) * 1.15) if finite.size else 0.0
    y = np.arange(len(methods))[::-1]
    for yi, ri, pi, v in zip(y, r, pct, verdicts):
        color = VERDICT_COLORS.get(v, "#8d99ae")
        if np.isfinite(pi):
            ax.barh(yi, pi, color=color)
            ax.text(max(pi, 0.0), yi, f" {ri:.5g}", va="center", fontsize=7)
        elif np.isinf(pi):
            ax.barh(yi, right, color="white", edgecolor=color, hatch="//")
            ax.text(right, yi, " unstable", va="center", fontsize=7)
        else:
            ax.text(0.02 * right, yi, "error" if v == "error" else "no reference", va="center", fontsize=7)
    ax.set_yticks(y)
    ax.set_yticklabels(methods, fontsize=8)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlim(left, right * 1.25)
    ax.set_xlabel("J2 above the H2 optimum (%)")
    if title:
        ax.set_title(title, fontsize=10)


def plot_j2_hinf(ax: "Axes", points: Mapping[str, tuple[float, float]], *, j2_opt: float | None = None,
                 gamma_opt: float | None = None, title: str | None = None) -> None:
    """``J2`` against ``||T_zw||_inf`` of a set of designs, with the two optima as the axes' lower bounds.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    points : mapping
        Label -> ``(Hinf, J2)``; non-finite points are left out.
    j2_opt, gamma_opt : float, optional
        The unconstrained H2 and H-infinity optima, drawn as a horizontal and
        a vertical line: no design lies below or to the left of them.
    title : str, optional

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> from matplotlib.figure import Figure
    >>> ax = Figure().subplots()
    >>> plot_j2_hinf(ax, {"a": (3.2, 2.1), "b": (4.0, 2.0)}, j2_opt=1.98, gamma_opt=3.1)
    >>> ax.get_xlabel(), len(ax.lines)
    ('closed-loop ||T||_inf', 4)
    """
    for k, (h, j) in points.items():
        if math.isfinite(h) and math.isfinite(j):
            ax.plot([h], [j], "o", ms=5, label=k)
    _optima(ax, j2_opt, gamma_opt, "closed-loop ||T||_inf", title)


def _optima(ax: "Axes", j2_opt: float | None, gamma_opt: float | None, xlabel: str, title: str | None) -> None:
    """The H2 optimum and ``gamma_opt`` as a horizontal and a vertical line, the labels and the grid."""
    if gamma_opt is not None and math.isfinite(gamma_opt):
        ax.axvline(gamma_opt, color="k", ls=":", lw=0.9, label="gamma_opt (H-infinity optimum)")
    if j2_opt is not None and math.isfinite(j2_opt):
        ax.axhline(j2_opt, color="k", ls="--", lw=0.9, label="H2 optimum")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("J2")
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title, fontsize=10)


def plot_tradeoff(ax: "Axes", gamma: Sequence[float], J2: Sequence[float], Hinf: Sequence[float], *,
                  j2_opt: float | None = None, gamma_opt: float | None = None, title: str | None = None) -> None:
    """The mixed H2/H-infinity trade-off: ``J2`` against the bound ``gamma`` and the achieved norm.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> from matplotlib.figure import Figure
    >>> ax = Figure().subplots()
    >>> plot_tradeoff(ax, [3.1, 3.5], [2.9, 2.1], [3.1, 3.49], j2_opt=1.98, gamma_opt=3.1)
    >>> len(ax.lines)
    4
    """
    ax.plot(Hinf, J2, "o-", label="SPR mixed designs (at their achieved ||T||_inf)")
    ax.plot(gamma, J2, "x", color="C1", label="the bound gamma")
    _optima(ax, j2_opt, gamma_opt, "||T||_inf", title)
    ax.legend(fontsize=7)
