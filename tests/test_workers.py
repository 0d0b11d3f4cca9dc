"""The job's worker process (``ndi_studio.workers``): segments planned there and the
one-pass-fewer plan refined there give byte for byte what the job's own process gives,
with the planner's messages logged in the job's process."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from ndi_studio.edgefit.planner import plan_segments
from ndi_studio.planio import dumps_plan
from ndi_studio.refine.chain import RefineParams, refine_plan, refine_plan_task
from ndi_studio.surface.topology import mesh_arrays
from ndi_studio.types import ProbeSpec
from ndi_studio.workers import CORES_ENV, WorkerPool, available_cores, cores_for, start_workers
from tests.helpers.refine_kit import grid_mesh

PROBE = ProbeSpec()


def _text(plan) -> str:
    return dumps_plan(plan)


@pytest.fixture(scope="module")
def pool():
    p = WorkerPool(1)
    yield p
    p.close()


@pytest.fixture(scope="module")
def three_strips():
    """Three strips side by side (seams between them), of different sizes."""
    return [grid_mesh(0.0, 120.0, 0.0, 40.0, h=1.0), grid_mesh(0.0, 90.0, 40.0, 75.0, h=1.0),
            grid_mesh(0.0, 60.0, 75.0, 100.0, h=1.0)]


def test_segments_planned_in_a_worker_give_the_same_plan(pool, three_strips, caplog):
    with caplog.at_level(logging.WARNING):
        serial = plan_segments(three_strips, PROBE)
        said_serial = sorted(r.getMessage() for r in caplog.records if r.name.startswith("ndi_studio"))
    caplog.clear()
    timings: dict = {}
    with caplog.at_level(logging.WARNING):
        parallel = plan_segments(three_strips, PROBE, timings=timings, pool=pool)
        said_parallel = sorted(r.getMessage() for r in caplog.records if r.name.startswith("ndi_studio"))
    assert _text(parallel) == _text(serial)
    assert said_parallel == said_serial
    assert timings and all(v >= 0 for v in timings.values())


def test_one_segment_with_its_second_edge_fitted_in_a_worker_is_the_same_plan(pool, three_strips):
    assert _text(plan_segments(three_strips[:1], PROBE, pool=pool)) == _text(plan_segments(three_strips[:1], PROBE))


def test_a_refinement_in_a_worker_gives_the_same_plan(pool, three_strips):
    raw = plan_segments(three_strips[:2], PROBE)
    prm = RefineParams()
    here, rep_here = refine_plan(raw, three_strips[:2], PROBE, prm)
    arrays = {k: mesh_arrays(m) for k, m in enumerate(three_strips[:2])}
    there, rep_there = pool.submit(refine_plan_task, raw, arrays, PROBE, prm, None).result()
    assert _text(there) == _text(here)
    assert rep_there.totals() == rep_here.totals()


def test_a_worker_error_reaches_the_job(pool):
    from ndi_studio.errors import NdiError

    with pytest.raises(NdiError):
        pool.submit(plan_segments, [], PROBE).result()


def test_cores(monkeypatch):
    monkeypatch.delenv(CORES_ENV, raising=False)
    n = available_cores()
    assert cores_for(1) == 1 and cores_for(3) == min(3, n) and cores_for(0) == n >= 1
    assert start_workers(1) is None


def test_the_environment_sets_the_default_cores(monkeypatch):
    """NDI_STUDIO_CORES is the default of --cores (the suite sets 1: xdist already runs a
    job per core); an explicit count still wins, and a value that is no count is ignored."""
    n = available_cores()
    monkeypatch.setenv(CORES_ENV, "1")
    assert cores_for(0) == cores_for(None) == 1 and cores_for(2) == min(2, n)
    monkeypatch.setenv(CORES_ENV, "100000")
    assert cores_for(0) == n
    for junk in ("0", "-3", "two", ""):
        monkeypatch.setenv(CORES_ENV, junk)
        assert cores_for(0) == n, junk


def test_more_cores_than_there_are_is_capped_to_them():
    assert cores_for(100_000) == available_cores()          # not 100,000 processes (issue 38: 342 started)
    if hasattr(os, "sched_getaffinity"):
        assert available_cores() == len(os.sched_getaffinity(0))


def test_an_argument_that_cannot_be_sent_is_raised_in_the_job(pool):
    with pytest.raises(Exception):
        pool.submit(len, lambda: 0).result()               # a lambda does not pickle: raised, no hang


def test_a_lost_worker_s_tasks_are_run_here_with_a_warning(three_strips, caplog):
    """kill -9 of a worker mid-task: its task, and the ones after it, run in this
    process — the same plan, a warning, no error."""
    raw = plan_segments(three_strips[:2], PROBE)
    prm = RefineParams()
    here = _text(refine_plan(raw, three_strips[:2], PROBE, prm)[0])
    arrays = {k: mesh_arrays(m) for k, m in enumerate(three_strips[:2])}
    p = WorkerPool(1)
    try:
        task = p.submit(refine_plan_task, raw, arrays, PROBE, prm, None)
        os.kill(p.pids[0], signal.SIGKILL)
        with caplog.at_level(logging.WARNING):
            assert _text(task.result()[0]) == here
            assert _text(p.submit(refine_plan_task, raw, arrays, PROBE, prm, None).result()[0]) == here
        lost = [r.getMessage() for r in caplog.records if "worker process" in r.getMessage()]
        assert lost and "signal 9" in lost[0] and "run in the job's process" in lost[0], lost
    finally:
        p.close()


def test_workers_die_with_a_killed_job(tmp_path):
    """kill -9 of the process that started the workers: none survives it (issue 38:
    342 did), even busy ones, which never see the end of their input."""
    code = ("import sys, time; from ndi_studio.workers import WorkerPool; p = WorkerPool(3); "
            "[p.submit(time.sleep, 120) for _ in range(3)]; print(*p.pids, flush=True); time.sleep(120)")
    job = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(x) for x in job.stdout.readline().split()]
        assert len(pids) == 3
        job.kill()
        job.wait()
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and [q for q in pids if _running(q)]:
            time.sleep(0.1)
        assert not [q for q in pids if _running(q)]
    finally:
        job.kill()


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie."""
    try:
        stat = open(f"/proc/{pid}/stat").read()
    except OSError:
        return False
    return stat[stat.rfind(")") + 2:][:1] not in ("Z", "X")


def test_a_job_stopped_while_its_workers_start_stops_them(monkeypatch):
    """An interrupt while the pool starts its workers (SIGTERM during the 90 s that
    342 took) stops the ones started: none is left behind."""
    started = []
    real = subprocess.Popen

    def start(*args, **kwargs):
        if len(started) == 2:
            raise KeyboardInterrupt
        started.append(real(*args, **kwargs))
        return started[-1]

    monkeypatch.setattr(subprocess, "Popen", start)
    with pytest.raises(KeyboardInterrupt):
        WorkerPool(4)
    assert len(started) == 2 and all(p.poll() is not None for p in started)


def test_negative_cores_is_refused(tmp_path, capsys):
    from ndi_studio.cli import main

    assert main(["plan", str(tmp_path / "scan.ply"), "--out", str(tmp_path / "out"), "--cores", "-1"]) == 2
    assert "--cores -1" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_job_starts_its_workers_only_when_it_has_work_for_them():
    from ndi_studio.workers import Workers

    w = Workers(1)
    assert w.started is None and w.pool() is None            # one core: never
    w = Workers(2)
    assert w.started is None                                  # not until asked
    try:
        p = w.pool()
        assert p is not None and w.started is p and w.pool() is p
        assert p.submit(cores_for, 1).result() == 1
    finally:
        w.close()
    assert w.started is None


def test_a_stopped_job_does_not_wait_for_its_workers():
    """A job that is stopped (SIGTERM, an error) kills its workers at once: each idle
    one used to get 5 s to leave, one after the other (20 s for 7 still importing)."""
    p = WorkerPool(3)
    t0 = time.monotonic()
    p.close(grace=False)
    assert time.monotonic() - t0 < 2.0
    assert not [q for q in p.pids if _running(q)]
