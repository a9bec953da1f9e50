"""``lmispr design PLANT --method M``: one controller for one plant, certified and written in the study's format.

``PLANT`` is a registered id with its constructor arguments
(``single-link:n_modes=4,mu=0.6``, ``beam1-50``; see
:meth:`studies.registry.Registry.plant`) or a plant file (the study's
``plants/<plant>.json``, or a ``.npz`` / ``.mat`` file with ``A, B1, B2, C1,
D12, C2, D21`` and optionally ``Cp``). The design runs as one study job
(:func:`studies.jobs.run_job`: the method, its certificate and the
certificate's independent re-check), and the H2-optimal reference is
designed as well for ``J2 / J2_H2``. The controller file is the study's
``controllers/<plant>__<method>.json`` (or ``.mat``); its ``plant_file``
points to the plant (the given file, or ``<out>.plant.json`` written next to
it), so ``lmispr certify <out>`` re-checks the certificate and J2.

Exit codes: those of ``lmispr certify`` for the design's verdict (0
certified, 1 refuted, 3 inconclusive or not checked), 2 bad input (an
unknown plant or method, a bad option, a method that does not apply to the
plant) and 4 when the method failed.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Mapping, TextIO

from lmispr.io import FORMATS, save_controller, save_plant

from .jobs import Job, run_job
from .recheck import exit_code
from .registry import REGISTRY, MethodSpec, PlantSpec, Registry, check_keywords, freeze
from .report import controller_record
from .results import REFERENCE_METHOD, JobOutcome

__all__ = ["EXIT_METHOD_FAILED", "RESERVED_OPTIONS", "BadDesignInput", "design_one", "method_with_options",
           "plant_spec"]

#: The exit code of ``lmispr design`` when the method raised or timed out.
EXIT_METHOD_FAILED = 4
#: Keywords set by the study itself, not by ``--set``: the quick mode, the seed, and certification
#: (every design is certified).
RESERVED_OPTIONS = ("quick", "seed", "certify")


class BadDesignInput(ValueError):
    """An unknown plant or method, a bad option, or a method that does not apply (exit code 2)."""


def plant_spec(text: str, registry: Registry | None = None) -> PlantSpec:
    """The plant of ``lmispr design PLANT``: a file when ``text`` ends in .json, .npz or .mat, else an id.

    Examples
    --------
    >>> plant_spec("single-link-4").kwargs
    (('n_modes', 4),)
    """
    reg = registry if registry is not None else REGISTRY
    if Path(text).suffix.lower() in FORMATS:
        return reg.plant_from_file(text)
    try:
        return reg.plant(text)
    except KeyError as exc:
        raise BadDesignInput(exc.args[0]) from None


def method_with_options(name: str, options: Mapping[str, Any], registry: Registry | None = None) -> MethodSpec:
    """The registered method ``name`` with extra keyword arguments (checked against its signature).

    Examples
    --------
    >>> method_with_options("paper-ritz", {"n_max": 2}).kwargs
    (('n_max', 2),)
    """
    reg = registry if registry is not None else REGISTRY
    if name not in reg.methods:
        raise BadDesignInput(f"unknown method {name!r}; registered: {', '.join(reg.methods)}")
    spec = reg.methods[name]
    bad = [k for k in options if k in RESERVED_OPTIONS]
    if bad:
        raise BadDesignInput(f"--set {bad[0]}=...: {bad[0]} is not a method option here"
                             + (" (use --quick / --seed)" if bad[0] != "certify" else " (every design is certified)"))
    if not options:
        return spec
    check_keywords(spec, options, f"method {name}")
    kwargs = {**dict(spec.kwargs), **{k: freeze(v) for k, v in options.items()}}
    return replace(spec, kwargs=tuple(sorted(kwargs.items())))


def _write(out: Path, outcome: JobOutcome, spec: PlantSpec, plant: Any) -> list[Path]:
    """The controller file, and the plant file next to it when the plant came from a constructor."""
    rec = controller_record(outcome)
    written = []
    if spec.source_file is not None:
        plant_file = Path(os.path.relpath(spec.source_file, out.parent.resolve())).as_posix()
    else:
        p = save_plant(out.with_name(f"{out.stem}.plant.json"), plant)
        written.append(p)
        plant_file = p.name
    rec["plant_file"] = plant_file
    rec["plant_constructor"] = spec.constructor_call
    return [save_controller(out, rec)] + written


def design_one(plant: str, method: str, out: str | os.PathLike[str], options: Mapping[str, Any] | None = None, *,
               quick: bool = False, seed: int = 0, timeout: float | None = None, reference: bool = True,
               registry: Registry | None = None, stream: TextIO | None = None) -> int:
    """Design, certify and write one controller; the body of ``lmispr design``.

    Parameters
    ----------
    plant : str
        A plant id with arguments, or a plant file (see :func:`plant_spec`).
    method : str
        A registered method id.
    out : path
        The controller file (``.json`` or ``.mat``).
    options : mapping, optional
        Keyword arguments of the design function (``--set key=value``).
    quick, seed, timeout
        As in the study (``timeout`` in s, None for none).
    reference : bool
        Also design the H2-optimal controller, for ``J2 / J2_H2``.
    registry : Registry, optional
    stream : file, optional
        Where to print (default stdout).

    Returns
    -------
    int
        The exit code (see the module docstring).

    Raises
    ------
    BadDesignInput, FileNotFoundError, lmispr.io.FileFormatError, ValueError
        Bad input (exit code 2 in the CLI).

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as d, open(os.devnull, "w") as quiet:
    ...     code = design_one("beam1", "first-order-rate", os.path.join(d, "g.json"), stream=quiet)
    ...     sorted(os.listdir(d))
    ['g.json', 'g.plant.json']
    >>> code
    0
    """
    stream = stream if stream is not None else sys.stdout
    out = Path(out)
    if out.suffix.lower() not in (".json", ".mat"):
        raise BadDesignInput(f"--out {out}: the controller file must end in .json or .mat")
    pspec = plant_spec(plant, registry)
    mspec = method_with_options(method, dict(options or {}), registry)
    model = pspec.build()
    outcome = run_job(Job(pspec, mspec, bool(quick), int(seed), None, model=model, timeout=timeout))
    if outcome.status == "not-applicable":
        raise BadDesignInput(f"method {method} does not apply to plant {pspec.name}: {outcome.message}")
    if outcome.status != "ok":
        print(f"{pspec.name} / {method}: the design failed after {outcome.wall_seconds:.2f} s: {outcome.message}",
              file=stream)
        return EXIT_METHOD_FAILED
    ref = math.nan
    if reference and method != REFERENCE_METHOD and REFERENCE_METHOD in (registry or REGISTRY).methods:
        r = run_job(Job(pspec, (registry or REGISTRY).methods[REFERENCE_METHOD], bool(quick), int(seed), None,
                        model=model, timeout=timeout))
        ref = r.J2 if r.status == "ok" else math.nan
    elif method == REFERENCE_METHOD:
        ref = outcome.J2
    files = _write(out, outcome, pspec, model)
    rec = outcome.result or {}
    ratio = outcome.J2 / ref if math.isfinite(ref) and ref > 0 else math.nan
    print(f"{pspec.name} / {method}: J2 = {outcome.J2:.6g}, J2 / J2_H2 = "
          + (f"{ratio:.5g} (J2_H2 = {ref:.6g})" if math.isfinite(ratio) else "n/a")
          + f", order {rec.get('order')}, verdict {outcome.verdict}, {float(rec.get('seconds', 0.0)):.3g} s "
          f"(job {outcome.wall_seconds:.3g} s)", file=stream)
    print("wrote " + ", ".join(str(f) for f in files), file=stream)
    return exit_code(outcome.verdict)
