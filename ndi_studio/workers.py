"""A second process for a job's independent work: the machine's other core (issue 31).

NDI Studio's planner is Python (cvxpy, numpy on small arrays): threads would share one
interpreter lock. :class:`WorkerPool` is a ``ProcessPoolExecutor`` of freshly started
(``spawn``) processes that import the planner while the job cleans and meshes the scan,
so a multi-segment part's segments are planned half here, half there
(:func:`~ndi_studio.edgefit.planner.plan_segments`). Each task is a pure function of
its arguments, so the plan is byte-identical to the serial one; what a task logs is
sent back and logged in the job's process.

``spawn``, not ``fork``: a forked child of a process whose OpenMP (Open3D) or BLAS
thread pools have run may hang in them.

Sizes: ``cores`` is how many cores a job may use; 0 means every core of the machine,
1 means no worker process (the batch, which runs parts side by side, gives its parts 1).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any, Callable

log = logging.getLogger(__name__)


def cores_for(cores: int | None) -> int:
    """The cores a job uses for ``cores`` (0 or None: the machine's)."""
    if not cores:
        return max(1, os.cpu_count() or 1)
    return max(1, int(cores))


class _Records(logging.Handler):
    """Collects a task's log records (their messages formatted), to re-log in the job."""

    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        record.msg, record.args = record.getMessage(), None
        record.exc_info = record.exc_text = None
        self.records.append(record)


def _run_logged(fn: Callable, args: tuple, kwargs: dict) -> tuple[Any, list[logging.LogRecord]]:
    """In a worker: ``fn(*args, **kwargs)`` and the log records it made (INFO and up)."""
    root = logging.getLogger()
    handler = _Records()
    old = root.level
    root.addHandler(handler)
    root.setLevel(min(old, logging.INFO) if old else logging.INFO)
    try:
        return fn(*args, **kwargs), handler.records
    finally:
        root.removeHandler(handler)
        root.setLevel(old)


#: in a worker process only: what its tasks built once for the job (see :func:`memo`)
_MEMO: dict[str, Any] = {}


def memo(key: str, build: Callable[[], Any], keep: int = 2) -> Any:
    """In a worker: ``build()`` once per ``key`` (a content digest) for the tasks of one
    job — e.g. the water-column test on all segments together, which every segment's
    task needs; the ``keep`` latest are kept. (In the job's own process nothing calls it.)"""
    if key not in _MEMO:
        while len(_MEMO) >= keep:
            _MEMO.pop(next(iter(_MEMO)))
        _MEMO[key] = build()
    return _MEMO[key]


def _warm(modules: tuple[str, ...]) -> int:
    """In a worker: import what its tasks will need, while the job works."""
    import importlib

    import ndi_studio  # noqa: F401  (defers Open3D's add-ons: ndi_studio.open3d_import)

    for m in modules:
        importlib.import_module(m)
    return os.getpid()


class WorkerPool:
    """``processes`` worker processes, started now and importing ``modules``."""

    def __init__(self, processes: int = 1, modules: tuple[str, ...] = ("ndi_studio.edgefit.planner",)):
        self.processes = max(1, int(processes))
        self._pool = ProcessPoolExecutor(max_workers=self.processes, mp_context=multiprocessing.get_context("spawn"))
        self._warming = [self._pool.submit(_warm, tuple(modules)) for _ in range(self.processes)]

    def submit(self, fn: Callable, *args: Any, **kwargs: Any) -> "Task":
        """Run ``fn(*args, **kwargs)`` (a module-level function; picklable arguments) in a worker."""
        return Task(self._pool.submit(_run_logged, fn, args, kwargs))

    def close(self) -> None:
        """Stop the workers now: a job that ends has used what it waited for, and a job
        that stops (an error, Ctrl-C) does not wait for the rest."""
        procs = list((getattr(self._pool, "_processes", None) or {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)


class Task:
    """A task sent to a worker; :meth:`result` waits for it, logs what it logged, and
    returns its value or raises its exception."""

    def __init__(self, future: Future):
        self._future = future

    def result(self) -> Any:
        value, records = self._future.result()
        for r in records:
            logging.getLogger(r.name).handle(r)
        return value


def start_workers(cores: int | None = 0) -> WorkerPool | None:
    """A pool of ``cores_for(cores) - 1`` workers (None for one core, or when it cannot start)."""
    n = cores_for(cores) - 1
    if n < 1:
        return None
    try:
        return WorkerPool(n)
    except (OSError, ValueError) as e:                      # no process can be started: plan serially
        log.debug("no worker process: %s", e)
        return None


class Workers:
    """A job's workers, started when the job first has work for them (:meth:`pool`):
    a part of one segment and no second pass count never starts them — starting a
    Python with the planner takes a core for about 2.5 s, which cleaning and meshing,
    whose neighbour searches use both cores, would otherwise have (measured: started
    with every job, the 200k-point airfoil took 4 % longer)."""

    def __init__(self, cores: int | None = 0):
        self.cores = cores
        self._pool: WorkerPool | None = None
        self._tried = False

    @property
    def started(self) -> WorkerPool | None:
        """The pool if it is running, without starting it."""
        return self._pool

    def pool(self) -> WorkerPool | None:
        """The pool, started now if it was not (None with one core)."""
        if not self._tried:
            self._tried = True
            self._pool = start_workers(self.cores)
        return self._pool

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None
