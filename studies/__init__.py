"""The comparative-study harness of lmispr: ``lmispr study`` and ``lmispr certify``.

Layers, from the bottom (a module imports only the ones above it in this list):

* :mod:`studies.registry` -- the method x plant registry (lazy dotted paths);
* :mod:`studies.results` -- ``JobOutcome``, ``StudyResult``, the ranking columns, the JSON helpers;
* :mod:`studies.robustness` -- the tip-mass sweep, ``stability_interval``, ``closed_loop_h2``;
* :mod:`studies.jobs` -- one (plant, method) job and its time limit;
* :mod:`studies.executors` -- running the jobs serially, in processes or on Dask;
* :mod:`studies.ranking` -- the ranking table;
* :mod:`studies.report` -- JSON, CSV and Markdown outputs and ``report.md``;
* :mod:`studies.figures` -- the figures;
* :mod:`studies.nonlinear` -- the two-link designs on the nonlinear arm;
* :mod:`studies.run` -- the whole study, :func:`run_study`;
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
