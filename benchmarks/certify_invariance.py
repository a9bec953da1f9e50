"""Benchmark: realization-invariant certification, its corpus verdicts and its timings.

Run: python benchmarks/certify_invariance.py corpus [--size full] [--methods auto pr lmi ispassive]
                                                    [--lmi-max-n 40] [--ispassive-max-n 40] [--timeout 120]
     python benchmarks/certify_invariance.py timing [--sizes 20 50 100 200 1000] [--repeats 3]
     python benchmarks/certify_invariance.py chain [--masses 10 30 100]
     python benchmarks/certify_invariance.py given [--size full] [--rigorous]

``corpus`` runs the seeded invariance corpus of ``tests/invariance_corpus.py``
(KYP-constructed SPR systems under dense similarities of condition 1e2 to
1e6, lightly damped collocated structures in modal and physical coordinates,
stiff spectra, mass-spring chains, and their twins that are not SPR) with
``certify_spr`` (``auto`` and ``lmi``), ``certify_pr`` and python-control's
``ispassive`` (non-strict, unverified; in a subprocess with a time limit), and
prints per method and family the false certificates, false refutations and
inconclusive verdicts, whether every CERTIFIED verdict's certificate passes
``verify()``, and the median and largest times.

``timing`` prints the median wall time of ``certify_spr`` (verdict plus
verified certificate) for KYP-constructed systems, D = 0, m = 2, in
coordinates of condition 1e6, and, next to it, one dense ``scipy.linalg.eigvals``
of the 2n x 2n Hamiltonian of the same system (the reference of the n = 1000
target). The two are timed alternately, ``--repeats`` times each, and the
medians compared, so that a change of the machine's load hits both alike.

``chain`` times the mass-spring chain in physical coordinates: SPR with
D = 0.01, and with D = 0 PR (certify_pr) and not SPR (certify_spr).

``given`` certifies every corpus case with ``certify_spr`` and, for each
CERTIFIED one, applies a *plain* numpy KYP check to ``cert.P`` in the given
coordinates (``tests/plain_kyp.py``: ``eigvalsh`` of ``P`` and of the KYP
matrix formed in double precision, no scaling; for ``D = 0`` also
``||P B - C'|| <= 1e-8 (||P|| ||B|| + ||C||)``). The check passes, fails, or
is *below its resolution*: the computed eigenvalue is on the wrong side by
less than the a-priori rounding bound of forming ``PA + A'P`` (``gamma_n
|P| |A|``) and of ``eigvalsh``, so no floating-point check in those
coordinates can decide it. For a certificate that does not pass, the same
check is applied to the base system's certificate mapped exactly (256-bit
congruence, one rounding) to the given coordinates, where the corpus keeps
the unmoved system. It prints per bucket of the similarity condition (the
working realization's, ``evidence["similarity_condition"]``, and the corpus
similarity's) how many pass, are below resolution or fail, how many have
``certificate_transfers`` True (or no working realization), and
(``--rigorous``) how many ``verify(rigorous=True)`` proves.

Timings depend on BLAS threading (set OPENBLAS_NUM_THREADS=1) and on the load
of the machine; the environment is printed.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from certify import median_time, time_ispassive  # noqa: E402  (benchmarks/certify.py)
from invariance_corpus import corpus, dense_similarity, kyp_system, mass_spring_chain, transform  # noqa: E402
from plain_kyp import PlainCheck, plain_kyp_check  # noqa: E402  (tests/plain_kyp.py)


def _classify(verdict: str, truth: bool) -> str:
    if verdict == "certified":
        return "ok" if truth else "false_certificate"
    if verdict == "refuted":
        return "ok" if not truth else "false_refutation"
    return "inconclusive"


def run_corpus(args) -> None:
    from lmispr.certify import certify_pr, certify_spr

    cases = corpus(args.size)
    print(f"# {len(cases)} cases ({args.size}), methods {args.methods}")
    tally: dict = defaultdict(lambda: defaultdict(int))
    fam: dict = defaultdict(lambda: defaultdict(int))
    times: dict = defaultdict(list)
    unverified = defaultdict(int)
    for c in cases:
        row = [f"{c.name:38s} n={c.n:3d} spr={int(c.spr)} pr={int(c.pr)}"]
        for meth in args.methods:
            if meth in ("lmi",) and c.n > args.lmi_max_n or meth == "ispassive" and c.n > args.ispassive_max_n:
                row.append(f"{meth}:-")
                continue
            t = time.perf_counter()
            if meth == "ispassive":
                dt, res = time_ispassive(c.sys, args.timeout)
                out = ("inconclusive" if not isinstance(res, bool) else
                       ("ok" if res == c.pr else ("false_certificate" if res else "false_refutation")))
                tag = "timeout" if dt is None else str(res)
                dt = args.timeout if dt is None else dt
            else:
                truth = c.pr if meth == "pr" else c.spr
                if meth == "pr":
                    r = certify_pr(c.sys, time_limit=args.timeout)
                else:
                    r = certify_spr(c.sys, method=meth, time_limit=args.timeout)
                dt = time.perf_counter() - t
                out = _classify(r.verdict.value, truth)
                tag = f"{r.verdict.value[:4]},{r.reason}"
                if r.verdict.value != "inconclusive" and not r.verify():
                    unverified[meth] += 1
                    tag += ",VERIFY-FAILED"
            tally[meth][out] += 1
            fam[(meth, c.family)][out] += 1
            times[meth].append(dt)
            row.append(f"{meth}:{out}({tag},{dt:.2f}s)")
        print("  ".join(row), flush=True)
    print("\n| method | cases | false certificates | false refutations | inconclusive | verify() failures "
          "| median s | max s |")
    print("|---|---|---|---|---|---|---|---|")
    for meth in args.methods:
        t = tally[meth]
        total = sum(t.values())
        ts = times[meth]
        print(f"| {meth} | {total} | {t['false_certificate']} | {t['false_refutation']} | {t['inconclusive']} | "
              f"{unverified[meth] if meth != 'ispassive' else '-'} | "
              f"{np.median(ts) if ts else float('nan'):.3f} | {max(ts) if ts else float('nan'):.2f} |")
    print("\nper family (ok / false certificate / false refutation / inconclusive):")
    for (meth, f), t in sorted(fam.items()):
        print(f"  {meth:9s} {f:15s} {t['ok']:3d} / {t['false_certificate']} / {t['false_refutation']} / "
              f"{t['inconclusive']}")


def run_timing(args) -> None:
    import scipy.linalg as sla

    from lmispr.certify import certify_spr
    from lmispr.certify.continuous.exact import hamiltonian_matrix

    print(f"{'n':>5} {'cond':>6} {'certify_spr [s]':>16} {'eig(2n H) [s]':>14} {'ratio':>6}   verdict")
    for n in args.sizes:
        rng = np.random.default_rng(1000 + n)
        base = kyp_system(n, args.inputs, rng, feedthrough=args.feedthrough)
        T, Ti = dense_similarity(n, args.cond, rng)
        sys_ = transform(base, T, Ti)
        A, B, C, D = base
        Dh = D if args.feedthrough else np.eye(args.inputs)     # any definite feedthrough: the size is what counts
        H = hamiltonian_matrix(A, B, C, Dh)
        # alternate the two timings, so that a change of the machine's load hits both alike
        tcs, tes = [], []
        for _ in range(args.repeats):
            t, c = median_time(lambda: certify_spr(sys_), 1)
            tcs.append(t)
            tes.append(median_time(lambda: sla.eigvals(H), 1)[0])
        tc, te = float(np.median(tcs)), float(np.median(tes))
        ok = c.verdict.value == "certified" and c.verify()
        print(f"{n:>5} {args.cond:>6.0e} {tc:>16.3f} {te:>14.3f} {tc / te:>6.2f}   "
              f"{c.verdict.value}{'' if ok else ' (NOT VERIFIED)'} by {c.solver.get('name')}", flush=True)


def run_chain(args) -> None:
    from lmispr.certify import certify_pr, certify_spr

    print(f"{'masses':>6} {'D':>5} {'test':>12} {'verdict':>13} {'reason':>28} {'seconds':>8} verify")
    for N in args.masses:
        for d, f, name in ((0.01, certify_spr, "certify_spr"), (0.0, certify_pr, "certify_pr"),
                           (0.0, certify_spr, "certify_spr")):
            sys_ = mass_spring_chain(N, d=d)
            t, c = median_time(lambda: f(sys_), args.repeats)
            print(f"{N:>6} {d:>5} {name:>12} {c.verdict.value:>13} {c.reason:>28} {t:>8.3f} {c.verify()}",
                  flush=True)


def _mapped_certificate(case, rigorous: bool) -> PlainCheck | None:
    """The plain check of ``T' P_base T``: the base system's certificate mapped exactly to the given coordinates.

    Only for corpus cases that keep their unmoved system and similarity (``meta["base"]``,
    ``meta["T"]``): ``P_base`` is ``certify_spr(base).P`` (checked where the base lives), the congruence
    is formed in 256-bit ball arithmetic (python-flint) and rounded once. If even this certificate,
    exact up to one rounding, is below the plain check's resolution in the given coordinates, the
    limit is the coordinates and not the certifier's choice of ``P``.
    """
    from lmispr.certify import certify_spr

    if "base" not in case.meta:
        return None
    rb = certify_spr(case.meta["base"])
    if rb.verdict.value != "certified":
        return None
    T = np.asarray(case.meta["T"], dtype=float)
    try:
        import flint
    except ImportError:
        Pg = T.T @ rb.P @ T
    else:
        old = flint.ctx.prec
        flint.ctx.prec = 256
        try:
            Ta = flint.arb_mat([[flint.arb(float(x)) for x in row] for row in T])
            Pa = flint.arb_mat([[flint.arb(float(x)) for x in row] for row in 0.5 * (rb.P + rb.P.T)])
            X = Ta.transpose() * Pa * Ta
            Pg = np.array([[float(X[i, j].mid()) for j in range(X.ncols())] for i in range(X.nrows())])
        finally:
            flint.ctx.prec = old
    return plain_kyp_check(*case.sys, Pg)


def _bucket(cond: float) -> str:
    for lim, name in ((1.0 + 1e-9, "1 (given)"), (1e2, "(1, 1e2]"), (1e4, "(1e2, 1e4]"), (1e6, "(1e4, 1e6]")):
        if cond <= lim:
            return name
    return "> 1e6"


def run_given(args) -> None:
    from lmispr.certify import certify_spr

    cases = corpus(args.size)
    print(f"# {len(cases)} cases ({args.size})")
    rows: dict = defaultdict(lambda: defaultdict(int))
    rows_c: dict = defaultdict(lambda: defaultdict(int))        # by the corpus similarity's condition
    for c in cases:
        t = time.perf_counter()
        r = certify_spr(c.sys)
        dt = time.perf_counter() - t
        if r.verdict.value != "certified":
            continue
        cond = float(r.evidence.get("similarity_condition", 1.0)) if r.working is not None else 1.0
        b = _bucket(cond)
        chk = plain_kyp_check(*c.sys, r.P)
        tr = r.working is None or bool(r.evidence.get("certificate_transfers", False))
        bc = _bucket(float(c.meta.get("cond", 1.0)))
        mapped = _mapped_certificate(c, False) if chk.ok is not True else None
        for rr, key in ((rows, b), (rows_c, bc)):
            rr[key]["certified"] += 1
            rr[key]["plain"] += int(chk.ok is True)
            rr[key]["unresolved"] += int(chk.ok is None)
            rr[key]["fails"] += int(chk.ok is False)
            rr[key]["transfers"] += int(tr)
            rr[key]["plain_transfers"] += int(chk.ok is True and tr)
            if mapped is not None:
                rr[key]["mapped"] += 1
                rr[key]["mapped_pass"] += int(mapped.ok is True)
        tag = f" lmax={chk.lmax_kyp:.3g}/bound={chk.bound_kyp:.3g}" + (f" {chk.failure}" if chk.failure else "")
        if mapped is not None:
            tag += f" mapped_exact_P={mapped.ok} (lmax {mapped.lmax_kyp:.3g}, bound {mapped.bound_kyp:.3g})"
        if args.rigorous:
            t2 = time.perf_counter()
            proved = r.verify(rigorous=True)
            for rr, key in ((rows, b), (rows_c, bc)):
                rr[key]["rigorous"] += int(proved is True)
                rr[key]["rigorous_false"] += int(proved is False)
            tag += f" rigorous={proved} ({time.perf_counter() - t2:.2f}s)"
        print(f"{c.name:38s} n={c.n:3d} cond={cond:9.3g} corpus_cond={float(c.meta.get('cond', 1.0)):7.0e} "
              f"plain={chk.ok} transfers={tr}{tag} {dt:.2f}s", flush=True)
    for title, rr in (("working similarity condition (evidence['similarity_condition'])", rows),
                      ("corpus similarity condition (1: given or orthogonal coordinates)", rows_c)):
        print(f"\nby the {title}:")
        print("| similarity condition | certified | plain check passes | below its resolution | fails "
              "| certificate_transfers | passes and transfers | mapped exact P passes |"
              + (" verify(rigorous=True) True | False |" if args.rigorous else ""))
        print("|---|---|---|---|---|---|---|---|" + ("---|---|" if args.rigorous else ""))
        for b in ("1 (given)", "(1, 1e2]", "(1e2, 1e4]", "(1e4, 1e6]", "> 1e6"):
            if b in rr:
                x = rr[b]
                print(f"| {b} | {x['certified']} | {x['plain']} | {x['unresolved']} | {x['fails']} | "
                      f"{x['transfers']} | {x['plain_transfers']} | {x['mapped_pass']} of {x['mapped']} |"
                      + (f" {x['rigorous']} | {x['rigorous_false']} |" if args.rigorous else ""))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    a = sub.add_parser("corpus")
    a.add_argument("--size", choices=("default", "full"), default="full")
    a.add_argument("--methods", nargs="+", default=["auto", "pr", "lmi", "ispassive"])
    a.add_argument("--lmi-max-n", type=int, default=40)
    a.add_argument("--ispassive-max-n", type=int, default=40)
    a.add_argument("--timeout", type=float, default=120.0)
    b = sub.add_parser("timing")
    b.add_argument("--sizes", type=int, nargs="+", default=[20, 50, 100, 200, 1000])
    b.add_argument("--inputs", type=int, default=2)
    b.add_argument("--cond", type=float, default=1e6)
    b.add_argument("--feedthrough", action="store_true")
    b.add_argument("--repeats", type=int, default=3)
    c = sub.add_parser("chain")
    c.add_argument("--masses", type=int, nargs="+", default=[10, 30, 100])
    c.add_argument("--repeats", type=int, default=3)
    g = sub.add_parser("given")
    g.add_argument("--size", choices=("default", "full"), default="full")
    g.add_argument("--rigorous", action="store_true")
    args = ap.parse_args(argv)
    threads = {k: os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, threads {threads}, "
          f"load {os.getloadavg()[0]:.1f}")
    {"corpus": run_corpus, "timing": run_timing, "chain": run_chain, "given": run_given}[args.what](args)


if __name__ == "__main__":
    main()
