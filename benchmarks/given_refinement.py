"""Benchmark: the given-coordinates refinement of strict certificates (``lmispr.certify.continuous.given``).

Run: python benchmarks/given_refinement.py [--seeds 60] [--max-states N] [--modes 3 8] [--inputs 1 2]

``--modes 25 75 --inputs 1 3`` draws larger structures (51 to 153 states), where the margin SDP is solved
by SCS (above 30 states) instead of Clarabel.

Draws seeded lightly damped collocated structures (``tests/invariance_corpus.py::structure_modal``: 3 to 8
modes, 1 or 2 channels, ``zeta`` 1e-4 to 1e-2, frequencies over 1.5 to 3 decades, one first-order term per
channel, ``D = 0``), moves each by a dense similarity of condition 30 to 1000, and certifies it with
``certify_spr`` twice: with the refinement off (``given_refine_max_states=0``) and at the default. For every
system whose first certificate does *not* pass a plain double-precision KYP check in the given coordinates
(``tests/plain_kyp.py``), it prints the computed ``lambda_max(P A + A' P)`` before and after (for a rejected
refinement, of its last try), the fraction of 16 permuted summation orders in which the refined one passes
(``robust_plain_pass``), whether the
refined certificate was accepted, the test suite's plain check and ``verify()`` of what is reported, and the
time the refinement took; then the totals.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from invariance_corpus import dense_similarity, structure_modal, transform  # noqa: E402
from plain_kyp import plain_kyp_check  # noqa: E402


def draw(seed: int, modes: tuple[int, int] = (3, 8), inputs: tuple[int, int] = (1, 2)) -> tuple[tuple, dict]:
    """One seeded structure in coordinates of condition 30 to 1000 (the draw of ``tests/test_certify_given_refine.py``)."""
    rng = np.random.default_rng(seed)
    nm, m = int(rng.integers(modes[0], modes[1] + 1)), int(rng.integers(inputs[0], inputs[1] + 1))
    cond, dec = float(10 ** rng.uniform(1.5, 3)), float(rng.uniform(1.5, 3))
    s = structure_modal(nm, m, rng, decades=dec)
    T, Ti = dense_similarity(s[0].shape[0], cond, rng)
    return transform(s, T, Ti), {"modes": nm, "m": m, "cond": cond, "decades": dec}


def main(argv=None) -> None:
    from lmispr.certify import certify_spr
    from lmispr.certify.checks.plain import robust_plain_pass

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=60)
    ap.add_argument("--max-states", type=int, default=None, help="given_refine_max_states (default: the library's)")
    ap.add_argument("--modes", type=int, nargs=2, default=(3, 8), metavar=("LO", "HI"))
    ap.add_argument("--inputs", type=int, nargs=2, default=(1, 2), metavar=("LO", "HI"))
    args = ap.parse_args(argv)
    kw = {} if args.max_states is None else {"given_refine_max_states": args.max_states}
    print(f"# load {os.getloadavg()[0]:.1f}, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'default')}")
    print("| seed | n | m | similarity cond | lambda_max before | after | fraction of orders passing | "
          "rounding units before | after | solver | accepted | plain check | verify | refinement [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    tot = {"certified": 0, "plain_before": 0, "failing": 0, "accepted": 0, "plain_after": 0, "robust_after": 0,
           "verified": 0}
    secs = []
    for seed in range(args.seeds):
        sys_, meta = draw(seed, tuple(args.modes), tuple(args.inputs))
        first = certify_spr(sys_, given_refine_max_states=0)
        if first.verdict.value != "certified":
            continue
        tot["certified"] += 1
        if plain_kyp_check(*sys_, first.P).ok is True:
            tot["plain_before"] += 1
            continue
        tot["failing"] += 1
        c = certify_spr(sys_, **kw)
        rec = c.evidence["given_refinement"]
        sec = float(rec.get("seconds", float("nan")))
        secs.append(sec)
        ok = plain_kyp_check(*sys_, c.P).ok
        ver = bool(c.verify())
        tot["accepted"] += bool(rec["accepted"])
        tot["plain_after"] += ok is True
        tot["robust_after"] += bool(robust_plain_pass(*sys_, c.P).passes)
        tot["verified"] += ver
        last = rec if rec["accepted"] else rec.get("last_try", {})   # a rejected refinement: its last try
        ru = [rec.get("rounding_units_before"), last.get("rounding_units_after")]
        ru = ["-" if x is None else f"{x:.2g}" for x in ru]
        print(f"| {seed} | {sys_[0].shape[0]} | {meta['m']} | {meta['cond']:.0f} | "
              f"{rec.get('plain_lmax_before', float('nan')):.3g} | {last.get('plain_lmax_after', float('nan')):.3g} | "
              f"{last.get('plain_fraction_after', float('nan')):.2f} | {ru[0]} | {ru[1]} | "
              f"{last.get('solver', {}).get('solver', '-')} | {rec['accepted']} | {ok} | {ver} | {sec:.2f} |",
              flush=True)
    print()
    print(f"certified {tot['certified']}; the first certificate passes the plain check on {tot['plain_before']}; "
          f"of the {tot['failing']} others the refinement was accepted on {tot['accepted']}, the plain check "
          f"passes on {tot['plain_after']} (in most summation orders: {tot['robust_after']}), verify() True on "
          f"{tot['verified']}; refinement time median "
          f"{np.median(secs) if secs else float('nan'):.2f} s, max {max(secs) if secs else float('nan'):.2f} s")


if __name__ == "__main__":
    main()
