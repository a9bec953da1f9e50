"""Benchmark: wall-clock and CPU time of the nonlinear two-link tracking simulation.

Run: python benchmarks/tracking.py [--repeats 3] [--t-final 10] [--integrators LSODA:model,LSODA:fd,BDF:fd,Radau:model]
                                   [--designs] [--accuracy]

Simulates the paper's manoeuvre (eq. (3), ``(0, 0) -> (-15, -30) deg`` in the
default 2 s move, 10 s in all) on the nominal arm with the first-order SPR
rate controller ``G = 500 / (s + 50) I``, ``Kp = 40 I`` N/m (the controller of
``tests/test_tracking.py``) for every integrator, and prints the median wall
and CPU seconds over the repeats with the solver statistics of the last run.

``--designs`` adds the paper's SQP designs and the H2-optimal bound
(designed first, not timed) with the default integrator. ``--accuracy``
adds, for each integrator, the largest deviation of the tip position and
velocity from a ``rtol = 1e-9`` LSODA reference (which is slow: about ten
times a default run). The CPU may be shared: wall-clock medians then
overstate the cost, the CPU-time column does not.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from lmispr.simulate import simulate_tracking
from lmispr.plants.two_link import TwoLinkArm

G_FO = (-50.0 * np.eye(2), np.eye(2), 500.0 * np.eye(2))
KP_FO = 40.0


def timed(fn, repeats: int):
    """Median wall and CPU seconds of ``fn()`` over ``repeats`` calls, and the last result."""
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return statistics.median(walls), statistics.median(cpus), out


def _designs():
    from studies.nonlinear import design_two_link

    return design_two_link()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--t-final", type=float, default=10.0)
    ap.add_argument("--integrators", default="LSODA:model,LSODA:fd,BDF:fd,Radau:model")
    ap.add_argument("--designs", action="store_true")
    ap.add_argument("--accuracy", action="store_true")
    args = ap.parse_args(argv)
    arm = TwoLinkArm()
    ref = None
    if args.accuracy:
        ref = simulate_tracking(arm, G_FO, KP_FO, t_final=args.t_final, rtol=1e-9, atol_position=1e-11,
                                max_steps=10**7, max_seconds=1e5)
    head = f"{'controller':<22} {'integrator':<13} {'wall s':>7} {'cpu s':>7} {'steps':>7} {'nfev':>7} {'njev':>6}"
    print(f"nominal {args.t_final:g} s simulation, median of {args.repeats}")
    print(head + ("  max|rho-ref| max|rho_dot-ref|" if ref is not None else ""))
    for spec in args.integrators.split(","):
        method, _, jac = spec.partition(":")
        wall, cpu, r = timed(lambda: simulate_tracking(arm, G_FO, KP_FO, t_final=args.t_final, method=method,
                                                       jac=jac or "model"), args.repeats)
        s = r.stats
        line = (f"{'first-order SPR':<22} {spec:<13} {wall:7.2f} {cpu:7.2f} {s['n_steps']:7d} {s['nfev']:7d} "
                f"{s['njev']:6d}")
        if ref is not None:
            line += f"  {np.abs(r.rho - ref.rho).max():12.2e} {np.abs(r.rho_dot - ref.rho_dot).max():16.2e}"
        print(line, flush=True)
    if args.designs:
        for name, d in _designs().items():
            for pf in (1.0, 1.5):
                wall, cpu, r = timed(lambda: simulate_tracking(arm, d, None, t_final=args.t_final, payload_factor=pf),
                                     args.repeats)
                s = r.stats
                print(f"{name + (' 1.5x' if pf != 1 else ''):<22} {'LSODA:model':<13} {wall:7.2f} {cpu:7.2f} "
                      f"{s['n_steps']:7d} {s['nfev']:7d} {s['njev']:6d}", flush=True)


if __name__ == "__main__":
    main()
