"""Iterative observer-based SPR H2 synthesis (method ``shimomura-pullen``).

After Shimomura and Pullen, "Strictly positive real H2 controller synthesis
via iterative algorithms for convex optimization", J. Guidance, Control, and
Dynamics 25 (2002). The observer-based SPR H2 problem is bilinear in the
regulator gain ``K`` and the observer gain ``L``; with one of them fixed it
is one of the two convex programs of :mod:`baselines.geromel_gapski`
(:class:`~baselines.geromel_gapski.ObserverSPRProgram`):

(a) ``L`` fixed: the controllability form designs ``K = alpha L' S^-1``
    (KYP matrix ``P = alpha S^-1``);
(b) ``K`` fixed: the observability form designs ``L = alpha T^-1 K'``
    (``P = T / alpha``), with
    ``P (A - B2 K) + (A - B2 K)' P - K' C2 - C2' K < 0``.

For gains other than the Kalman and LQR gains the Gramian bound keeps the
error-Gramian block as a variable with its coupling block, so each program
is a convex restriction of the exact problem for any stabilising fixed gain
(its bound is always above the true ``J2``).

Algorithm
---------
1. Start from ``geromel-gapski`` (both structures, its ``Kp`` search and its
   search of the port scale ``alpha``; ``alpha = 1`` when
   ``search_alpha=False``); ``history[0]`` is its ``J2``.
2. Phase 0: solve the other structure's program again from its H2-optimal
   gain (Kalman ``L`` for (a), LQR ``K`` for (b)) at the start's ``Kp``,
   minimising the true ``J2`` over ``alpha`` by a bracketing grid and a Brent
   search on ``log alpha`` (``search_alpha=True``; ``alpha = 1`` otherwise).
3. Alternate (a) and (b) from the current gains, beginning with the step that
   the current iterate did not come from.

A step is accepted only if the true closed-loop ``J2`` decreases, so the
accepted history is monotone; a rejected step leaves the gains unchanged.
The iteration stops when two consecutive steps decrease ``J2`` by less than
``rtol`` relatively, when a program has no solution twice in a row, when the
next program would repeat an earlier one (its fixed gain is unchanged), or
after ``max_iter`` programs. Every accepted controller is SPR by
construction (``P L = K'`` and ``P Ac + Ac' P <= -2 delta P``).

Because each program minimises a Gramian bound, not the true ``J2``, the
alternation did not improve on its ``alpha``-searched start on any of the six
benchmark plants (the beams are already within 0.02-0.4 % of the H2 optimum
there); the port scale is what closes the gap of the literal program
(0.5-70 % above the optimum on the beams).

For plants with ``Cp`` the prewrap gain is that of the starting
``geromel-gapski`` design (its outer search over ``Kp = c Kp_H2``), kept fixed
during the iterations.
"""

from __future__ import annotations

import time
from typing import Any, Mapping

import numpy as np

from lmispr.design.reduction import SDP_AUTO_STATES, reducible_design
from lmispr.design.result import DesignResult, make_result, require_square_plant
from lmispr.plant import GeneralizedPlant

from .geromel_gapski import (ObserverSPRProgram, SPRStep, _export, check_solver,
                             design_geromel_gapski)
from .lqg import lqg

__all__ = ["design_shimomura_pullen"]


@reducible_design(1e-4, auto_states=SDP_AUTO_STATES)
def design_shimomura_pullen(plant: GeneralizedPlant, *, quick: bool = False, seed: int = 0,
                            kp: Any = "outer", max_iter: int = 50, rtol: float = 1e-6, search_alpha: bool = True,
                            margin: float = 1e-3,
                            solver: str = "CLARABEL", solver_options: Mapping[str, Any] | None = None,
                            reg: float = 1e-7, realization: str = "kyp-balanced",
                            certify: bool = True) -> DesignResult:
    """Method ``shimomura-pullen``: alternate the two convex SPR programs from ``geromel-gapski``.

    Parameters
    ----------
    plant : GeneralizedPlant
        A square plant that meets the Section 4 assumptions.
    quick : bool
        At most 6 programs, and the starting design skips its ``Kp`` search.
    seed : int
        Unused (deterministic); accepted for the uniform interface.
    kp : {"outer", "h2"} or float or array_like
        Passed to :func:`~baselines.geromel_gapski.design_geromel_gapski` for
        the start; the iterations keep its ``Kp``.
    max_iter : int
        Maximum number of convex programs after the start (default 50).
    rtol : float
        Stop when two consecutive steps decrease ``J2`` by less than
        ``rtol * J2`` (default 1e-6).
    search_alpha : bool
        Search the KYP scale ``alpha`` of each program
        (:meth:`~baselines.geromel_gapski.ObserverSPRProgram.search`, default
        True); False keeps Geromel and Gapski's ``alpha = 1``.
    margin, solver, solver_options, reg, realization
        As in :func:`~baselines.geromel_gapski.design_geromel_gapski`.
    certify : bool
        Run :func:`lmispr.certify.certify_spr` on the result (default True).
    design_model, design_tol
        As in :func:`~baselines.geromel_gapski.design_geromel_gapski` (above
        16 states, a modal model within an LQG loss of 1e-4; the start and
        every program of the alternation use that model).

    Returns
    -------
    DesignResult
        ``history`` holds the accepted ``J2`` values, starting with the
        ``geromel-gapski`` value (monotone non-increasing); ``info["steps"]``
        records every program (structure, bound, true ``J2``, accepted).

    Raises
    ------
    NotApplicable
        When ``geromel-gapski`` is not applicable.

    Examples
    --------
    >>> import lmispr
    >>> r = design_shimomura_pullen(lmispr.plants.pinned_beam(example=2), max_iter=2, certify=False)
    >>> bool(r.J2 <= r.history[0] * (1 + 1e-9)), all(a >= b for a, b in zip(r.history, r.history[1:]))
    (True, True)
    """
    del seed
    t0 = time.perf_counter()
    if not (isinstance(max_iter, (int, np.integer)) and max_iter >= 0):
        raise ValueError(f"max_iter must be a non-negative integer, found {max_iter!r}")
    if not (np.isfinite(rtol) and rtol >= 0):
        raise ValueError(f"rtol must be a non-negative number, found {rtol!r}")
    if realization not in ("kyp-balanced", "observer"):
        raise ValueError(f"realization must be 'kyp-balanced' or 'observer', found {realization!r}")
    require_square_plant(plant, "shimomura-pullen")
    solver = check_solver(solver)
    if quick:
        max_iter = min(max_iter, 6)
    start = design_geromel_gapski(plant, quick=quick, kp=kp, alpha="search" if search_alpha else 1.0,
                                  margin=margin, solver=solver, solver_options=solver_options, reg=reg,
                                  realization="observer", certify=False, design_model="full")
    Kp = None if start.Kp is None else np.asarray(start.Kp)
    K = np.asarray(start.info["K"])
    L = np.asarray(start.info["L"])
    delta = float(start.info["delta"])
    J = float(start.J2)
    controller = (np.asarray(start.Ac), np.asarray(start.Bc), np.asarray(start.Cc))
    P = np.asarray(start.info["kyp_P"])
    bound = float(start.info["bound"])
    history = [J]
    steps: list[dict[str, Any]] = []
    # Phase 0: the start is the better Geromel-Gapski program (alpha searched unless search_alpha is
    # False); the other structure's program is re-solved from the H2-optimal gain at the start's Kp
    # (Geromel-Gapski searched Kp per structure); then alternate from the better one.
    sol = lqg(plant, Kp)
    first = str(start.info["structure"])
    other = "observability" if first == "controllability" else "controllability"
    schedule = [(other, sol.L if other == "controllability" else sol.K)]
    alphas = {first: float(start.info["alpha"]), other: 1.0}
    small = 0          # consecutive steps without a relative decrease above rtol
    failed = 0         # consecutive programs without a solution
    stop = "max_iter reached"
    last_accepted = first
    solved = {(first, np.asarray(sol.L if first == "controllability" else sol.K).tobytes())}
    for it in range(max_iter):
        if it < len(schedule):
            form, gain = schedule[it]
        else:
            if it == len(schedule):
                form = "observability" if last_accepted == "controllability" else "controllability"
            gain = L if form == "controllability" else K
        key = (form, np.asarray(gain).tobytes())
        if key in solved:
            # The same program was solved before (the other step was rejected): nothing new to try.
            stop = "the next program repeats an earlier one"
            break
        solved.add(key)
        rec: dict[str, Any] = {"iteration": it + 1, "structure": form,
                               "fixed_gain": "H2-optimal" if it < len(schedule) else "current"}
        prog = ObserverSPRProgram(plant, gain, Kp, structure=form, delta=delta, reg=reg)
        out = (prog.search(alphas[form], solver=solver, solver_options=solver_options) if search_alpha
               else prog.solve(1.0, solver=solver, solver_options=solver_options))
        if isinstance(out, SPRStep) and out.kyp_margin > 0 and np.isfinite(out.J2):
            failed = 0
            accepted = bool(out.J2 < J * (1.0 - 1e-12))
            rec.update(bound=out.bound, J2=out.J2, alpha=out.extras.get("alpha", 1.0), kyp_margin=out.kyp_margin,
                       status=out.status, accepted=accepted)
            decrease = (J - out.J2) / J if accepted else 0.0
            if accepted:
                K, L, J, P, bound = out.K, out.L, out.J2, out.P, out.bound
                controller = (out.Ac, out.Bc, out.Cc)
                alphas[form] = float(out.extras.get("alpha", 1.0))
                last_accepted = form
                history.append(J)
            small = small + 1 if decrease < rtol else 0
        else:
            failed += 1
            small += 1
            rec.update(status=out if isinstance(out, str) else "not SPR after recovery", accepted=False)
        steps.append(rec)
        if it < len(schedule):
            if it == len(schedule) - 1:
                small = failed = 0      # the alternation proper starts here
            continue
        if small >= 2:
            stop = f"relative decrease below {rtol:g} in two consecutive steps"
            break
        if failed >= 2:
            stop = "two consecutive programs without a solution"
            break
        form = "observability" if form == "controllability" else "controllability"
    J2_h2 = float(start.info["J2_h2"])
    J2_kp = float(start.info["J2_h2_at_kp"])
    info = {"start": {"J2": float(start.J2), "structure": start.info["structure"], "bound": start.info["bound"]},
            "steps": steps, "iterations": len(steps), "stop": stop, "J2_h2": J2_h2, "ratio_to_h2": J / J2_h2,
            "J2_h2_at_kp": J2_kp, "ratio_to_h2_at_kp": J / J2_kp,
            "bound": bound, "delta": delta, "kyp_P": P.tolist(), "K": K.tolist(), "L": L.tolist(),
            "kp_strategy": start.info["kp_strategy"], "solver": solver, "margin": margin}
    exported, P_exported, T = _export(*controller, P, realization)
    info.update(realization=realization, T=T.tolist(), kyp_P_exported=P_exported.tolist())
    msg = (f"{len(history) - 1} accepted of {len(steps)} programs; J2 {start.J2:.6g} -> {J:.6g} "
           f"({J / J2_h2:.4f} x H2 optimum); {stop}")
    return make_result("shimomura-pullen", plant, exported, Kp, family="baseline", history=history,
                       message=msg, started=t0, info=info, certify=certify)
