"""Benchmark: passivity indices (lmispr.certify.indices) against python-control's LMI indices.

Run: python benchmarks/passivity_indices.py [--rtol 1e-7]

For each system it prints our input-feedforward ``nu`` and output-feedback
``rho`` (the certified value, the refuted upper end, the reason, whether both
certificates pass ``verify()``, the seconds) and python-control's
``get_input_ff_index`` / ``get_output_fb_index`` (cvxopt LMIs; "error" when
they raise). The systems: python-control's own test system
``tf([1, 1, 5, 0.1], [1, 2, 3, 4])`` in continuous time and ZOH-sampled at 0.1 s
(control/tests/passivity_test.py), ``s / (s^2 + 0.2 s + 1)`` (``D = 0`` and a zero
on the imaginary axis: ``rho = 0.2``), ``1/(s + 1)``, a strictly proper MIMO SPR
system, and the study's single-link channel ``u -> y`` after the prewrap
(undamped: lossless PR).
"""

from __future__ import annotations

import argparse
import time

import control
import numpy as np


def systems():
    rng = np.random.default_rng(0)
    n, m = 5, 2
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    P = (Q * rng.uniform(1.0, 5.0, n)) @ Q.T
    S = rng.standard_normal((n, n))
    A = np.linalg.solve(P, (S - S.T) - 0.5 * np.eye(n))
    B = rng.standard_normal((n, m))
    mimo = control.ss(A, B, B.T @ P, np.zeros((m, m)))
    import lmispr

    sl = lmispr.plants.single_link().prewrap(2.1565)
    sys_pc = control.tf([1, 1, 5, 0.1], [1, 2, 3, 4])
    return [("python-control test tf, continuous", sys_pc),
            ("python-control test tf, ZOH 0.1 s", control.sample_system(sys_pc, 0.1)),
            ("s/(s^2 + 0.2 s + 1)", control.tf([1, 0], [1, 0.2, 1])),
            ("1/(s + 1)", control.tf([1], [1, 1])),
            ("MIMO SPR, D = 0 (n = 5, m = 2)", mimo),
            ("single-link u -> y, prewrapped (lossless)", control.ss(sl.A, sl.B2, sl.C2, 0))]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtol", type=float, default=1e-7)
    args = ap.parse_args(argv)
    from lmispr.certify.indices import input_feedforward_index, output_feedback_index

    try:
        from control import passivity
    except ImportError:  # pragma: no cover
        passivity = None
    print("| system | nu (lmispr) | nu (python-control) | rho (lmispr) | rho (python-control) | seconds (ours, pc) |")
    print("|---|---|---|---|---|---|")
    for name, sys in systems():
        t = time.perf_counter()
        nu = input_feedforward_index(sys, rtol=args.rtol)
        rho = output_feedback_index(sys, rtol=args.rtol)
        ours = time.perf_counter() - t
        pc = []
        t = time.perf_counter()
        for fn in ("get_input_ff_index", "get_output_fb_index"):
            try:
                pc.append(f"{float(getattr(passivity, fn)(sys)):.7g}")
            except Exception as exc:  # noqa: BLE001 - report what python-control does
                pc.append(f"error ({type(exc).__name__})")
        tpc = time.perf_counter() - t

        def cell(r):
            tag = "" if r.verified else " (not verified)"
            return f"{r.value:.7g} (refuted at {r.upper:.7g}; {r.reason}){tag}"

        print(f"| {name} | {cell(nu)} | {pc[0]} | {cell(rho)} | {pc[1]} | {ours:.2f}, {tpc:.2f} |", flush=True)


if __name__ == "__main__":
    main()
