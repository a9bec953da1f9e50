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
import sys

import numpy as np
from scipy.signal import cont2discrete

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from certify import median_time  # noqa: E402  (the sibling benchmark)
from certify import spr_system as _continuous_spr  # noqa: E402


def spr_system(n: int, seed: int = 0, feedthrough: bool = True):
    """``benchmarks/certify.py``'s SPR system (``D = 0``), or with ``D = 1`` and ``C = B'P - E'``."""
    A, B, C, D = _continuous_spr(n, 1, seed)
    if not feedthrough:
        return A, B, C, D
    rng = np.random.default_rng(seed + 7 + n)
    # with C' = PB - E the KYP matrix at P is [[-Q, E], [E', -2]]: negative definite when
    # E E' / 2 < Q, and Q >= 0.5 I there, so |E| = 0.1 keeps the system SPR
    E = 0.1 * rng.standard_normal((n, 1)) / np.sqrt(n)
    return A, B, C - E.T, np.ones((1, 1))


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
