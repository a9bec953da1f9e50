"""The comparative-study harness of lmispr: ``lmispr study``, ``lmispr certify`` and ``lmispr design``.

Layers, from the bottom (a module imports only the ones above it in this list):

* :mod:`studies.registry` -- the method x plant registry (lazy dotted paths), parameterized plant
  ids (``single-link:n_modes=4``, ``beam1-50``) and plant files;
* :mod:`studies.results` -- ``JobOutcome``, ``StudyResult`` and the ranking columns;
* :mod:`studies.robustness` -- the tip-mass sweep, ``stability_interval``, ``closed_loop_h2``;
* :mod:`studies.jobs` -- one (plant, method) job and its time limit;
* :mod:`studies.config` -- the TOML study configuration (``lmispr study --config``);
* :mod:`studies.executors` -- running the jobs serially, in processes or on Dask;
* :mod:`studies.ranking` -- the ranking table;
* :mod:`studies.report` -- JSON, CSV and Markdown outputs and ``report.md``;
* :mod:`studies.figures` -- the figures;
* :mod:`studies.nonlinear` -- the two-link designs on the nonlinear arm;
* :mod:`studies.run` -- the whole study, :func:`run_study`;
* :mod:`studies.recheck` -- ``lmispr certify FILE``: any LTI system in a file, its summary and exit code;
* :mod:`studies.one_design` -- ``lmispr design PLANT --method M``: one controller for one plant;
* :mod:`studies.cli` -- the ``lmispr`` console script.

The harness imports :mod:`lmispr` and :mod:`baselines`; nothing imports it.
"""

from .registry import REGISTRY as REGISTRY
from .registry import Registry as Registry
from .registry import default_registry as default_registry
from .results import RANKING_COLUMNS as RANKING_COLUMNS
from .results import StudyResult as StudyResult
from .run import run_study as run_study

__all__ = ["RANKING_COLUMNS", "REGISTRY", "Registry", "StudyResult", "default_registry", "run_study"]
