"""Packaging a paper design: certify the candidates in increasing ``J2`` and return the best certified one."""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Sequence

import numpy as np

from ...h2 import closed_loop
from ...parameterizations import Parameterization
from ...plant import GeneralizedPlant
from ..result import DesignResult, make_result
from .driver import OptimizationRun

__all__ = ['finish']


def finish(method: str, plant: GeneralizedPlant, par: Parameterization, run: OptimizationRun, *,
            started: float, certify: bool, info: dict[str, Any], runs: Sequence[OptimizationRun],
            certify_kwargs: dict[str, Any] | None = None, history: Sequence[float] | None = None,
            fallback: bool = True) -> DesignResult:
    """Package the best run; with ``certify``, return the best run whose controller is CERTIFIED.

    The candidates are the finite runs in increasing ``J2`` (``run`` first).
    They are certified in turn and the first CERTIFIED one is returned
    (``info["certification_fallback"]`` lists the ones passed over); if none
    is, the best is returned with its verdict and a warning in the message.
    ``seconds`` is the optimisation time; the certification calls are not
    included (``info["certification_seconds"]``).
    """
    seconds = time.perf_counter() - started
    kw = dict(certify_kwargs or {})
    cands = [run] + (sorted((r for r in runs if r is not run and np.isfinite(r.J2)), key=lambda r: r.J2)
                     if fallback else [])
    chosen, cert, passed_over = run, None, []
    t_cert = time.perf_counter()
    if certify:
        from ...certify import certify_spr   # looked up at call time (tests patch lmispr.certify.certify_spr)

        first = None
        for r in cands:
            c = certify_spr(par.controller(r.x).controller, **kw)
            first = first or (r, c)
            if c.is_spr:
                chosen, cert = r, c
                break
            passed_over.append({"label": r.label, "J2": float(r.J2), "verdict": str(c.verdict.value)})
        else:
            chosen, cert = first
    t_cert = time.perf_counter() - t_cert
    pt = par.controller(chosen.x)
    info = dict(info)
    info.update({"x": chosen.x.tolist(), "names": list(par.names), "parameters": par.unpack(chosen.x),
                 "starts": [r.summary() for r in runs], "best_start": chosen.label, "order": par.order,
                 "certification_fallback": passed_over, "certification_seconds": t_cert})
    info["closed_loop"] = _closed_loop_diagnostics(plant, pt)
    msg = f"SLSQP from {len(runs)} start(s); best {chosen.label!r}: {chosen.message}"
    if passed_over and cert is not None and cert.is_spr:
        msg += (f" -- the {len(passed_over)} lower-J2 optimum(s) were not certified SPR "
                f"(best {passed_over[0]['J2']:.6g}, {passed_over[0]['verdict']}); returned the best certified one")
    if info["closed_loop"]["min_damping"] < 1e-3:
        msg += (f" -- NOTE: a closed-loop mode is nearly undamped (damping ratio "
                f"{info['closed_loop']['min_damping']:.2g} at {info['closed_loop']['w_min_damping']:.3g} rad/s)")
    if cert is not None and not cert.is_spr:
        msg += f" -- WARNING: the final controller is NOT certified SPR (verdict {cert.verdict.value!r})"
    hist = (chosen.history if history is None else history) if chosen is run else chosen.history
    res = make_result(method, plant, pt.controller, pt.Kp, family="paper", history=hist, message=msg,
                      seconds=seconds, info=info, certify=False)
    return dataclasses.replace(res, certificate=cert) if certify else res


def _closed_loop_diagnostics(plant: GeneralizedPlant, pt: Any) -> dict[str, float]:
    """Spectral abscissa and the smallest damping ratio of the closed loop (and its frequency)."""
    lam = np.linalg.eigvals(closed_loop(plant, pt.controller, pt.Kp).Azw)
    mag = np.abs(lam)
    zeta = np.where(mag > 0, -lam.real / np.where(mag > 0, mag, 1.0), 1.0)
    i = int(np.argmin(zeta))
    return {"abscissa": float(np.max(lam.real)), "min_damping": float(zeta[i]), "w_min_damping": float(mag[i])}
