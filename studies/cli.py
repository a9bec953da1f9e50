"""The ``lmispr`` console script.

Sub-commands::

    lmispr study [--config study.toml] [--plants P ...] [--methods M ...] [--out results/] [--quick]
                 [--jobs N] [--dask-scheduler ADDRESS] [--seed S] [--timeout S] [--resume]
    lmispr certify FILE [--pr] [--method M] [--json OUT] [--plant PLANT_FILE] [--rtol 1e-6]
    lmispr design PLANT --method M [--set key=value ...] --out controller.json [--quick] [--seed S]
    lmispr list

``python -m studies [options]`` is ``lmispr study [options]``; it also
accepts the sub-commands (``python -m studies certify FILE``).

A plant is a registered id (``lmispr list``), an id with constructor
arguments (``single-link:n_modes=4,mu=0.6``, ``beam1-50``) or a plant file
(``.json``, ``.npz``, ``.mat``); see :mod:`lmispr.io` for the file formats.

Exit codes: ``study`` returns 0 when the study ran (failed jobs are reported
in the ranking with verdict ``error``; ``--strict`` makes them, and the
failures of the steps after the jobs, exit 1), 2 on a bad command line or
configuration, and ``128 + signal`` (130, 143) when SIGINT or SIGTERM
stopped it (partial outputs written; finish with ``--resume``). ``certify`` returns 0 certified,
1 refuted, 3 inconclusive and 2 bad input (:mod:`studies.recheck`);
``design`` the same for its design's verdict, and 4 when the method failed
(:mod:`studies.one_design`). A file that cannot be read is bad input (2, the
message names the file) in every command; an unexpected exception (a bug)
exits with 5, never with 1.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path
from typing import Sequence

import lmispr
from lmispr.io import FileFormatError

from .recheck import EXIT_BAD_INPUT, certify_file

__all__ = ["EXIT_INTERNAL_ERROR", "build_parser", "main", "main_module", "certify_file"]

#: The exit code of an unexpected exception (a bug): never 1, which means "refuted".
EXIT_INTERNAL_ERROR = 5

_SUBCOMMANDS = ("study", "certify", "design", "list")


class _TqdmHandler(logging.Handler):
    """Log lines that do not break the progress bar."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            from tqdm import tqdm

            tqdm.write(self.format(record), file=sys.stderr)
        except Exception:  # noqa: BLE001 - logging must never raise
            self.handleError(record)


def _names(values: Sequence[str] | None) -> list[str] | None:
    """Space- or comma-separated ids; ``key=value`` pieces after an ``id:`` stay with it.

    Examples
    --------
    >>> _names(["beam1,single-link:n_modes=4,mu=0.6", "beam2"])
    ['beam1', 'single-link:n_modes=4,mu=0.6', 'beam2']
    """
    if not values:
        return None
    out: list[str] = []
    for v in values:
        open_args = False
        for x in (x.strip() for x in v.split(",")):
            if not x:
                continue
            if open_args and "=" in x and ":" not in x.partition("=")[0]:
                out[-1] += "," + x
                continue
            out.append(x)
            open_args = ":" in x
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


def _assignment(text: str) -> tuple[str, object]:
    from .registry import parse_assignments

    try:
        ((k, v),) = parse_assignments(text).items()
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return k, v


def _study_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from .registry import REGISTRY

    s = sub.add_parser("study", help="rank every registered method on every plant",
                       description="Run the comparative study: every registered design method on every plant, "
                       "ranked by closed-loop J2, with SPR certificates, tip-mass robustness, tables, figures "
                       "and report.md. Methods whose code is not available yet are skipped with a log line.")
    s.add_argument("--config", default=None, metavar="TOML",
                   help="a study configuration (plants, methods and their options, robustness, output, jobs, "
                   "time limit); a path, or a shipped example: default, user-plant. The options below override it")
    s.add_argument("--plants", nargs="+", metavar="PLANT",
                   help=f"plant ids (space- or comma-separated; default all: {', '.join(REGISTRY.plants)}); "
                   "an id may carry arguments (single-link:n_modes=4,mu=0.6, beam1-50) or be a plant file")
    s.add_argument("--methods", nargs="+", metavar="METHOD",
                   help=f"method ids (default all registered: {', '.join(REGISTRY.methods)})")
    s.add_argument("--out", default=None, metavar="DIR", help="output directory (default: results)")
    s.add_argument("--quick", action="store_true",
                   help="fewer optimiser starts and a coarser tip-mass grid (the CI setting)")
    s.add_argument("--jobs", type=_positive_int, default=None, metavar="N",
                   help="worker processes (default: the number of usable CPUs; 1 runs in this process)")
    s.add_argument("--dask-scheduler", default=None, metavar="ADDRESS",
                   help="run the jobs on a dask.distributed scheduler, e.g. tcp://host:8786 "
                   "(needs the 'distributed' extra)")
    s.add_argument("--seed", type=int, default=None, metavar="S", help="random seed passed to every method (default 0)")
    s.add_argument("--no-figures", action="store_true", help="skip figures/*.png")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--no-nonlinear", action="store_true",
                   help="skip the nonlinear two-link tracking simulations (nonlinear.csv)")
    s.add_argument("--no-digital", action="store_true",
                   help="skip the digital implementation and passivity-index step (sampled.csv, indices.csv)")
    s.add_argument("--timeout", type=_timeout, default=None, metavar="SECONDS",
                   help="per-job wall-time limit; a job over it becomes an error row "
                   "(default studies.jobs.DEFAULT_TIMEOUT, 1800 s; 0 for none)")
    s.add_argument("--resume", action="store_true",
                   help="keep the finished jobs of an earlier run into the same --out (OUT/jobs/<key>.json, "
                   "matched by plant, method, options, seed and package versions) and run only the rest")
    s.add_argument("--strict", action="store_true",
                   help="exit with 1 if any job, or any step after the jobs (nonlinear, digital), failed")
    s.add_argument("-v", "--verbose", action="store_true", help="debug logging (tracebacks on the console)")
    s.add_argument("-q", "--quiet", action="store_true", help="warnings and errors only")
    return s


def _certify_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    c = sub.add_parser("certify", help="certify the LTI system in a file (JSON, .npz, .mat)",
                       description="Certify (or refute) strict positive realness of the LTI system in FILE: "
                       "A, B, C, D (D optional, zero when absent) and an optional dt, in JSON, NumPy .npz or "
                       "MATLAB .mat (variables or one struct); a study or `lmispr design` controller file "
                       "(Ac, Bc, Cc: its stored J2 is also recomputed on its plant file); or a plant file "
                       "(its control channel u -> y). Exit codes: 0 certified, 1 refuted, 3 inconclusive, "
                       "2 bad input.")
    c.add_argument("file", metavar="FILE", help="a .json, .npz or .mat file")
    c.add_argument("--pr", action="store_true", help="positive realness (certify_pr) instead of SPR")
    from lmispr.certify import METHODS

    c.add_argument("--method", default="auto", choices=METHODS,
                   help="the certifier's method (default auto)")
    c.add_argument("--json", default=None, metavar="OUT", help="write the certificate (Certificate.to_dict) to OUT")
    c.add_argument("--plant", default=None, metavar="PLANT_FILE",
                   help="a controller's plant file, for the J2 re-check (default: from FILE)")
    c.add_argument("--rtol", type=_positive_float, default=1e-6,
                   help="relative tolerance of the J2 comparison (default 1e-6)")
    return c


def _design_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    d = sub.add_parser("design", help="design one SPR controller for one plant",
                       description="Design one controller with METHOD for PLANT (a registered id with "
                       "arguments, e.g. single-link:n_modes=4,mu=0.6 or beam1-50, or a plant file .json/.npz/.mat "
                       "with A, B1, B2, C1, D12, C2, D21[, Cp]), certify it, and write it in the study's "
                       "controller format (re-check it with `lmispr certify OUT`). Prints J2, J2/J2_H2, the order, "
                       "the verdict and the seconds. Exit codes: 0 certified, 1 refuted, 3 inconclusive, "
                       "2 bad input, 4 the method failed.")
    d.add_argument("plant", metavar="PLANT", help="a plant id with optional arguments, or a plant file")
    d.add_argument("--method", required=True, metavar="M", help="a method id (lmispr list)")
    d.add_argument("--set", dest="options", action="append", type=_assignment, default=[], metavar="KEY=VALUE",
                   help="a keyword argument of the design function (repeatable; values are TOML literals)")
    d.add_argument("--out", required=True, metavar="FILE", help="the controller file (.json or .mat)")
    d.add_argument("--quick", action="store_true", help="fewer optimiser starts")
    d.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    d.add_argument("--timeout", type=_timeout, default=0.0, metavar="SECONDS",
                   help="wall-time limit of the design (default 0: none)")
    d.add_argument("--no-reference", action="store_true", help="skip the H2-optimal reference (no J2/J2_H2)")
    d.add_argument("--static-correction", choices=("auto", "on", "off"), default=None,
                   help="second-order model files only: append the static correction of the truncated modes to "
                   "the modal design model (default auto: when the truncated modes carry more than 0.2%% of the "
                   "static compliance at the actuators)")
    return d


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lmispr``.

    Examples
    --------
    >>> a = build_parser().parse_args(["study", "--plants", "beam1,beam2", "--quick", "--jobs", "2"])
    >>> a.command, a.plants, a.quick, a.jobs
    ('study', ['beam1,beam2'], True, 2)
    >>> build_parser().parse_args(["design", "beam1", "--method", "paper-ritz", "--set", "n_max=2",
    ...                            "--out", "g.json"]).options
    [('n_max', 2)]
    """
    p = argparse.ArgumentParser(prog="lmispr", description="Design and certification of strictly positive real "
                                "(SPR) controllers for flexible robots and structures.")
    p.add_argument("--version", action="version", version=f"%(prog)s {lmispr.__version__}")
    sub = p.add_subparsers(dest="command", metavar="{study,certify,design,list}")
    parsers = {"study": _study_parser(sub), "certify": _certify_parser(sub), "design": _design_parser(sub)}
    sub.add_parser("list", help="list the registered plants and methods, the id syntax and the shipped configurations")
    p.set_defaults(_parsers=parsers)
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


def _study_selection(args: argparse.Namespace, parser: argparse.ArgumentParser):
    """The registry, plant ids, method ids and settings of ``lmispr study`` (config, then the options)."""
    from lmispr.io import FORMATS

    from .config import ConfigError, load_config
    from .registry import REGISTRY, Unavailable

    settings: dict = {}
    reg = REGISTRY.copy()
    plants = methods = None
    if args.config is not None:
        try:
            cfg = load_config(args.config)
        except (OSError, ConfigError, Unavailable) as exc:
            parser.error(f"--config: {exc}")
        settings = cfg.run_arguments()
        reg, plants, methods = settings.pop("registry"), settings.pop("plants"), settings.pop("methods")
    if args.plants:
        plants, unknown = [], []
        for text in _names(args.plants):
            try:
                spec = (reg.plants[text] if text in reg.plants else reg.plant_from_file(text)
                        if Path(text).suffix.lower() in FORMATS else reg.plant(text))
            except KeyError:
                unknown.append(text)
                continue
            except (OSError, ValueError, Unavailable) as exc:
                parser.error(f"--plants {text}: {exc}")
            reg.plants[spec.name] = spec
            plants.append(spec.name)
        if unknown:
            parser.error(f"unknown plant(s) {', '.join(unknown)}; registered: {', '.join(REGISTRY.plants)} "
                         f"(ids take arguments as single-link:n_modes=4 or beam1-50)")
    if args.methods:
        methods = _names(args.methods)
        unknown = [n for n in methods if n not in reg.methods]
        if unknown:
            parser.error(f"unknown method(s) {', '.join(unknown)}; registered: {', '.join(reg.methods)}")
    for key, value in (("out", args.out), ("jobs", args.jobs), ("seed", args.seed)):
        if value is not None:
            settings[key] = value
    if args.timeout is not None:
        settings["timeout"] = args.timeout or None
    if args.quick:
        settings["quick"] = True
    if args.no_figures:
        settings["figures"] = False
    if args.no_nonlinear:
        settings["nonlinear"] = False
    if args.no_digital:
        settings["digital"] = False
    settings.setdefault("out", "results")
    return reg, plants, methods, settings


def _cmd_study(args: argparse.Namespace, parser: argparse.ArgumentParser, argv: Sequence[str]) -> int:
    from .run import run_study

    reg, plants, methods, settings = _study_selection(args, parser)
    out = Path(settings["out"])
    if out.exists() and not out.is_dir():
        parser.error(f"--out {out} exists and is not a directory")
    _setup_logging(args.verbose, args.quiet)
    from .checkpoint import StudyInterrupted

    try:
        res = run_study(plants, methods, registry=reg, dask_scheduler=args.dask_scheduler,
                        progress=not args.no_progress, command="lmispr " + " ".join(argv), resume=args.resume,
                        **settings)
    except StudyInterrupted as exc:
        done = len(exc.result.outcomes) if exc.result is not None else 0
        print(f"lmispr study: {exc}: {done} job(s) finished, {len(exc.missing)} missing; partial ranking and "
              f"report in {out}; run the same command with --resume to finish", file=sys.stderr)
        return exc.exit_code
    except (ValueError, RuntimeError) as exc:
        print(f"lmispr study: error: {exc}", file=sys.stderr)
        return 1
    if args.resume:
        s = res.settings
        print(f"resume: kept {s['kept']} of {s['n_jobs_total']} job(s) from {out / 'jobs'}, "
              f"ran {s['n_jobs_total'] - s['kept']}")
    n_err = res.n_errors
    steps = f" ({len(res.step_errors)} in the steps after the jobs)" if res.step_errors else ""
    print(f"study finished in {res.wall_seconds:.1f} s: {len(res.ranking)} ranked row(s), {n_err} error(s){steps}; "
          f"see {out / 'report.md'}")
    return 1 if (args.strict and n_err) else 0


def _bad_input(command: str, exc: BaseException, path: Path | None = None) -> int:
    """Print the problem (naming ``path`` when the message does not) and return exit code 2."""
    what = (exc.args[0] if exc.args else str(exc)) if isinstance(exc, KeyError) else str(exc)
    if path is not None and str(path) not in what:
        what = f"{path}: {what}"
    print(f"lmispr {command}: error: {what}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _cmd_certify(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    f = Path(args.file)
    if not f.is_file():
        parser.error(f"no such file: {f}")
    try:
        fe = _second_order_certify(f, args)
        if fe is not None:
            return fe
        return certify_file(f, args.plant, args.rtol, strict=not args.pr, method=args.method, json_out=args.json)
    except (OSError, ValueError, KeyError, TypeError, NotImplementedError) as exc:
        # A malformed file is a usage error (2), not a failed certification (1). The message of
        # lmispr.io names the file; other errors get its name here.
        return _bad_input("certify", exc, f)


def _cmd_design(args: argparse.Namespace) -> int:
    from .one_design import design_one
    from .registry import Unavailable

    try:
        fe = _second_order_design(args)
        if fe is not None:
            return fe
        if getattr(args, "static_correction", None) is not None:
            raise ValueError(f"--static-correction applies to second-order model files (M, D, K, B) only, not "
                             f"to {args.plant}")
        return design_one(args.plant, args.method, args.out, dict(args.options), quick=args.quick, seed=args.seed,
                          timeout=args.timeout or None, reference=not args.no_reference)
    except (OSError, ValueError, KeyError, TypeError, Unavailable) as exc:
        return _bad_input("design", exc)


def _second_order_certify(f: Path, args: argparse.Namespace) -> int | None:
    """``lmispr certify`` on a second-order model file (M, D, K, B): :mod:`studies.fe_cli`; None for other files."""
    from .fe_cli import certify_second_order_file, is_second_order_path

    if not is_second_order_path(f):
        return None
    return certify_second_order_file(f, strict=not args.pr, json_out=args.json)


def _second_order_design(args: argparse.Namespace) -> int | None:
    """``lmispr design`` on a second-order model file: :mod:`studies.fe_cli`; None for other plants."""
    from .fe_cli import design_second_order_file, is_second_order_path

    if not is_second_order_path(args.plant):
        return None
    sc = {None: "auto", "auto": "auto", "on": True, "off": False}[getattr(args, "static_correction", None)]
    return design_second_order_file(args.plant, args.method, args.out, dict(args.options), quick=args.quick,
                                    seed=args.seed, static_correction=sc)


def _cmd_list() -> int:
    from .config import SHIPPED_CONFIGS, shipped_config
    from .registry import REGISTRY

    ok_p, bad_p = REGISTRY.available_plants()
    ok_m, bad_m = REGISTRY.available_methods()
    print("plants (ID, ID:key=value,..., or ID-N where shown):")
    for spec in REGISTRY.plants.values():
        state = "available" if spec.name not in bad_p else f"unavailable ({bad_p[spec.name]})"
        suffix = f"{spec.name}-N: {spec.suffix_argument} = N" if spec.suffix_argument else ""
        print(f"  {spec.name:<20} {state:<10} {suffix}")
    print("methods:")
    for spec in REGISTRY.methods.values():
        state = "available" if spec.name not in bad_m else f"unavailable ({bad_m[spec.name]})"
        print(f"  {spec.name:<20} {spec.family:<9} {state}")
    print("shipped study configurations (lmispr study --config NAME):")
    for name, what in SHIPPED_CONFIGS.items():
        print(f"  {name:<20} {what} ({shipped_config(name)})")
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
    try:
        return _dispatch(args, parser, argv)
    except FileFormatError as exc:
        # one handler for every command: a file that cannot be read is bad input (2), named, without a traceback
        return _bad_input(args.command or "lmispr", exc, exc.path)
    except KeyboardInterrupt:
        print(f"lmispr {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - never exit 1 ("refuted") on a bug
        import traceback

        print(f"lmispr {args.command}: internal error ({type(exc).__name__}: {exc}); this is a bug in lmispr, "
              f"please report it with the traceback below (exit code {EXIT_INTERNAL_ERROR})", file=sys.stderr)
        traceback.print_exc()
        return EXIT_INTERNAL_ERROR


def _dispatch(args: argparse.Namespace, parser: argparse.ArgumentParser, argv: Sequence[str]) -> int:
    if args.command == "study":
        return _cmd_study(args, args._parsers["study"], argv)
    if args.command == "certify":
        return _cmd_certify(args, args._parsers["certify"])
    if args.command == "design":
        return _cmd_design(args)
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
    if not argv or (argv[0] not in _SUBCOMMANDS and argv[0] not in ("-h", "--help", "--version")):
        argv = ["study"] + argv
    return main(argv)
