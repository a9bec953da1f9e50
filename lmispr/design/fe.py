"""Design on a modal model of a sparse structure, verification on the full model.

:func:`design_second_order` runs any design method (a function ``plant ->
DesignResult``, e.g. :func:`lmispr.design.convex_ritz.design_convex_ritz_scp`)
on the generalized plant of the lowest ``n_modes`` modes
(:func:`lmispr.plants.structure_plant.from_second_order`), then on the
**full** model:

1. the loop certificate (:func:`lmispr.certify.loop.certify_loop`:
   plant PR by its energy certificate, controller SPR by its certificate,
   the position loop ``Kp`` included);
2. the closed-loop ``J2`` by :func:`full_model_h2`.

:func:`full_model_h2` integrates ``J2^2 = (1/pi) int_0^inf ||T_zw(j w)||_F^2
dw`` with adaptive Gauss-Kronrod quadrature (``scipy.integrate.quad``): in
``w`` on ``[0, w_b]`` (``w_b`` twice the highest of the lowest ``n_break``
modal frequencies) with break points at those frequencies, their midpoints
and the controller's poles; in ``log w`` decade by decade on ``[w_b,
w_top]`` (``w_top = 100 max(sqrt(lambda_max(K, M)), lambda_max(D, M))``,
beyond every mode and beyond the damping scale: the overdamped stiff modes
of Rayleigh damping make a plateau up to ``lambda_max(D, M)``); and the
tail ``||T(w_top)||^2 w_top`` (``||T||^2 ~ c / w^2`` beyond all modes; 10 %
of it is added to the error). Each
integrand value needs one sparse complex LU of ``K - w^2 M + j w D`` and
``m`` solves; ``T_zw`` follows from the loop equations (module
:mod:`lmispr.plants.structure_plant` for ``z`` and ``w``)::

    F = f w_f + u,   u = -(I + L)^-1 [L f, noise Kc] w,   L = Kc Gy + Kp Gq
    z = [position Gq F; rate Gv F; control u]

with ``Gq = B' H``, ``Gv = j w B' H``, ``Gy = (Cq + j w Cv) H``, ``H = Z^-1
B`` and ``Kc = Cc (j w I - Ac)^-1 Bc``. The stated error is the quadrature's
own error estimate (Gauss-Kronrod, ``abserr``), mapped to ``J2`` as
``abserr / (2 pi J2)`` (an estimate, not an enclosure); it is checked
against the dense Lyapunov value at 10^3 DOF in the tests and the benchmark.

The default route (``method="auto"``) is low-rank ADI on both Gramians with
the same sparse solves (:mod:`lmispr.design.lradi`), within a wall-time
budget; the quadrature is the fallback when ADI does not converge in it, and
is selectable with ``method="quadrature"``. ADI was faster at 10^3 DOF and on
the 10^4-DOF beam; the quadrature on the six-actuator 10^4-DOF truss
(``docs/guide/fe-scale.md``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np
import scipy.integrate as sint

from ..plants.second_order import SecondOrderModel
from ..sparse_factor import budgeted_splu, pencil_plan
from ..plants.structure_plant import StructureWeights, from_second_order

__all__ = ["FullModelH2", "SecondOrderDesign", "closed_loop_response", "dense_reference_h2", "design_second_order",
           "full_model_h2", "split_h2", "static_correction_rule", "BANDED_MAX", "STATIC_AUTO_FRACTION"]

#: The sparse solves use a banded LU (LAPACK ``gbsv``) after a reverse Cuthill-McKee ordering when the
#: half-bandwidth is at most this; else a sparse LU (SuperLU).
BANDED_MAX = 64


@dataclass(frozen=True)
class FullModelH2:
    """``J2`` of the full closed loop with its stated error (:func:`full_model_h2`).

    Attributes
    ----------
    J2 : float
    error : float
        The stated error: an estimate, not an enclosure, for both methods (quadrature: the Gauss-Kronrod
        estimate plus 10 % of the tail; ADI: the residual-factor corrections plus the primal-dual spread
        plus a rounding allowance, see :mod:`lmispr.design.lradi`); ``inf`` when ADI did not converge.
    evaluations : int
        Sparse factorizations: integrand evaluations (quadrature) or shifts (ADI; a complex pair counts 2
        and needs one).
    seconds : float
    message : str
    method : str
        ``"quadrature"`` or ``"adi"``.
    lower : float or None
        ADI only: a lower bound of ``J2`` in exact arithmetic (both Gramian iterates are below the
        Gramians).
    sequence : tuple of (int, float)
        ``((k, J_k),)`` for :func:`split_h2` (``"split"``): the modal part of the split.
    """

    J2: float
    error: float
    evaluations: int
    seconds: float
    message: str = ""
    method: str = "quadrature"
    lower: float | None = None
    sequence: tuple = ()


def _controller_response(Ac: np.ndarray, Bc: np.ndarray, Cc: np.ndarray, w: float) -> np.ndarray:
    n = Ac.shape[0]
    return Cc @ np.linalg.solve(1j * w * np.eye(n) - Ac, Bc)


def _banded_setup(c: dict) -> None:
    """The reverse Cuthill-McKee ordering, the half-bandwidth and the band positions of ``K, M, D``."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    S = (abs(c["K"]) + abs(c["M"]) + abs(c["D"])).tocsr()
    S = (S + S.T).tocsr()
    perm = np.asarray(reverse_cuthill_mckee(S, symmetric_mode=True))
    Sp = S[perm][:, perm].tocoo()
    r, q = Sp.row, Sp.col
    u = int(np.max(np.abs(r - q))) if r.size else 0
    c["banded"] = u <= BANDED_MAX
    if not c["banded"]:
        return
    vals = {}
    for nm in ("K", "M", "D"):
        X = c[nm].tocsr()[perm][:, perm].tocsr()
        vals[nm] = np.asarray(X[r, q]).ravel()
    c.update(perm=perm, u=u, rows=u + r - q, cols=q, Kv=vals["K"], Mv=vals["M"], Dv=vals["D"],
             Bp=c["B"][perm].astype(complex))


def _solve(c: dict, w: float) -> np.ndarray:
    """``Z(w)^-1 B`` (banded LU after RCM when the band is narrow, else SuperLU)."""
    if "banded" not in c:
        _banded_setup(c)
    if c["banded"]:
        import scipy.linalg as sla

        u = c["u"]
        N = c["Bp"].shape[0]
        ab = np.zeros((2 * u + 1, N), dtype=complex)
        ab[c["rows"], c["cols"]] = c["Kv"] - (w * w) * c["Mv"] + (1j * w) * c["Dv"]
        Xp = sla.solve_banded((u, u), ab, c["Bp"], check_finite=False)
        X = np.empty_like(Xp)
        X[c["perm"]] = Xp
        return X
    Z = (c["K"] - (w * w) * c["M"] + (1j * w) * c["D"]).tocsc()
    if "plan" not in c:         # k23a: one ordering and fill count for all w; FactorMemoryError over the budget
        c["plan"] = pencil_plan(c["K"], c["M"], c["D"])
    return budgeted_splu(Z, "K - w^2 M + j w D", plan=c["plan"]).solve(c["B"].astype(complex))


def closed_loop_response(model: SecondOrderModel, controller: Any, w: float, *, Kp: Any = None,
                         weights: StructureWeights | None = None, _cache: dict | None = None) -> np.ndarray:
    """``T_zw(j w)`` of the full closed loop (see the module docstring), by one sparse LU.

    Examples
    --------
    >>> import numpy as np, lmispr
    >>> from lmispr.plants import fe_beam
    >>> from lmispr.plants.structure_plant import from_second_order
    >>> m = fe_beam(10); G = ([[-5.0]], [[1.0]], [[5.0]])
    >>> T = closed_loop_response(m, G, 2.0)
    >>> cl = lmispr.closed_loop(from_second_order(m), G)
    >>> Td = cl.Czw @ np.linalg.solve(2j * np.eye(cl.Azw.shape[0]) - cl.Azw, cl.Bzw)
    >>> bool(np.allclose(T, Td))
    True
    """
    wts = StructureWeights() if weights is None else weights
    Ac, Bc, Cc = (np.atleast_2d(np.asarray(x, dtype=float)) for x in controller)
    c = _cache if _cache is not None else {}
    if "K" not in c:
        c.update(K=model.sparse("K"), M=model.sparse("M"), D=model.sparse("D"), B=model.dense("B"),
                 Bs=model.sparse("B"), Cq=model.sparse("Cq"), Cv=model.sparse("Cv"))
    m = model.n_inputs
    H = _solve(c, w)
    Gq = c["Bs"].T @ H
    Gv = (1j * w) * Gq
    Gy = c["Cq"] @ H + (1j * w) * (c["Cv"] @ H) + model.Dff
    Kc = _controller_response(Ac, Bc, Cc, w)
    L = Kc @ Gy
    if Kp is not None:
        kp = np.asarray(Kp, dtype=float) * (np.eye(m) if np.ndim(Kp) == 0 else 1.0)
        L = L + kp @ Gq
    rhs = np.hstack([wts.force * L, wts.noise * Kc])
    U = -np.linalg.solve(np.eye(m) + L, rhs)
    F = np.hstack([wts.force * np.eye(m), np.zeros((m, m))]) + U
    return np.vstack([wts.position * (Gq @ F), wts.rate * (Gv @ F), wts.control * U])


def full_model_h2(model: SecondOrderModel, controller: Any, *, Kp: Any = None,
                  weights: StructureWeights | None = None, method: str = "auto", n_break: int = 20,
                  epsrel: float = 1e-5, limit: int = 4000, adi_options: Mapping[str, Any] | None = None,
                  adi_seconds: float = 120.0, split_options: Mapping[str, Any] | None = None) -> FullModelH2:
    """``J2`` of the full closed loop with a stated error, by low-rank ADI or by frequency quadrature.

    The loop must be stable (certify it first: :func:`certify_loop`).

    Parameters
    ----------
    model : SecondOrderModel
    controller : (Ac, Bc, Cc)
    Kp : float or array, optional
        The collocated position loop.
    weights : StructureWeights, optional
    method : {"auto", "adi", "quadrature"}
        ``"adi"``: :func:`lmispr.design.lradi.lradi_h2` (both Gramians by low-rank ADI with sparse
        solves; stated error from the residual factors, an estimate, and the value is a lower bound in
        exact arithmetic). ``"quadrature"``: adaptive Gauss-Kronrod over frequency (module docstring;
        stated error from the quadrature's estimate). ``"auto"`` (default): ADI, and the quadrature
        when ADI does not converge within its ``max_shifts`` or ``adi_seconds``, or refuses for memory
        (measured in ``benchmarks/fe_scale.py``; see ``docs/guide/fe-scale.md``). ``"split"``:
        :func:`split_h2` (the lowest modes with the static correction exactly, the remainder by a coarse
        quadrature to an absolute tolerance; options in ``split_options``).
    n_break, epsrel, limit :
        Quadrature options.
    adi_options : dict, optional
        Keyword arguments of :func:`lmispr.design.lradi.lradi_h2` (``etol``, ``rtol``, ``max_shifts``, ...).
    adi_seconds : float
        ``"auto"`` only: the wall-time budget of ADI before the quadrature takes over (default 120 s; the
        10^4-DOF truss with six actuators did not finish ADI in 600 s, the quadrature took 161 s).

    Examples
    --------
    >>> import lmispr
    >>> from lmispr.plants import fe_beam
    >>> from lmispr.plants.structure_plant import from_second_order
    >>> m = fe_beam(20); G = ([[-5.0]], [[1.0]], [[5.0]])
    >>> d = dense_reference_h2(m, G)                  # dense Lyapunov in scaled modal coordinates
    >>> r = full_model_h2(m, G, method="quadrature")
    >>> bool(abs(r.J2 - d) <= 1e-5 * d), bool(abs(r.J2 - d) <= r.error), bool(r.error < 1e-4 * d)
    (True, True, True)
    >>> a = full_model_h2(m, G, method="adi")
    >>> a.method, bool(abs(a.J2 - d) <= a.error), bool(a.error < 1e-6 * d)
    ('adi', True, True)
    """
    if method not in ("auto", "adi", "quadrature", "split"):
        raise ValueError(f"method must be 'auto', 'adi', 'quadrature' or 'split', found {method!r}")
    if method == "split":
        return split_h2(model, controller, Kp=Kp, weights=weights, **dict(split_options or {}))
    if method in ("auto", "adi"):
        from .lradi import lradi_h2

        opts = dict(adi_options or {})
        if method == "auto":
            opts.setdefault("max_seconds", adi_seconds)
        try:
            r = lradi_h2(model, controller, Kp=Kp, weights=weights, **opts)
        except MemoryError as exc:               # the low-rank factors would not fit: the quadrature needs O(N)
            if method == "adi":
                raise
            q = _quadrature_h2(model, controller, Kp=Kp, weights=weights, n_break=n_break, epsrel=epsrel,
                               limit=limit)
            return FullModelH2(q.J2, q.error, q.evaluations, q.seconds, f"adi refused ({exc}); then {q.message}",
                               method="quadrature")
        msg = (f"adi: {r.shifts} shifts, ranks {r.rank_X}/{r.rank_Y}, residuals {r.residual_X:.1e}/"
               f"{r.residual_Y:.1e}" + ("" if r.converged else ", NOT converged (max_shifts or time)"))
        if r.converged or method == "adi":
            err = r.error if r.converged else math.inf
            return FullModelH2(r.J2, err, r.shifts, r.seconds, msg, method="adi", lower=r.lower)
        q = _quadrature_h2(model, controller, Kp=Kp, weights=weights, n_break=n_break, epsrel=epsrel, limit=limit)
        return FullModelH2(q.J2, q.error, q.evaluations, q.seconds + r.seconds, f"{msg}; then {q.message}",
                           method="quadrature")
    return _quadrature_h2(model, controller, Kp=Kp, weights=weights, n_break=n_break, epsrel=epsrel, limit=limit)


def split_h2(model: SecondOrderModel, controller: Any, *, Kp: Any = None, weights: StructureWeights | None = None,
             k: int = 32, rtol: float = 1e-3, n_extra: int = 2, epsrel: float = 1e-3, limit: int = 50,
             static_correction: bool = True) -> FullModelH2:
    """``J2`` of the full loop by the modal split: the low modes exactly, the remainder by a coarse quadrature.

    ``J2^2 = J_k^2 + (1/pi) int_0^inf (||T(j w)||^2 - ||T_k(j w)||^2) dw``,
    where ``T_k`` and ``J_k`` are the loop on the ``k``-mode model with the
    static correction of the rest
    (:func:`lmispr.plants.structure_plant.static_augmented_model`; ``J_k`` by
    a dense Lyapunov equation in scaled modal coordinates, exact to
    rounding) and ``T`` is the full loop (one sparse LU per frequency, as in
    :func:`full_model_h2`'s quadrature). The difference is small where the
    modal model is accurate (the resonant band) and is the whole response
    beyond it (the stiff modes and the Rayleigh plateau), so it is
    integrated to the **absolute** tolerance ``rtol J_k^2`` (split over the
    intervals) instead of to a relative tolerance of the peaks: far fewer
    sparse solves. The stated error is the quadrature's estimate of the
    remainder plus 10 % of the tail beyond ``w_top``, mapped to ``J2``: an
    estimate, not an enclosure (Gauss-Kronrod error estimates are not
    bounds).

    Parameters
    ----------
    model, controller, Kp, weights :
        As :func:`full_model_h2`.
    k : int
        Modes of the split (default 32).
    rtol : float
        The remainder's absolute tolerance relative to ``J_k^2`` (default 1e-3, i.e. about 5e-4 in ``J2``).
    n_extra : int
        Break points at the ``n_extra`` modes above ``w_k`` (and their midpoints); ``[0, w_k]`` is one
        adaptive interval, where the difference is small, and the stiff band beyond ``2 w_{k + n_extra}``
        is one adaptive interval in ``log w``.
    epsrel, limit :
        Quadrature options (``limit``: subintervals per interval, default 50; on the 10^4-DOF beam, whose
        sparse solves carry rounding noise of ``cond(K) u ~ 1``, the quadrature subdivided that noise for more
        than 10 minutes with 2000).
    static_correction : bool
        Append the static correction (default True; off with a ``Kp``: rigid modes).

    Examples
    --------
    >>> from lmispr.plants import fe_beam
    >>> m = fe_beam(150); G = ([[-5.0]], [[1.0]], [[5.0]])
    >>> d = dense_reference_h2(m, G)
    >>> r = split_h2(m, G, k=16)
    >>> r.method, bool(abs(r.J2 - d) <= r.error), bool(r.error < 1e-3 * d)
    ('split', True, True)
    """
    from ..h2 import closed_loop
    from ..plants.structure_plant import modal_model, static_augmented_model

    t0 = time.perf_counter()
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k < model.n_dof - model.n_inputs:
        raise ValueError(f"k must be an integer in 1..{model.n_dof - model.n_inputs - 1}, found {k!r}")
    if not rtol > 0:
        raise ValueError(f"rtol must be > 0, found {rtol!r}")
    kk = int(min(k + max(int(n_extra), 1), model.n_dof - 1))
    mm = modal_model(model, kk, static_correction=False)
    lam = mm.frequencies ** 2
    if static_correction and Kp is None and lam[0] > 0:
        red = static_augmented_model(model, int(k), modal=mm).model
    else:
        Phi = mm.Phi[:, :k]
        Dm = Phi.T @ (model.sparse("D") @ Phi)
        red = SecondOrderModel(np.eye(k), 0.5 * (Dm + Dm.T), np.diag(lam[:k]), Phi.T @ model.dense("B"),
                               Cq=None if model.Cq is None else model.sparse("Cq") @ Phi,
                               Cv=model.sparse("Cv") @ Phi, Dff=model.Dff, sym_rtol=1e-8, check_definite=False)
    Jk = _scaled_modal_h2(red, controller, Kp, weights)
    if not math.isfinite(Jk):
        raise ArithmeticError("split_h2: the loop on the modal model is unstable: certify the loop first")
    cl = closed_loop(from_second_order(red, weights), controller, Kp)
    A, Bz, Cz = cl.Azw, cl.Bzw, cl.Czw
    I = np.eye(A.shape[0])

    def small(w: float) -> float:
        return float(np.sum(np.abs(Cz @ np.linalg.solve(1j * w * I - A, Bz)) ** 2))

    q = _quadrature_h2(model, controller, Kp=Kp, weights=weights, n_break=kk, epsrel=epsrel, limit=limit,
                       subtract=small, base=math.pi * Jk * Jk, atol=rtol * math.pi * Jk * Jk,
                       modes=mm.frequencies, method="split", low_edge=float(mm.frequencies[k - 1]), log_pieces=1)
    return FullModelH2(q.J2, q.error, q.evaluations, time.perf_counter() - t0,
                       f"split: {red.n_dof}-DOF modal model J_k = {Jk:.8g}; remainder {q.message}",
                       method="split", sequence=((int(k), float(Jk)),))


def _quadrature_h2(model: SecondOrderModel, controller: Any, *, Kp: Any, weights: StructureWeights | None,
                   n_break: int, epsrel: float, limit: int, subtract: Callable[[float], float] | None = None,
                   base: float = 0.0, atol: float = 0.0, modes: np.ndarray | None = None,
                   method: str = "quadrature", low_edge: float = 0.0, log_pieces: int | None = None
                   ) -> FullModelH2:
    """The quadrature; with ``subtract``, of ``||T(j w)||^2 - subtract(w)`` to the absolute tolerance ``atol``
    (split over the intervals), plus ``base`` (the integral of ``subtract``); ``modes``: the lowest modal
    frequencies when already known; ``low_edge``: ``[0, low_edge]`` is one interval (no break points below
    it); ``log_pieces``: the stiff band in that many pieces (default one per decade)."""
    from ..certify.structure.witness import lowest_modes

    t0 = time.perf_counter()
    Ac, Bc, Cc = (np.atleast_2d(np.asarray(x, dtype=float)) for x in controller)
    if modes is None:
        k = int(min(n_break, model.n_dof - 1)) if model.n_dof > 1 else 1
        lam, _ = lowest_modes(model, k)
        wm = np.sqrt(np.maximum(lam, 0.0))
    else:
        wm = np.asarray(modes, dtype=float)[:n_break]
    wc = np.abs(np.linalg.eigvals(Ac)) if Ac.size else np.zeros(0)
    pos = wm[wm > 0]
    ws = float(pos[0]) if pos.size else 1.0
    from ..certify.structure.witness import _lam_max

    w_b = 2.0 * float(wm[-1]) if wm.size and wm[-1] > 0 else 10.0 * ws
    # beyond every mode AND beyond the damping scale lambda_max(D, M) (where -w^2 M overtakes j w D)
    w_top = 100.0 * max(math.sqrt(max(_lam_max(model), w_b * w_b)), _lam_max(model, "D"))
    brk = np.concatenate([wm, wc, 0.5 * (wm[1:] + wm[:-1]) if wm.size > 1 else np.zeros(0)])
    brk = np.unique(brk[np.isfinite(brk) & (brk > low_edge) & (brk < w_b)])
    if low_edge > 0:
        brk = np.concatenate([[low_edge], brk])
    cache: dict = {}
    count = [0]

    def T2(w: float) -> float:
        count[0] += 1
        T = closed_loop_response(model, (Ac, Bc, Cc), w, Kp=Kp, weights=weights, _cache=cache)
        return float(np.sum(np.abs(T) ** 2)) - (subtract(w) if subtract is not None else 0.0)

    val, err = 0.0, 0.0
    msg = "ok"

    def integrate(g, a: float, b: float, epsabs: float = 0.0) -> None:
        nonlocal val, err, msg
        if b - a <= 1e-14 * max(abs(b), 1.0):
            return
        v, e, *rest = sint.quad(g, a, b, epsabs=epsabs, epsrel=epsrel, limit=limit, full_output=1)
        if len(rest) >= 2 and rest[1]:
            msg = f"quad: {rest[1][:80]}"
        val += v
        err += e

    edges = np.concatenate([[0.0], brk, [w_b]])
    lb, lt = math.log(w_b), math.log(w_top)                     # the stiff band, in log w
    nd = max(int(math.ceil((lt - lb) / math.log(10.0))), 1) if log_pieces is None else int(log_pieces)
    ea = atol / (len(edges) - 1 + nd)
    for a, b in zip(edges[:-1], edges[1:]):                     # the resonant band, in w
        integrate(T2, float(a), float(b), ea)
    # each decade to an absolute tolerance of epsrel * (the resonant band's value) / nd as well: the decades
    # of the Rayleigh plateau contribute little, and a relative tolerance of their own value made quad
    # subdivide rounding noise (10^4 DOF did not finish in 900 s)
    eabs = max(epsrel * val / nd, ea)
    for i in range(nd):
        integrate(lambda t: T2(math.exp(t)) * math.exp(t), lb + (lt - lb) * i / nd, lb + (lt - lb) * (i + 1) / nd,
                  eabs)
    tail = max(T2(w_top), 0.0) * w_top                          # ||T||^2 ~ c / w^2 beyond all modes
    val += tail + base
    err += 0.1 * tail
    J2sq = val / math.pi
    J2 = math.sqrt(max(J2sq, 0.0))
    error = (err / math.pi) / (2 * J2) if J2 > 0 else math.inf
    return FullModelH2(J2, error, count[0], time.perf_counter() - t0, msg, method=method)


@dataclass(frozen=True, eq=False)
class SecondOrderDesign:
    """A controller designed on a modal model and verified on the full second-order model.

    Attributes
    ----------
    result : DesignResult
        The method's result on the design model (its certificate is the
        controller's SPR certificate).
    loop : LoopCertificate
        The closed loop on the full model (passivity theorem).
    J2_full : FullModelH2 or None
        The full-model ``J2`` (None when the loop is not certified stable).
    J2_design : float
        ``J2`` on the design model.
    design_plant : GeneralizedPlant
    n_modes : int
    seconds : dict
        ``reduction``, ``design``, ``loop``, ``J2``, ``total``.
    """

    result: Any
    loop: Any
    J2_full: FullModelH2 | None
    J2_design: float
    design_plant: Any
    n_modes: int
    seconds: Mapping[str, float] = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        """``"certified"`` when the controller is certified SPR and the loop certified stable."""
        ok = self.result.certificate is not None and self.result.certificate.is_spr and self.loop.is_stable
        return "certified" if ok else "inconclusive"

    def summary(self) -> dict[str, Any]:
        return {"method": self.result.method, "n_modes": self.n_modes, "order": int(self.result.order),
                "verdict": self.verdict, "loop": self.loop.reason, "J2_design": self.J2_design,
                "J2_full": None if self.J2_full is None else self.J2_full.J2,
                "J2_full_error": None if self.J2_full is None else self.J2_full.error,
                "static_correction": bool(self.design_plant.metadata.get("static_correction", False)),
                "design_dof": int(self.design_plant.n // 2), "seconds": dict(self.seconds)}


#: ``static_correction="auto"`` appends the static correction when the truncated modes carry more than this
#: share of the static compliance at the actuators (:func:`static_correction_rule`).
STATIC_AUTO_FRACTION = 2e-3


def static_correction_rule(model: SecondOrderModel, n_modes: int) -> tuple[bool, float | None, str]:
    """The ``static_correction="auto"`` decision: ``(use, fraction, reason)``.

    ``fraction = ||B' R B||_2 / ||B' K^-1 B||_2`` (``R = K^-1 - Phi Omega^-2
    Phi'``, the residual flexibility of the modes beyond ``n_modes``) is the
    relative DC error of the plain modal model's collocated compliance. The
    correction is used when ``fraction > STATIC_AUTO_FRACTION`` (``2e-3``) and
    ``K`` is nonsingular; it costs one sparse LU of ``K``. A singular ``K``
    is recognised when the LU fails, ``w_1 = 0``, or ``fraction`` leaves
    ``[0, 1)``, where it lies in exact arithmetic. A model with rigid-body
    modes whose computed ``w_1`` is a rounding-level positive number is not
    guaranteed to be recognised: pass ``static_correction=False`` there.

    The threshold is measured (``docs/guide/fe-scale.md``: ``convex-ritz-scp``
    designs on fe-beam and fe-truss at 10^3 DOF with 1, 2, 4 and 8 modes,
    the full-model ``J2`` of the controller designed with and without the
    correction). With ``fraction`` 4.6e-3 and 2.9e-2 (the beam on 2 and 1
    modes) the correction lowered the full-model ``J2`` by 2.4 % and 5.3 %;
    with ``fraction`` 8e-5 to 1.2e-3 it changed it by at most 0.5 % (either
    sign) and cost ``m`` extra DOFs (up to 7x the design time on the
    six-actuator truss). The one case between (the truss on 4 modes,
    ``fraction`` 4.2e-3) changed it by +0.03 %. So the rule is set from two
    plants, not fitted to one, and between the measured groups.

    Examples
    --------
    >>> from lmispr.plants import fe_beam
    >>> use, frac, _ = static_correction_rule(fe_beam(100), 8)
    >>> use, round(frac, 6)
    (False, 8e-05)
    """
    return _static_decision(model, n_modes)[:3]


def _static_decision(model: SecondOrderModel, n_modes: int) -> tuple[bool, float | None, str, Any, Any]:
    """``(use, fraction, reason, modal, augmented)``: the rule and the two models it computed."""
    from ..plants.structure_plant import modal_model, static_augmented_model

    mm = modal_model(model, n_modes, static_correction=False)
    if not mm.frequencies[0] > 0:
        return False, None, "K is singular (rigid-body modes): no static correction", mm, None
    try:
        aug = static_augmented_model(model, n_modes, modal=mm)
    except (ValueError, RuntimeError) as exc:          # a singular K found by the LU
        return False, None, f"no static correction: {exc}", mm, None
    frac = aug.static_fraction
    if frac is None or not 0.0 <= frac < 1.0:       # R = K^-1 - Phi Omega^-2 Phi' has 0 <= B'RB <= B'K^-1B
        return False, frac, (f"no static correction: fraction {frac} outside [0, 1) (a near-singular K, e.g. "
                             f"rigid-body modes)"), mm, None
    use = bool(frac > STATIC_AUTO_FRACTION)
    return use, frac, f"static fraction {frac:.3g} {'>' if use else '<='} {STATIC_AUTO_FRACTION:g}", mm, aug


def design_second_order(model: SecondOrderModel, design: Callable[..., Any], *, n_modes: int = 8,
                        weights: StructureWeights | None = None, options: Mapping[str, Any] | None = None,
                        static_correction: bool | str = "auto") -> SecondOrderDesign:
    """Design with ``design`` on the ``n_modes``-mode model, certify the loop and compute ``J2`` on the full model.

    Parameters
    ----------
    model : SecondOrderModel
        Collocated (the passivity theorem needs it).
    design : callable
        ``design(plant, **options) -> DesignResult`` (any lmispr design method).
    n_modes : int
        Modes of the design model (default 8).
    weights : StructureWeights, optional
    options : dict, optional
        Keyword arguments of ``design`` (``quick``, ``seed``, ...).
    static_correction : {"auto", True, False}
        Append the static correction of the truncated modes to the design model as ``m`` Ritz vectors
        (:func:`lmispr.plants.structure_plant.static_augmented_model`: exact at DC, still the paper's
        generalized plant form). ``"auto"`` (default) decides by :func:`static_correction_rule`. The loop
        certificate and the full-model ``J2`` do not depend on it: they use the full model.

    Examples
    --------
    >>> from lmispr.plants import fe_beam
    >>> from lmispr.design.lqg import lqg
    >>> def first_order(plant, **kw):        # a fixed SPR rate controller, packaged like a design method
    ...     from lmispr.design.result import make_result
    ...     return make_result("fixed", plant, ([[-5.0]], [[1.0]], [[5.0]]), None)
    >>> d = design_second_order(fe_beam(100), first_order, n_modes=4)
    >>> d.verdict, d.loop.reason, bool(d.J2_full.J2 > 0)
    ('certified', 'passivity_theorem', True)
    """
    from ..certify.loop import certify_loop

    if static_correction not in ("auto", True, False):
        raise ValueError(f"static_correction must be 'auto', True or False, found {static_correction!r}")
    t0 = time.perf_counter()
    plant = _design_plant(model, weights, n_modes, static_correction)
    t1 = time.perf_counter()
    res = design(plant, **dict(options or {}))
    t2 = time.perf_counter()
    ctrl = (res.Ac, res.Bc, res.Cc)
    loop = certify_loop(model, ctrl, res.Kp)
    t3 = time.perf_counter()
    j2 = full_model_h2(model, ctrl, Kp=res.Kp, weights=weights) if loop.is_stable else None
    t4 = time.perf_counter()
    return SecondOrderDesign(res, loop, j2, float(res.J2), plant, int(n_modes),
                             {"reduction": t1 - t0, "design": t2 - t1, "loop": t3 - t2, "J2": t4 - t3,
                              "total": t4 - t0})


def _design_plant(model: SecondOrderModel, weights: StructureWeights | None, n_modes: int,
                  static_correction: bool | str = False) -> Any:
    """The generalized plant of the ``n_modes``-mode model with every mode shape's sign fixed.

    ``static_correction=True`` appends the static correction of the truncated
    modes as ``m`` Ritz vectors
    (:func:`lmispr.plants.structure_plant.static_augmented_model`), so the
    design model has ``n_modes + m`` DOFs and is exact at DC; ``"auto"``
    decides by :func:`static_correction_rule` (one eigensolve either way).

    ``eigsh`` starts from a random vector, so two runs return mode shapes of
    opposite signs (a similarity of the design plant, the same problem in
    exact arithmetic); a non-convex design method (``convex-ritz-scp``) then
    followed a different path and gave ``J2 = 4.16998`` on one run and ``4.17329``
    on the next. Each mode is signed so that its largest-magnitude entry of ``Phi'
    B`` (or of ``Phi``, when that row is zero) is positive.
    """
    from ..plants.structure_plant import modal_model, static_augmented_model

    if static_correction == "auto":
        use, _, why, plain, aug = _static_decision(model, n_modes)
        mm = aug if use else plain
    elif static_correction:
        mm, use, why = static_augmented_model(model, n_modes), True, "static_correction=True"
    else:
        mm, use, why = modal_model(model, n_modes, static_correction=False), False, "static_correction=False"
    static_correction = use
    Phi = mm.Phi
    n = Phi.shape[1]
    Bm = Phi.T @ model.dense("B")
    sgn = np.ones(n)
    for i in range(n):
        row = Bm[i] if np.abs(Bm[i]).max(initial=0.0) > 0 else Phi[:, i]
        j = int(np.argmax(np.abs(row)))
        sgn[i] = -1.0 if row[j] < 0 else 1.0
    mmod = mm.model
    S = np.diag(sgn)
    signed = SecondOrderModel(np.eye(n), S @ mmod.dense("D") @ S, mmod.dense("K"), S @ mmod.dense("B"),
                              Cq=None if mmod.Cq is None else mmod.dense("Cq") @ S, Cv=mmod.dense("Cv") @ S,
                              Dff=mmod.Dff, name=mmod.name, metadata=dict(mmod.metadata), sym_rtol=1e-8)
    suffix = f"-modal{n_modes}" + ("s" if static_correction else "")
    plant = from_second_order(signed, weights, name=f"{model.name}{suffix}")
    plant.metadata.update({"second_order": model.name, "n_dof_full": model.n_dof, "design_model": "modal",
                           "modes": int(n_modes), "frequencies": mm.frequencies.tolist(),
                           "modal_residual_rel": mm.residual_rel, "static_correction": bool(static_correction),
                           "static_vectors": int(mm.n_static), "static_fraction": mm.static_fraction,
                           "static_correction_reason": why})
    return plant


def dense_reference_h2(model: SecondOrderModel, controller: Any, *, Kp: Any = None,
                       weights: StructureWeights | None = None, max_dof: int = 3000) -> float:
    """The full closed loop's ``J2`` by a dense Lyapunov equation, in scaled modal coordinates (for checks).

    All ``N`` modes of ``(K, M)`` (dense ``eigh``), the state ``[w_i eta_i;
    eta_i']`` (a diagonal similarity that balances stiff and soft modes, so
    the Lyapunov solution is accurate where the first-order ``[q; q']`` form,
    with ``||A||`` of 1e8 for a fine mesh, is not), then
    ``scipy.linalg.solve_continuous_lyapunov``. ``O(N^3)``: ``N <= max_dof``.

    Examples
    --------
    >>> from lmispr.plants import fe_beam
    >>> m = fe_beam(20); G = ([[-5.0]], [[1.0]], [[5.0]])
    >>> bool(abs(dense_reference_h2(m, G) - full_model_h2(m, G).J2) < 1e-6)
    True
    """
    import scipy.linalg as sla

    N = model.n_dof
    if N > max_dof:
        raise MemoryError(f"dense_reference_h2: N = {N} > max_dof = {max_dof}")
    lam, Phi = sla.eigh(model.dense("K"), model.dense("M"))
    lam = np.maximum(lam, 0.0)
    Dm = Phi.T @ model.dense("D") @ Phi
    modal = SecondOrderModel(np.eye(N), 0.5 * (Dm + Dm.T), np.diag(lam), Phi.T @ model.dense("B"),
                             Cq=None if model.Cq is None else model.dense("Cq") @ Phi,
                             Cv=model.dense("Cv") @ Phi, Dff=model.Dff, sym_rtol=1e-6, check_definite=False)
    return _scaled_modal_h2(modal, controller, Kp, weights)


def _scaled_modal_h2(modal: SecondOrderModel, controller: Any, Kp: Any, weights: StructureWeights | None) -> float:
    """``J2`` of the loop on a modal model (``M = I``, ``K = diag(w_i^2)``) by a dense Lyapunov equation.

    The state ``[w_i eta_i; eta_i']`` (a diagonal similarity that balances stiff and soft modes); ``inf`` when
    the loop on ``modal`` is not stable.
    """
    import scipy.linalg as sla

    from ..h2 import closed_loop

    lam = np.diag(modal.dense("K"))
    N = modal.n_dof
    plant = from_second_order(modal, weights)
    cl = closed_loop(plant, controller, Kp)
    nc = cl.Azw.shape[0] - 2 * N
    s = np.concatenate([np.where(lam > 0, np.sqrt(np.maximum(lam, 0.0)), 1.0), np.ones(N + nc)])
    A = cl.Azw * s[:, None] / s[None, :]
    B = cl.Bzw * s[:, None]
    C = cl.Czw / s[None, :]
    if np.max(np.linalg.eigvals(A).real) >= 0:
        return math.inf
    X = sla.solve_continuous_lyapunov(A, -B @ B.T)
    return float(math.sqrt(max(np.trace(C @ X @ C.T), 0.0)))
