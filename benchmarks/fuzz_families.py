"""Seeded fuzz families of passive systems that nobody here tuned for (issue 22): verdicts and times.

Run: python benchmarks/fuzz_families.py ph [--seeds 0 120] [--cond-decades 0 3] [--max-states 12]
     python benchmarks/fuzz_families.py chain [--seeds 0 80]

``ph``: port-Hamiltonian systems ``A = (J - R) Q``, ``B = G``, ``C = G' Q``, ``D = S + N`` (``R`` of random rank,
``S`` zero, rank one or definite, ``N`` skew), PR by construction with ``P = Q``, moved by a similarity of
condition ``10^U(cond-decades)``; ``certify_pr`` must never refute them (a refutation is counted as wrong), and
every CERTIFIED verdict must pass ``verify()``.

``chain``: mass-spring-damper chains with velocity output at 1 or 2 masses, grounded (30 %) or free, in
physical or dense coordinates. The transfer function is PR by construction: ``certify_pr(sys,
minimal=True)`` must not refute it. A free chain's realization is not PR (its rigid-body position is
unobservable, a Jordan block at 0): ``certify_pr(sys)`` must not certify it.

Prints one line per seed and a tally; timings depend on the machine's load (printed).
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lmispr.certify import certify_pr  # noqa: E402


def ph_system(seed: int, decades: tuple[float, float], max_states: int):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, max_states + 1)), int(rng.integers(1, 4))
    X = rng.standard_normal((n, n))
    J = X - X.T
    r = int(rng.integers(0, n + 1))
    L = rng.standard_normal((n, r))
    R = L @ L.T * rng.choice([1e-3, 1e-1, 1.0])
    Y = rng.standard_normal((n, n))
    Q = Y @ Y.T + 0.1 * np.eye(n)
    G = rng.standard_normal((n, m))
    A, B, C = (J - R) @ Q, G, G.T @ Q
    kind = str(rng.choice(["zero", "psd", "pd"]))
    if kind == "zero":
        D = np.zeros((m, m))
    else:
        Z = rng.standard_normal((m, m))
        S = Z @ Z.T if kind == "pd" else np.outer(Z[:, 0], Z[:, 0])
        N = rng.standard_normal((m, m))
        D = S + (N - N.T)
    cond = 10 ** rng.uniform(*decades)
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = U @ np.diag(np.logspace(0, np.log10(cond), n)) @ V.T
    Ti = np.linalg.inv(T)
    return {"n": n, "m": m, "rank_R": r, "D": kind, "cond": float(cond)}, (Ti @ A @ T, Ti @ B, C @ T, D)


def chain_system(seed: int):
    """:func:`tests.structures.seeded_chain` in the coordinates the seed draws."""
    from tests.structures import seeded_chain

    info, phys, dense = seeded_chain(seed)
    return info, (dense if info["coords"] == "dense" else phys)


def run(args) -> None:
    tally: collections.Counter = collections.Counter()
    worst = 0.0
    for seed in range(*args.seeds):
        if args.family == "ph":
            info, s = ph_system(seed, tuple(args.cond_decades), args.max_states)
            t = time.perf_counter()
            try:
                c = certify_pr(s)
            except Exception as exc:                      # noqa: BLE001  (a crash is what is counted)
                tally["crash"] += 1
                print(seed, info, "CRASH", repr(exc)[:100], flush=True)
                continue
            dt = time.perf_counter() - t
            v = c.verdict.value
            wrong = v == "refuted" or (v == "certified" and not c.verify())
            tally["wrong" if wrong else v] += 1
            print(seed, info, v, c.reason, f"{dt:.2f}s", "WRONG" if wrong else "", flush=True)
        else:
            info, s = chain_system(seed)
            t = time.perf_counter()
            try:
                c = certify_pr(s)
                cm = certify_pr(s, minimal=True)
            except Exception as exc:                      # noqa: BLE001
                tally["crash"] += 1
                print(seed, info, "CRASH", repr(exc)[:100], flush=True)
                continue
            dt = time.perf_counter() - t
            wrong_min = cm.verdict.value == "refuted" or (cm.verdict.value == "certified" and not cm.verify())
            wrong_real = (not info["ground"]) and c.verdict.value == "certified"
            tally[("minimal", "wrong" if wrong_min else cm.verdict.value)] += 1
            tally[("realization", "wrong" if wrong_real else c.verdict.value)] += 1
            print(seed, info, "realization:", c.verdict.value, c.reason, "| minimal:", cm.verdict.value, cm.reason,
                  f"{dt:.2f}s", "WRONG" if (wrong_min or wrong_real) else "", flush=True)
        worst = max(worst, dt)
    print(f"\n{dict(sorted(tally.items(), key=str))}; slowest seed {worst:.2f} s; "
          f"load average {os.getloadavg()[0]:.2f}; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("family", choices=["ph", "chain"])
    ap.add_argument("--seeds", type=int, nargs=2, default=None)
    ap.add_argument("--cond-decades", type=float, nargs=2, default=[0.0, 3.0])
    ap.add_argument("--max-states", type=int, default=12)
    args = ap.parse_args()
    if args.seeds is None:
        args.seeds = [0, 120] if args.family == "ph" else [0, 80]
    run(args)


if __name__ == "__main__":
    main()
