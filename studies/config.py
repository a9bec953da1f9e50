"""The TOML configuration of a study: ``lmispr study --config study.toml``.

A configuration names the plants (registered ids with their constructor
arguments, or plant files), the methods with their options, the tip-mass
sweep and the run settings; every table and key is optional::

    [study]
    out = "results"        # relative to the current directory; --out overrides it
    quick = false
    seed = 0
    jobs = 2               # worker processes (default: the usable CPUs); --jobs overrides it
    timeout = 600          # per-job wall-time limit in s; 0 for none
    figures = true
    nonlinear = true       # the two-link designs on the nonlinear arm

    [robustness]           # the tip-mass sweep on the manipulators
    f_min = 0.1
    f_max = 10.0
    n_grid = 41
    rtol = 1e-3

    [[plants]]
    id = "single-link"                   # a registered id (lmispr list), ...
    [[plants]]
    id = "single-link"
    name = "single-link-light"           # the name in the outputs (optional)
    args = { tip_mass_factor = 0.5 }     # constructor arguments
    [[plants]]
    file = "my_beam.json"                # ... or a plant file (.json, .npz, .mat), relative to this file

    [[methods]]
    id = "h2-optimal"
    [[methods]]
    id = "paper-ritz"
    options = { n_max = 3 }              # keyword arguments of the design function

Without ``[[plants]]`` (``[[methods]]``) the study runs every registered
plant (method). Ids accept the forms of :meth:`studies.registry.Registry.plant`
(``single-link-10``, ``single-link:n_modes=4``). A plant read from a file has
no constructor, so the tip-mass sweep skips it (the report says so).
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping

from .jobs import DEFAULT_TIMEOUT
from .registry import REGISTRY, MethodSpec, PlantSpec, Registry, check_keywords, freeze
from .robustness import RobustnessSettings

__all__ = ["SHIPPED_CONFIGS", "ConfigError", "StudyConfig", "load_config", "shipped_config"]

#: The example configurations installed with the package (``lmispr study --config NAME``).
SHIPPED_CONFIGS = {
    "default": "the default study: every registered plant and method (what `lmispr study` runs)",
    "user-plant": "a user's beam from a plant file, next to beam1 and a single link with four modes",
}

_KEYS = {
    "": {"study", "robustness", "plants", "methods"},
    "study": {"out", "quick", "seed", "jobs", "timeout", "figures", "nonlinear"},
    "robustness": {"f_min", "f_max", "n_grid", "rtol"},
    "plants": {"id", "file", "name", "args"},
    "methods": {"id", "options"},
}


class ConfigError(ValueError):
    """A configuration file that cannot be used; the message names the file and the entry."""


@dataclass(frozen=True)
class StudyConfig:
    """A study configuration read by :func:`load_config`.

    Attributes
    ----------
    path : pathlib.Path
        The configuration file.
    registry : Registry
        The registry with the configured plants and methods added.
    plants, methods : tuple of str or None
        The ids to run (None: every registered one).
    out : str
        The output directory.
    quick, seed, jobs, timeout, figures, nonlinear
        As in :func:`studies.run.run_study` (``timeout`` None: no limit).
    robustness : RobustnessSettings or None
        The tip-mass grid (None: the default, or the coarse one when quick).
    """

    path: Path
    registry: Registry
    plants: tuple[str, ...] | None
    methods: tuple[str, ...] | None
    out: str = "results"
    quick: bool = False
    seed: int = 0
    jobs: int | None = None
    timeout: float | None = DEFAULT_TIMEOUT
    figures: bool = True
    nonlinear: bool = True
    robustness: RobustnessSettings | None = None

    def run_arguments(self) -> dict[str, Any]:
        """The keyword arguments of :func:`studies.run.run_study` for this configuration."""
        return dict(plants=None if self.plants is None else list(self.plants),
                    methods=None if self.methods is None else list(self.methods), out=self.out,
                    quick=self.quick, jobs=self.jobs, seed=self.seed, registry=self.registry,
                    robustness=self.robustness, figures=self.figures, nonlinear=self.nonlinear,
                    timeout=self.timeout)


def shipped_config(name: str) -> Path:
    """The path of an example configuration installed with the package.

    Examples
    --------
    >>> shipped_config("default").name
    'default.toml'
    """
    if name not in SHIPPED_CONFIGS:
        raise ConfigError(f"no shipped configuration {name!r}; shipped: {', '.join(SHIPPED_CONFIGS)}")
    return Path(__file__).resolve().parent / "configs" / f"{name}.toml"


def _check_keys(path: Path, where: str, table: Any, allowed: set[str]) -> Mapping[str, Any]:
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path}: {where or 'the file'} must be a table, found {type(table).__name__}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(f"{path}: unknown key {unknown[0]!r} in {where or 'the top level'}; "
                          f"expected {', '.join(sorted(allowed))}")
    return table


def _typed(path: Path, where: str, value: Any, kind: type | tuple[type, ...], what: str) -> Any:
    if isinstance(value, bool) and kind is not bool:
        raise ConfigError(f"{path}: {where} must be {what}, found {value!r}")
    if not isinstance(value, kind):
        raise ConfigError(f"{path}: {where} must be {what}, found {value!r}")
    return value


def _plant_entry(path: Path, i: int, entry: Any, reg: Registry) -> PlantSpec:
    where = f"plants[{i}]"
    entry = _check_keys(path, where, entry, _KEYS["plants"])
    name = entry.get("name")
    if name is not None:
        _typed(path, f"{where}.name", name, str, "a string")
        if not name or "/" in name or "__" in name:
            raise ConfigError(f"{path}: {where}.name must be a non-empty name without '/' or '__', found {name!r}")
    if ("id" in entry) == ("file" in entry):
        raise ConfigError(f"{path}: {where} must have exactly one of 'id' (a registered plant) and 'file'")
    args = entry.get("args", {})
    _typed(path, f"{where}.args", args, Mapping, "a table of constructor arguments")
    try:
        if "file" in entry:
            if args:
                raise ConfigError(f"{path}: {where}: a plant file takes no 'args'")
            f = Path(_typed(path, f"{where}.file", entry["file"], str, "a path"))
            return reg.plant_from_file(f if f.is_absolute() else path.parent / f, name)
        return reg.plant(_typed(path, f"{where}.id", entry["id"], str, "a plant id"), name, **args)
    except ConfigError:
        raise
    except (KeyError, ValueError, TypeError, OSError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        raise ConfigError(f"{path}: {where}: {msg}") from None


def _method_entry(path: Path, i: int, entry: Any, reg: Registry) -> MethodSpec:
    where = f"methods[{i}]"
    entry = _check_keys(path, where, entry, _KEYS["methods"])
    if "id" not in entry:
        raise ConfigError(f"{path}: {where} has no 'id'")
    mid = _typed(path, f"{where}.id", entry["id"], str, "a method id")
    if mid not in reg.methods:
        raise ConfigError(f"{path}: {where}: unknown method {mid!r}; registered: {', '.join(reg.methods)}")
    options = _typed(path, f"{where}.options", entry.get("options", {}), Mapping, "a table of options")
    spec = reg.methods[mid]
    if not options:
        return spec
    try:
        check_keywords(spec, options, f"{where}")
    except ValueError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    kwargs = {**dict(spec.kwargs), **{k: freeze(v) for k, v in options.items()}}
    return replace(spec, kwargs=tuple(sorted(kwargs.items())))


def _study_table(path: Path, s: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in ("quick", "figures", "nonlinear"):
        if key in s:
            out[key] = _typed(path, f"study.{key}", s[key], bool, "true or false")
    if "out" in s:
        out["out"] = _typed(path, "study.out", s["out"], str, "a directory")
    if "seed" in s:
        out["seed"] = _typed(path, "study.seed", s["seed"], int, "an integer")
    if "jobs" in s:
        jobs = _typed(path, "study.jobs", s["jobs"], int, "a positive integer")
        if jobs < 1:
            raise ConfigError(f"{path}: study.jobs must be a positive integer, found {jobs}")
        out["jobs"] = jobs
    if "timeout" in s:
        t = _typed(path, "study.timeout", s["timeout"], (int, float), "a number of seconds (0 for none)")
        if not (math.isfinite(t) and t >= 0):
            raise ConfigError(f"{path}: study.timeout must be >= 0 seconds (0 for none), found {t}")
        out["timeout"] = float(t) if t > 0 else None
    return out


def load_config(path: str | os.PathLike[str], registry: Registry | None = None) -> StudyConfig:
    """Read a study configuration (TOML, read with :mod:`tomllib`).

    Parameters
    ----------
    path : path
        The ``.toml`` file, or the name of a shipped example
        (:data:`SHIPPED_CONFIGS`: ``"default"``, ``"user-plant"``).
    registry : Registry, optional
        The registry the ids refer to (default :data:`studies.registry.REGISTRY`);
        it is copied, not changed.

    Returns
    -------
    StudyConfig

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ConfigError
        On invalid TOML, an unknown key or id, a wrong type, or a plant
        file that cannot be read; the message names the file and the entry.

    Examples
    --------
    >>> cfg = load_config("default")
    >>> cfg.plants, cfg.methods, cfg.out
    (None, None, 'results')
    >>> cfg = load_config("user-plant")
    >>> cfg.plants
    ('my-beam', 'beam1', 'single-link-4')
    >>> cfg.registry.plants["my-beam"].tip_mass_note.startswith("tip-mass sweep skipped")
    True
    """
    p = Path(path)
    if not p.suffix and str(path) in SHIPPED_CONFIGS and not p.exists():
        p = shipped_config(str(path))
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such configuration file")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: invalid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: is not a UTF-8 text file ({exc.reason})") from None
    _check_keys(p, "", data, _KEYS[""])
    reg = (registry if registry is not None else REGISTRY).copy()
    settings = _study_table(p, _check_keys(p, "[study]", data.get("study", {}), _KEYS["study"]))
    rob = None
    if "robustness" in data:
        r = _check_keys(p, "[robustness]", data["robustness"], _KEYS["robustness"])
        try:
            rob = RobustnessSettings(**r)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{p}: [robustness]: {exc}") from None
    plants = methods = None
    if "plants" in data:
        entries = _typed(p, "plants", data["plants"], list, "an array of tables ([[plants]])")
        specs = [_plant_entry(p, i, e, reg) for i, e in enumerate(entries)]
        plants = _add(p, "plant", specs, reg.plants)
    if "methods" in data:
        entries = _typed(p, "methods", data["methods"], list, "an array of tables ([[methods]])")
        specs = [_method_entry(p, i, e, reg) for i, e in enumerate(entries)]
        methods = _add(p, "method", specs, reg.methods)
    return StudyConfig(path=p, registry=reg, plants=plants, methods=methods, robustness=rob, **settings)


def _add(path: Path, kind: str, specs: list[Any], table: dict[str, Any]) -> tuple[str, ...]:
    """Put the configured specifications into the registry copy; their names in order."""
    names: list[str] = []
    for spec in specs:
        if spec.name in names:
            raise ConfigError(f"{path}: the {kind} {spec.name!r} is listed twice; give one of them a 'name'"
                              if kind == "plant" else f"{path}: the method {spec.name!r} is listed twice")
        names.append(spec.name)
        table.pop(spec.name, None)       # re-inserted: the study's tables follow the configured order
        table[spec.name] = spec
    if not names:
        raise ConfigError(f"{path}: the [[{kind}s]] list is empty")
    return tuple(names)
