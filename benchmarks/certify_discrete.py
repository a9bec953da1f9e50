"""Benchmark: discrete-time certification time against the state dimension n.

Run: python benchmarks/certify_discrete.py [--sizes 6 24 48 96 200 400] [--repeats 3]

For each n it builds a continuous SPR-by-construction system with ``D + D' > 0``
(``A = P^-1 (S - Q/2)``, ``C = B'P - E'``; the same family as
``benchmarks/certify.py`` plus a definite feedthrough) and its Tustin image at
``dt = 1 / max |lambda(A)|`` (discrete SPR), and prints the median wall time in
seconds of

* ``spr``: ``certify_spr(sys, dt=dt)`` -- CERTIFIED, with the Riccati ``P`` of
  the Cayley image re-checked on the discrete KYP matrix;
* ``verify``: ``cert.verify()`` (the independent discrete check);
* ``continuous``: ``certify_spr`` of the continuous system, for comparison;
* ``strictly-proper``: the ZOH image of the ``D = 0`` system, REFUTED
  (``strictly_proper``, with a witness angle from the image's exact PR test);
* ``pr``: ``certify_pr`` of the Tustin image of the ``D = 0`` system (PR,
  not SPR: ``G(-1) = 0``).

Every verdict is checked. Timings depend on BLAS threading and machine load.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from scipy.signal import cont2discrete


def spr_system(n: int, seed: int = 0, feedthrough: bool = True):
    rng = np.random.default_rng(seed + 1000 * n)
    L = rng.standard_normal((n, n)) / np.sqrt(n)
    P = L @ L.T + 0.5 * np.eye(n)
    K = rng.standard_normal((n, n)) / np.sqrt(n)
    Q = K @ K.T + 0.5 * np.eye(n)
    S = rng.standard_normal((n, n))
    S = S - S.T
    A = np.linalg.solve(P, S - Q / 2)
    B = rng.standard_normal((n, 1))
    if not feedthrough:
        return A, B, B.T @ P, np.zeros((1, 1))
    E = 0.25 * np.linalg.cholesky(Q) @ rng.standard_normal((n, 1)) / np.sqrt(n)   # E R^-1 E' < Q with R = 2
    return A, B, B.T @ P - E.T, np.ones((1, 1))


def median_time(f, repeats: int):
    ts, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)), out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[6, 24, 48, 96, 200, 400])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    from lmispr.certify import Verdict, certify_pr, certify_spr

    print(f"python {platform.python_version()}, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}, "
          f"load {os.getloadavg()[0]:.1f}")
    print("| n | spr (certified) | verify | continuous spr | strictly proper (refuted) | pr of Tustin(D = 0) |")
    print("|---|---|---|---|---|---|")
    for n in args.sizes:
        A, B, C, D = spr_system(n)
        dt = 1.0 / float(np.abs(np.linalg.eigvals(A)).max())
        sysd = cont2discrete((A, B, C, D), dt, method="bilinear")[:4]
        t_spr, c = median_time(lambda: certify_spr(sysd, dt=dt), args.repeats)
        assert c.verdict is Verdict.CERTIFIED, c
        t_ver, ok = median_time(c.verify, args.repeats)
        assert ok
        t_cont, cc = median_time(lambda: certify_spr((A, B, C, D)), args.repeats)
        assert cc.verdict is Verdict.CERTIFIED
        A0, B0, C0, D0 = spr_system(n, feedthrough=False)
        zoh = cont2discrete((A0, B0, C0, D0), dt, method="zoh")[:4]
        t_sp, r = median_time(lambda: certify_spr(zoh, dt=dt), args.repeats)
        assert r.verdict is Verdict.REFUTED and r.reason == "strictly_proper" and r.verify(), r
        tus = cont2discrete((A0, B0, C0, D0), dt, method="bilinear")[:4]
        t_pr, p = median_time(lambda: certify_pr(tus, dt=dt), 1)
        ok_pr = p.verdict is Verdict.CERTIFIED and p.verify()
        print(f"| {n} | {t_spr:.3g} | {t_ver:.3g} | {t_cont:.3g} | {t_sp:.3g} | {t_pr:.3g}"
              f"{'' if ok_pr else ' (' + p.verdict.value + ')'} |", flush=True)


if __name__ == "__main__":
    main()
