"""The study's per-job time limit holds inside C code: serially, with ``--jobs 2`` and on Dask.

``design_blocks_in_c`` stands for an interior-point solver stuck in its C
loop: it blocks ``SIGALRM`` in its thread (as a C extension that never returns
to the interpreter effectively does: a Python signal handler runs only when
the C call returns) and then sleeps for an hour inside libc's ``sleep``. The
old ``SIGALRM`` limit cannot stop it; the study must kill its process and go
on. The fakes are module-level functions so that child processes import them
by their dotted path.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import time

import numpy as np
import pytest

from lmispr.design.result import make_result
from studies.child import run_job_in_child, run_job_limited
from studies.jobs import Job
from studies.registry import default_registry
from studies.run import run_study


def design_blocks_in_c(plant, *, quick=False, seed=0):
    """Sleep for an hour in C with SIGALRM blocked (a C solver that never returns to Python)."""
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    libc.sleep(3600)
    raise AssertionError("not reached")


def design_rate(plant, *, quick=False, seed=0):
    """A first-order SPR rate feedback 5 / (s + 10) on every channel."""
    m = plant.m
    return make_result("rate", plant, (-10.0 * np.eye(m), np.eye(m), 5.0 * np.eye(m)), None, family="baseline")


def design_exits(plant, *, quick=False, seed=0):
    os._exit(7)


def _registry():
    reg = default_registry()
    reg.register_method("blocks-in-c", design_blocks_in_c, family="baseline")
    reg.register_method("rate", design_rate, family="baseline")
    reg.register_method("exits", design_exits, family="baseline")
    return reg


def _check(res, limit, started):
    v = dict(zip(res.ranking["method"], res.ranking["verdict"]))
    assert v["blocks-in-c"] == "error" and v["rate"] == "certified" and v["h2-optimal"] == "refuted"
    hung = next(o for o in res.outcomes if o.method == "blocks-in-c")
    assert f"timed out after {limit:g} s" in hung.message and "killed" in hung.message
    assert limit * 0.9 < hung.wall_seconds < limit + 30
    assert time.perf_counter() - started < 120


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_job_blocked_in_c_is_killed_at_the_time_limit(tmp_path, jobs):
    t0 = time.perf_counter()
    res = run_study(["beam1"], ["h2-optimal", "blocks-in-c", "rate"], tmp_path, quick=True, jobs=jobs,
                    registry=_registry(), figures=False, progress=False, nonlinear=False, timeout=3.0)
    _check(res, 3.0, t0)
    assert "timed out" in (tmp_path / "report.md").read_text()


def test_a_job_blocked_in_c_is_killed_on_a_dask_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    t0 = time.perf_counter()
    # Worker processes (daemonic): each job runs in a ``python -m studies.child`` subprocess.
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None) as cl:
        res = run_study(["beam1"], ["h2-optimal", "blocks-in-c", "rate"], tmp_path, quick=True,
                        dask_scheduler=cl.scheduler_address, registry=_registry(), figures=False, progress=False,
                        nonlinear=False, timeout=20.0)
    _check(res, 20.0, t0)


def test_child_outcomes_equal_in_process_outcomes():
    reg = _registry()
    job = Job(reg.plants["beam2"], reg.methods["h2-optimal"], quick=True)
    here = run_job_limited(job)                       # no time limit: in this process
    there = run_job_in_child(Job(job.plant, job.method, quick=True, timeout=300.0))
    assert here.worker.endswith(f":{os.getpid()}") and not there.worker.endswith(f":{os.getpid()}")
    assert here.status == there.status == "ok"
    for key in ("Ac", "Bc", "Cc", "J2", "verdict", "order"):
        assert here.result[key] == there.result[key]


def test_a_child_that_dies_is_an_error_row():
    reg = _registry()
    out = run_job_in_child(Job(reg.plants["beam1"], reg.methods["exits"], timeout=300.0))
    assert out.status == "error" and "worker process died (exit code 7" in out.message
