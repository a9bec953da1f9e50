"""Benchmark: why some certificates are "below resolution" in the given coordinates, and how much a better P helps.

Run: python benchmarks/given_plain_margin.py [--max-cond 1e4] [--names NAME ...] [--no-sdp]

For every certified invariance-corpus case (``tests/invariance_corpus.py``,
``corpus("full")``) whose corpus similarity condition is at most ``--max-cond``
and whose certificate does not pass ``tests/plain_kyp.py::plain_kyp_check``
in the given coordinates, it prints:

* the exact ``lambda_max(P A + A' P)`` of the stored double ``P`` and ``A``
  (the product formed in 256-bit ball arithmetic with python-flint, then
  rounded once: the true value up to ``u ||PA + A'P||``), next to the
  double-precision value a user computes;
* (unless ``--no-sdp``) the same for a margin-maximising certificate:
  ``max t`` subject to ``P_w A_w + A_w' P_w <= -t S^2``, ``P_w <= c I``,
  ``P_w B_w = C_w'`` in the certifier's working realization (diagonal
  scaling ``S`` from the certifier's ``P_w``; Clarabel), mapped to the given
  coordinates by ``P = T^-T P_w T^-1``, and its plain check.

A negative exact value with a positive double value means the certificate is
valid for the given floats but its margin is below the rounding noise of
forming ``P A + A' P`` (measured, not an a-priori bound); a positive exact
value means the rounded ``P`` is not a certificate of the given floats at all.
Needs python-flint (``pip install "lmispr[rigorous]"``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from plain_kyp import exact_lyapunov_lmax  # noqa: E402  (tests/plain_kyp.py)


def max_margin_working(r) -> np.ndarray | None:
    """The margin-maximising ``P_w`` in the working realization of certificate ``r`` (None if Clarabel fails)."""
    import cvxpy as cp

    s = r.working
    Aw, Bw, Cw = (np.asarray(x, dtype=float) for x in (s.A, s.B, s.C))
    n = Aw.shape[0]
    Pw0 = np.asarray(r.P_working, dtype=float)
    S = np.diag(1.0 / np.sqrt(np.abs(np.diag(Pw0))))
    X = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    Pw = S @ X @ S
    L = Pw @ Aw + Aw.T @ Pw
    cap = float(np.max(np.linalg.eigvalsh(S @ Pw0 @ S)))
    cons = [0.5 * (L + L.T) << -t * (S @ S), X << cap * np.eye(n)]
    if np.all(np.asarray(s.D) == 0):
        cons.append(Pw @ Bw == Cw.T)
    try:
        cp.Problem(cp.Maximize(t), cons).solve(solver="CLARABEL")
    except cp.error.SolverError:
        return None
    if X.value is None:
        return None
    return S @ (0.5 * (X.value + X.value.T)) @ S


def main(argv=None) -> None:
    from invariance_corpus import corpus
    from plain_kyp import plain_kyp_check

    from lmispr.certify import certify_spr

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-cond", type=float, default=1e4)
    ap.add_argument("--names", nargs="*", default=None)
    ap.add_argument("--no-sdp", action="store_true")
    args = ap.parse_args(argv)
    print("| case | n | exact lmax, certificate | double lmax | exact lmax, max-margin P | double lmax | "
          "plain check of max-margin P |")
    print("|---|---|---|---|---|---|---|")
    for c in corpus("full"):
        if float(c.meta.get("cond", 1.0)) > args.max_cond or (args.names and c.name not in args.names):
            continue
        r = certify_spr(c.sys)
        if r.verdict.value != "certified":
            continue
        A, B, C, D = c.sys
        chk = plain_kyp_check(A, B, C, D, r.P)
        if chk.ok is True:
            continue
        P = 0.5 * (r.P + r.P.T)
        row = [c.name, str(c.n), f"{exact_lyapunov_lmax(A, P):.3g}", f"{chk.lmax_kyp:.3g}"]
        Pw = None if args.no_sdp or r.working is None else max_margin_working(r)
        if Pw is None:
            row += ["-", "-", "not run" if args.no_sdp else "SDP failed"]
        else:
            Ti = np.linalg.inv(r.T)
            Pg = Ti.T @ Pw @ Ti
            Pg = 0.5 * (Pg + Pg.T)
            c2 = plain_kyp_check(A, B, C, D, Pg)
            row += [f"{exact_lyapunov_lmax(A, Pg):.3g}", f"{c2.lmax_kyp:.3g}", str(c2.ok)]
        print("| " + " | ".join(row) + " |", flush=True)


if __name__ == "__main__":
    main()
