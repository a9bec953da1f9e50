"""The ``lmispr`` console script.

Sub-commands::

    lmispr study [--plants P ...] [--methods M ...] [--out results/] [--quick]
                 [--jobs N] [--dask-scheduler ADDRESS] [--seed S]
    lmispr certify results/controllers/<plant>__<method>.json [--rtol 1e-6]
    lmispr list

``python -m studies [options]`` is ``lmispr study [options]``; it also
accepts the sub-commands (``python -m studies certify FILE``).

Exit codes: ``study`` returns 0 when the study ran (failed jobs are reported
in the ranking with verdict ``error``; ``--strict`` makes them exit 1);
``certify`` returns 0 only when the controller is CERTIFIED SPR, the
certificate passes its independent check, and the stored J2 matches the one
recomputed from the plant file, and 1 otherwise; usage errors return 2.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path
from typing import Any, Sequence

__all__ = ["build_parser", "main", "main_module", "certify_file"]

_SUBCOMMANDS = ("study", "certify", "list")


class _TqdmHandler(logging.Handler):
    """Log lines that do not break the progress bar."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            from tqdm import tqdm

            tqdm.write(self.format(record), file=sys.stderr)
        except Exception:  # noqa: BLE001 - logging must never raise
            self.handleError(record)


def _names(values: Sequence[str] | None) -> list[str] | None:
    if not values:
        return None
    out: list[str] = []
    for v in values:
        out += [x.strip() for x in v.split(",") if x.strip()]
    return out


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, found {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, found {v}")
    return v


def _timeout(text: str) -> float | None:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds (0 for none), found {text!r}") from None
    if not (v >= 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a number of seconds >= 0 (0 for none), found {v}")
    return v


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, found {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive number, found {v}")
    return v


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lmispr``.

    Examples
    --------
    >>> a = build_parser().parse_args(["study", "--plants", "beam1,beam2", "--quick", "--jobs", "2"])
    >>> a.command, a.plants, a.quick, a.jobs
    ('study', ['beam1,beam2'], True, 2)
    """
    from .registry import REGISTRY

    p = argparse.ArgumentParser(prog="lmispr", description="Design and certification of strictly positive real "
                                "(SPR) controllers for flexible robots and structures.")
    sub = p.add_subparsers(dest="command", metavar="{study,certify,list}")

    s = sub.add_parser("study", help="rank every registered method on every plant",
                       description="Run the comparative study: every registered design method on every plant, "
                       "ranked by closed-loop J2, with SPR certificates, tip-mass robustness, tables, figures "
                       "and report.md. Methods whose code is not available yet are skipped with a log line.")
    s.add_argument("--plants", nargs="+", metavar="PLANT",
                   help=f"plant ids (space- or comma-separated; default all: {', '.join(REGISTRY.plants)})")
    s.add_argument("--methods", nargs="+", metavar="METHOD",
                   help=f"method ids (default all registered: {', '.join(REGISTRY.methods)})")
    s.add_argument("--out", default="results", metavar="DIR", help="output directory (default: results)")
    s.add_argument("--quick", action="store_true",
                   help="fewer optimiser starts and a coarser tip-mass grid (the CI setting)")
    s.add_argument("--jobs", type=_positive_int, default=None, metavar="N",
                   help="worker processes (default: the number of usable CPUs; 1 runs in this process)")
    s.add_argument("--dask-scheduler", default=None, metavar="ADDRESS",
                   help="run the jobs on a dask.distributed scheduler, e.g. tcp://host:8786 "
                   "(needs the 'distributed' extra)")
    s.add_argument("--seed", type=int, default=0, metavar="S", help="random seed passed to every method (default 0)")
    s.add_argument("--no-figures", action="store_true", help="skip figures/*.png")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--no-nonlinear", action="store_true",
                   help="skip the nonlinear two-link tracking simulations (nonlinear.csv)")
    s.add_argument("--timeout", type=_timeout, default=None, metavar="SECONDS",
                   help="per-job wall-time limit; a job over it becomes an error row "
                   "(default studies.jobs.DEFAULT_TIMEOUT, 600 s; 0 for none)")
    s.add_argument("--strict", action="store_true", help="exit with 1 if any job failed")
    s.add_argument("-v", "--verbose", action="store_true", help="debug logging (tracebacks on the console)")
    s.add_argument("-q", "--quiet", action="store_true", help="warnings and errors only")

    c = sub.add_parser("certify", help="re-check one controllers/<plant>__<method>.json",
                       description="Re-certify a study controller file: run certify_spr on its (Ac, Bc, Cc), "
                       "print the verdict and margins, and recompute J2 on the plant file "
                       "(default: ../plants/<plant>.json next to the controllers/ folder).")
    c.add_argument("file", metavar="FILE", help="a controllers/<plant>__<method>.json file")
    c.add_argument("--plant", default=None, metavar="PLANT_JSON", help="the plant file (default: from FILE)")
    c.add_argument("--rtol", type=_positive_float, default=1e-6,
                   help="relative tolerance of the J2 comparison (default 1e-6)")

    sub.add_parser("list", help="list the registered plants and methods and whether they are available")
    p.set_defaults(_parsers={"study": s, "certify": c})
    return p


def _setup_logging(verbose: bool, quiet: bool) -> None:
    log = logging.getLogger("studies")
    for h in list(log.handlers):
        if isinstance(h, _TqdmHandler):
            log.removeHandler(h)
    h = _TqdmHandler()
    h.setLevel(logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO)
    h.setFormatter(logging.Formatter("%(levelname)s %(message)s" if verbose else "%(message)s"))
    log.addHandler(h)
    log.propagate = False


def _cmd_study(args: argparse.Namespace, parser: argparse.ArgumentParser, argv: Sequence[str]) -> int:
    from .registry import REGISTRY
    from .run import run_study

    plants, methods = _names(args.plants), _names(args.methods)
    for kind, names, table in (("plant", plants, REGISTRY.plants), ("method", methods, REGISTRY.methods)):
        unknown = [n for n in names or () if n not in table]
        if unknown:
            parser.error(f"unknown {kind}(s) {', '.join(unknown)}; registered: {', '.join(table)}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        parser.error(f"--out {out} exists and is not a directory")
    _setup_logging(args.verbose, args.quiet)
    try:
        res = run_study(plants, methods, out, quick=args.quick, jobs=args.jobs, dask_scheduler=args.dask_scheduler,
                        seed=args.seed, figures=not args.no_figures, progress=not args.no_progress,
                        nonlinear=not args.no_nonlinear, command="lmispr " + " ".join(argv),
                        **({} if args.timeout is None else {"timeout": args.timeout or None}))
    except (ValueError, RuntimeError) as exc:
        print(f"lmispr study: error: {exc}", file=sys.stderr)
        return 1
    n_err = int((res.ranking["verdict"] == "error").sum())
    print(f"study finished in {res.wall_seconds:.1f} s: {len(res.ranking)} ranked row(s), {n_err} error(s); "
          f"see {out / 'report.md'}")
    return 1 if (args.strict and n_err) else 0


def certify_file(path: str | Path, plant_file: str | Path | None = None, rtol: float = 1e-6,
                 stream: Any = None) -> int:
    """Re-check one study controller file; the body of ``lmispr certify``.

    Parameters
    ----------
    path : path
        ``controllers/<plant>__<method>.json``.
    plant_file : path, optional
        The plant JSON (default: the file's ``plant_file`` entry,
        ``../plants/<plant>.json``, relative to ``path``).
    rtol : float
        Relative tolerance for the stored against the recomputed J2.
    stream : file, optional
        Where to print (default stdout).

    Returns
    -------
    int
        0 if the controller is certified (and passes the certificate's
        independent ``verify()``) and J2 matches, 1 otherwise.

    Raises
    ------
    FileNotFoundError, ValueError
        If a file is missing or malformed.
    """
    import numpy as np

    import lmispr
    from lmispr.plant import GeneralizedPlant

    out = stream if stream is not None else sys.stdout
    path = Path(path)
    with open(path, encoding="utf-8") as fh:
        try:
            rec = json.load(fh)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path} is not valid JSON: {exc}") from None
    missing = [k for k in ("Ac", "Bc", "Cc", "J2") if k not in rec]
    if missing:
        raise ValueError(f"{path} is not a controller file: missing the keys {missing}")
    if plant_file is None:
        rel = rec.get("plant_file") or f"../plants/{rec.get('plant') or path.stem.split('__')[0]}.json"
        plant_file = (path.parent / rel).resolve()
    plant_file = Path(plant_file)
    with open(plant_file, encoding="utf-8") as fh:
        plant = GeneralizedPlant.from_dict(json.load(fh))
    m, p = plant.m, plant.p
    nc = int(rec.get("order", len(rec["Ac"])))
    Ac = np.asarray(rec["Ac"], float).reshape(nc, nc)
    Bc = np.asarray(rec["Bc"], float).reshape(nc, p)
    Cc = np.asarray(rec["Cc"], float).reshape(m, nc)
    Kp = rec.get("Kp")

    print(f"controller: {path}", file=out)
    print(f"  method {rec.get('method', '?')}, plant {plant.name} ({plant_file}), order {nc}", file=out)
    J2 = lmispr.h2_norm(plant, (Ac, Bc, Cc), Kp)
    stored = rec["J2"]
    stored = math.inf if stored is None else float(stored)
    if math.isinf(J2) or math.isinf(stored):
        j_ok = math.isinf(J2) and math.isinf(stored)
    else:
        j_ok = math.isclose(J2, stored, rel_tol=rtol, abs_tol=0.0)
    print(f"  J2 recomputed {J2:.10g}, stored {stored:.10g}: {'match' if j_ok else 'MISMATCH'} (rtol {rtol:g})",
          file=out)

    certified = False
    try:
        from lmispr.certify import certify_spr
    except ImportError as exc:
        print(f"  certification unavailable in this build ({exc}): not certified", file=out)
    else:
        cert = certify_spr((Ac, Bc, Cc))
        verdict = str(getattr(cert.verdict, "value", cert.verdict))
        solver = getattr(cert, "solver", None)
        solver = solver.get("name") if isinstance(solver, dict) else solver
        print(f"  verdict: {verdict} (method {getattr(cert, 'method', '?')}, solver {solver}); "
              f"stored verdict: {rec.get('verdict', '?')}", file=out)
        reason = (getattr(cert, "evidence", None) or {}).get("reason") if verdict != "certified" else None
        if reason:
            print(f"  reason: {reason}", file=out)
        margins = getattr(cert, "margins", None)
        if isinstance(margins, dict) and margins:
            print("  margins: " + ", ".join(f"{k} = {v:.4g}" if isinstance(v, (int, float)) else f"{k} = {v}"
                                           for k, v in margins.items()), file=out)
        elif margins and not isinstance(margins, dict):
            print(f"  margins: {margins}", file=out)
        certified = verdict == "certified"
        if certified:
            try:
                ok = bool(cert.verify())
            except Exception as exc:  # noqa: BLE001
                ok = False
                print(f"  independent check raised {type(exc).__name__}: {exc}", file=out)
            print(f"  independent numpy check of the certificate: {'passed' if ok else 'FAILED'}", file=out)
            certified = ok
    status = 0 if (certified and j_ok) else 1
    print(f"  result: {'OK' if status == 0 else 'FAILED'} (certified: {'yes' if certified else 'no'}, "
          f"J2 {'matches' if j_ok else 'does not match'})", file=out)
    return status


def _cmd_certify(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    f = Path(args.file)
    if not f.is_file():
        parser.error(f"no such controller file: {f}")
    try:
        return certify_file(f, args.plant, args.rtol)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        # A malformed file is a usage error (2), not a failed certification (1).
        what = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc)
        print(f"lmispr certify: error: {f}: {what}", file=sys.stderr)
        return 2


def _cmd_list() -> int:
    from .registry import REGISTRY

    ok_p, bad_p = REGISTRY.available_plants()
    ok_m, bad_m = REGISTRY.available_methods()
    print("plants:")
    for spec in REGISTRY.plants.values():
        state = "available" if spec.name not in bad_p else f"unavailable ({bad_p[spec.name]})"
        print(f"  {spec.name:<20} {state}")
    print("methods:")
    for spec in REGISTRY.methods.values():
        state = "available" if spec.name not in bad_m else f"unavailable ({bad_m[spec.name]})"
        print(f"  {spec.name:<20} {spec.family:<9} {state}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lmispr`` console script; returns the exit code.

    Examples
    --------
    >>> main(["--help"])  # doctest: +SKIP
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "study":
        return _cmd_study(args, args._parsers["study"], argv)
    if args.command == "certify":
        return _cmd_certify(args, args._parsers["certify"])
    if args.command == "list":
        return _cmd_list()
    parser.print_help()
    return 0


def main_module(argv: Sequence[str] | None = None) -> int:
    """``python -m studies``: the study by default, or any sub-command.

    Examples
    --------
    >>> main_module(["list"])  # doctest: +SKIP
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in _SUBCOMMANDS and argv[0] not in ("-h", "--help")):
        argv = ["study"] + argv
    return main(argv)
