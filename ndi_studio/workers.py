"""A second process for a job's independent work: the machine's other core (issue 31).

NDI Studio's planner is Python (cvxpy, numpy on small arrays): threads would share one
interpreter lock. A :class:`WorkerPool` runs ``python -m ndi_studio.workers`` children,
started when the job first has work for them; a segment's planning or a refinement is
sent as a pickle over the child's stdin and its result comes back the same way, so a
multi-segment part's segments are planned half here, half there
(:func:`~ndi_studio.edgefit.planner.plan_segments`). Each task is a pure function of its
arguments, so the plan is byte-identical to the serial one; what a task logs is sent
back and logged in the job's process, and its exception is raised there.

A plain child process, not ``multiprocessing``: no ``fork`` of a process whose OpenMP
(Open3D) or BLAS threads have run (a forked child may hang in them), no re-import of
the caller's ``__main__``, no resource-tracker process outliving the job. The child
ignores Ctrl-C (the job stops it) and ends when its input ends; it writes its answers
on a descriptor of its own, so what the libraries print never mixes with them.

Sizes: ``cores`` is how many cores a job may use; 0 means every core of the machine,
1 means no worker process (the batch, which runs parts side by side, gives its parts 1).
"""

from __future__ import annotations

import logging
import os
import pickle
import queue
import struct
import subprocess
import sys
import threading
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


def _send(f, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    f.write(struct.pack("<Q", len(data)))
    f.write(data)
    f.flush()


def _receive(f) -> Any:
    head = f.read(8)
    if len(head) < 8:
        raise EOFError("the worker's pipe closed")
    (n,) = struct.unpack("<Q", head)
    data = f.read(n)
    if len(data) < n:
        raise EOFError("the worker's pipe closed mid-message")
    return pickle.loads(data)


def _serve() -> int:
    """The worker child: run each task read from stdin, answer on the descriptor that
    was stdout (stdout itself now goes to stderr: the libraries' prints), until the end
    of input."""
    import signal

    import ndi_studio  # noqa: F401  (defers Open3D's add-ons: ndi_studio.open3d_import)

    signal.signal(signal.SIGINT, signal.SIG_IGN)          # the job stops its workers
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    inp = sys.stdin.buffer
    for name in sys.argv[2:]:                              # what the tasks will need, loaded now
        __import__(name)
    while True:
        try:
            fn, args, kwargs = _receive(inp)
        except EOFError:
            return 0
        try:
            answer = (True,) + _run_logged(fn, args, kwargs)
        except BaseException as e:                         # sent to the job, raised there
            try:
                pickle.dumps(e)
            except Exception:
                e = RuntimeError(f"{type(e).__name__}: {e}")
            answer = (False, e, [])
        _send(answers, answer)


class _Worker:
    """One child and the thread that feeds it its tasks one at a time (a request is
    sent only once the previous answer is read: neither side ever blocks on a full pipe)."""

    def __init__(self, modules: tuple[str, ...]):
        self.proc = subprocess.Popen([sys.executable, "-m", "ndi_studio.workers", "--serve", *modules],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.jobs: "queue.Queue[Task | None]" = queue.Queue()
        self.busy = 0                                   # tasks sent and not answered (under _lock)
        self._lock = threading.Lock()
        self.thread = threading.Thread(target=self._feed, name="ndi-worker-feed", daemon=True)
        self.thread.start()

    def _feed(self) -> None:
        while True:
            task = self.jobs.get()
            if task is None:
                return
            try:
                _send(self.proc.stdin, (task.fn, task.args, task.kwargs))
                task._answer = _receive(self.proc.stdout)
            except (OSError, EOFError, ValueError) as e:
                task._answer = (False, RuntimeError(f"the worker process ended ({e})"), [])
            with self._lock:
                self.busy -= 1
            task._done.set()

    def take(self, task: "Task") -> None:
        with self._lock:
            self.busy += 1
        self.jobs.put(task)

    def stop(self) -> None:
        self.jobs.put(None)
        try:
            if self.busy:
                raise OSError("busy")
            self.proc.stdin.close()                       # the child ends at the end of its input
            self.proc.wait(timeout=5)
        except (OSError, ValueError, subprocess.TimeoutExpired):
            self.proc.kill()
            self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout):
            try:
                f.close()
            except OSError:
                pass


class WorkerPool:
    """``processes`` worker processes, started now and importing ``modules``; tasks go
    to the least busy one."""

    def __init__(self, processes: int = 1, modules: tuple[str, ...] = ("ndi_studio.edgefit.planner",)):
        self.processes = max(1, int(processes))
        self._workers = [_Worker(tuple(modules)) for _ in range(self.processes)]

    def submit(self, fn: Callable, *args: Any, **kwargs: Any) -> "Task":
        """Run ``fn(*args, **kwargs)`` (a module-level function; picklable arguments) in a worker."""
        task = Task(fn, args, kwargs)
        min(self._workers, key=lambda w: w.busy).take(task)
        return task

    def close(self) -> None:
        """Stop the workers now: a job that ends has used what it waited for, and a job
        that stops (an error, Ctrl-C) does not wait for the rest."""
        for w in self._workers:
            w.stop()


class Task:
    """A task sent to a worker; :meth:`result` waits for it, logs what it logged, and
    returns its value or raises its exception."""

    def __init__(self, fn: Callable, args: tuple, kwargs: dict):
        self.fn, self.args, self.kwargs = fn, args, kwargs
        self._done = threading.Event()
        self._answer: tuple | None = None

    def result(self) -> Any:
        self._done.wait()
        ok, value, records = self._answer
        for r in records:
            logging.getLogger(r.name).handle(r)
        if not ok:
            raise value
        return value


def start_workers(cores: int | None = 0) -> WorkerPool | None:
    """A pool of ``cores_for(cores) - 1`` workers (None for one core, or when it cannot start)."""
    n = cores_for(cores) - 1
    if n < 1:
        return None
    try:
        return WorkerPool(n)
    except OSError as e:                                    # no process can be started: plan serially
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


if __name__ == "__main__":  # a worker child of WorkerPool
    sys.exit(_serve() if sys.argv[1:2] == ["--serve"] else 2)
