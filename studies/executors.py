"""Running many jobs: serially, in ``spawn``-ed worker processes, or on a Dask cluster.

:func:`execute` returns the outcomes in the order of the jobs; a job whose
worker dies (a crashed process, a lost Dask worker) is reported with status
``"error"``, and worker processes run with one BLAS thread each.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time
from typing import Any, Iterator, Sequence

from .jobs import Job, error_outcome, run_job
from .results import JobOutcome

__all__ = ["default_jobs", "execute"]

log = logging.getLogger("studies")


def default_jobs() -> int:
    """The number of usable CPUs (the default of ``--jobs``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def _single_threaded_blas() -> Iterator[None]:
    # Worker processes inherit the environment: one BLAS thread each, so N
    # workers use N cores instead of oversubscribing them. The parent's BLAS
    # is already loaded and unaffected; user settings are respected.
    names = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    added = [n for n in names if n not in os.environ]
    for n in added:
        os.environ[n] = "1"
    try:
        yield
    finally:
        for n in added:
            os.environ.pop(n, None)


def _describe(out: JobOutcome) -> str:
    head = f"{out.plant} / {out.method}: "
    if out.status == "ok":
        J2 = out.J2
        rob = out.robustness or {}
        extra = ""
        if "stable_tip_mass_min" in rob:
            extra = f", stable for tip mass x[{rob['stable_tip_mass_min']:.3g}, {rob['stable_tip_mass_max']:.3g}]"
        elif "error" in rob:
            extra = f", tip-mass sweep failed: {rob['error']}"
        return (f"{head}J2 = {J2:.6g}, order {out.result.get('order')}, {out.verdict}, design "
                f"{out.result.get('seconds', 0.0):.2f} s, job {out.wall_seconds:.2f} s{extra}")
    if out.status == "not-applicable":
        return f"{head}not applicable ({out.message})"
    if out.status == "unavailable":
        return f"{head}unavailable, skipped ({out.message})"
    return f"{head}ERROR after {out.wall_seconds:.2f} s: {out.message}"


def _log_outcome(out: JobOutcome, bar: Any) -> None:
    msg = _describe(out)
    if out.status == "error":
        log.error(msg)
        if out.traceback:
            log.debug("traceback of %s / %s:\n%s", out.plant, out.method, out.traceback)
    else:
        log.info(msg)
    bar.set_postfix_str(f"{out.plant}/{out.method}", refresh=False)
    bar.update(1)


def execute(jobs: Sequence[Job], n_jobs: int = 1, dask_scheduler: Any = None, progress: bool = True
            ) -> list[JobOutcome]:
    """Run ``jobs`` serially, in worker processes or on a Dask cluster.

    Parameters
    ----------
    jobs : sequence of Job
    n_jobs : int
        1 runs in this process; more uses a ``ProcessPoolExecutor`` with
        that many ``spawn``-ed workers (one BLAS thread each).
    dask_scheduler : str or distributed.Client, optional
        A scheduler address (``"tcp://host:8786"``) or a connected client;
        the jobs are then submitted to that cluster and ``n_jobs`` is
        ignored. Needs the ``distributed`` extra, and the workers must be
        able to import ``studies`` and the method modules.
    progress : bool
        Show a tqdm progress bar (on stderr).

    Returns
    -------
    list of JobOutcome
        In the order of ``jobs``. A job whose worker dies (a crashed
        process, a lost Dask worker) is reported with status ``"error"``.
    """
    from tqdm.auto import tqdm

    jobs = list(jobs)
    outcomes: list[JobOutcome | None] = [None] * len(jobs)
    with tqdm(total=len(jobs), desc="lmispr study", unit="job", disable=not progress, file=sys.stderr,
              dynamic_ncols=True) as bar:
        if dask_scheduler is not None:
            _execute_dask(jobs, outcomes, dask_scheduler, bar)
        elif n_jobs <= 1 or len(jobs) <= 1:
            for i, job in enumerate(jobs):
                outcomes[i] = run_job(job)
                _log_outcome(outcomes[i], bar)
        else:
            _execute_processes(jobs, outcomes, int(n_jobs), bar)
    return [o if o is not None else error_outcome(jobs[i], "the job produced no outcome")
            for i, o in enumerate(outcomes)]


def _execute_processes(jobs: list[Job], outcomes: list[JobOutcome | None], n_jobs: int, bar: Any) -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    suspects: list[int] = []
    with _single_threaded_blas(), ProcessPoolExecutor(max_workers=min(n_jobs, len(jobs)), mp_context=ctx) as pool:
        try:
            pool.submit(os.getpid).result()
        except BrokenProcessPool:
            # No worker can start (for example a __main__ read from stdin,
            # which spawn cannot re-import): run the jobs here instead.
            log.warning("worker processes cannot start here; running the %d job(s) in this process", len(jobs))
            for i, job in enumerate(jobs):
                outcomes[i] = run_job(job)
                _log_outcome(outcomes[i], bar)
            return
        futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                outcomes[i] = fut.result()
            except BrokenProcessPool:
                suspects.append(i)
                continue
            except Exception as exc:  # noqa: BLE001 - e.g. an outcome that failed to unpickle
                outcomes[i] = error_outcome(jobs[i], f"{type(exc).__name__}: {exc}")
            _log_outcome(outcomes[i], bar)
    if suspects:
        # A worker died and took the pool down: we do not know which job
        # killed it, so rerun each unfinished job alone in a fresh process.
        log.warning("a worker process died; rerunning %d unfinished job(s) one by one in fresh processes",
                    len(suspects))
        for i in sorted(suspects):
            t0 = time.perf_counter()
            try:
                with _single_threaded_blas(), ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
                    outcomes[i] = pool.submit(run_job, jobs[i]).result()
            except BrokenProcessPool:
                outcomes[i] = error_outcome(jobs[i], "the worker process died (crash or out of memory)",
                                             time.perf_counter() - t0)
            _log_outcome(outcomes[i], bar)


def _execute_dask(jobs: list[Job], outcomes: list[JobOutcome | None], scheduler: Any, bar: Any) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise RuntimeError("--dask-scheduler needs dask.distributed: pip install 'lmispr[distributed]'") from exc
    own = not isinstance(scheduler, Client)
    client = Client(scheduler) if own else scheduler
    try:
        token = f"{os.getpid()}-{time.time_ns()}"
        futures = {client.submit(run_job, job, pure=False, key=f"lmispr-{job.key}-{token}"): i
                   for i, job in enumerate(jobs)}
        for fut in as_completed(list(futures)):
            i = futures[fut]
            try:
                outcomes[i] = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker (KilledWorker) and the like
                outcomes[i] = error_outcome(jobs[i], f"dask: {type(exc).__name__}: {exc}")
            _log_outcome(outcomes[i], bar)
    finally:
        if own:
            client.close()
