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

Sizes: ``cores`` is how many cores a job may use; 0 means every core this process may
run on (its affinity mask), and more than that is capped to it (``--cores 100000``
started 342 workers: load over 280, 14-16 GB); 1 means no worker process (the batch,
which runs parts side by side, gives its parts 1).

A worker dies with the job whatever stops it, ``kill -9`` included
(:func:`ndi_studio.lifeline.die_with_parent`). A worker that is lost (killed, crashed)
loses no work: its tasks are run in the job's process instead, with a warning — each
is a pure function, so the plan is the same bytes.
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
import time
from typing import Any, Callable

log = logging.getLogger(__name__)


def available_cores() -> int:
    """The cores this process may run on: its affinity mask where the system has one
    (a container or ``taskset`` may allow fewer than the machine has), else the machine's."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


#: the environment variable that sets the default of ``--cores`` (a machine shared with
#: other jobs, or a test suite that already runs a job per core)
CORES_ENV = "NDI_STUDIO_CORES"


def default_cores() -> int:
    """The cores a job uses when none are asked for: ``NDI_STUDIO_CORES`` when it holds a
    whole number of 1 or more (capped to :func:`available_cores`), else every available one."""
    n = available_cores()
    text = os.environ.get(CORES_ENV, "").strip()
    if text.isdigit() and int(text) >= 1:
        return min(int(text), n)
    return n


def cores_for(cores: int | None) -> int:
    """The cores a job uses for ``cores`` (0 or None: :func:`default_cores`; more than
    :func:`available_cores`: capped to it)."""
    if not cores:
        return default_cores()
    return max(1, min(int(cores), available_cores()))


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

    from .lifeline import die_with_parent

    die_with_parent(int(sys.argv[2]))                      # first: even a kill -9 of the job ends it
    import ndi_studio  # noqa: F401  (defers Open3D's add-ons: ndi_studio.open3d_import)

    signal.signal(signal.SIGINT, signal.SIG_IGN)          # the job stops its workers
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    inp = sys.stdin.buffer
    for name in sys.argv[3:]:                              # what the tasks will need, loaded now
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


#: how long a worker that ends with the job gets to leave by itself before it is killed, s
GRACE_S = 5.0


class _Worker:
    """One child and the thread that feeds it its tasks one at a time (a request is
    sent only once the previous answer is read: neither side ever blocks on a full pipe).
    Once its pipe breaks the worker is ``lost``: the task it had and every later one
    come back unanswered, to be run in the job's process (:meth:`Task.result`)."""

    def __init__(self, modules: tuple[str, ...]):
        self.proc = subprocess.Popen([sys.executable, "-m", "ndi_studio.workers", "--serve", str(os.getpid()),
                                      *modules], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.jobs: "queue.Queue[Task | None]" = queue.Queue()
        self.busy = 0                                   # tasks sent and not answered (under _lock)
        self.lost = False
        self._lock = threading.Lock()
        self.thread = threading.Thread(target=self._feed, name="ndi-worker-feed", daemon=True)
        self.thread.start()

    def alive(self) -> bool:
        return not self.lost and self.proc.poll() is None

    def _feed(self) -> None:
        while True:
            task = self.jobs.get()
            if task is None:
                return
            try:
                if self.lost:
                    raise EOFError("lost before")
                _send(self.proc.stdin, (task.fn, task.args, task.kwargs))
                task._answer = _receive(self.proc.stdout)
            except (OSError, EOFError, ValueError, pickle.UnpicklingError):
                self.lost = True
                task._answer = (None, f"the worker process (pid {self.proc.pid}) ended ({self._how()})", [])
            except Exception as e:                          # an argument that cannot be pickled (nothing was sent)
                task._answer = (False, e, [])
            with self._lock:
                self.busy -= 1
            task._done.set()

    def _how(self) -> str:
        """How the child ended: its exit status or the signal that killed it."""
        try:
            code = self.proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            return "its pipe closed"
        return f"killed by signal {-code}" if code < 0 else f"exit status {code}"

    def take(self, task: "Task") -> None:
        with self._lock:
            self.busy += 1
        self.jobs.put(task)

    def finish(self, grace: bool) -> None:
        """Stop feeding; ask the child to leave (the end of its input) if it is idle
        and ``grace``, else kill it."""
        self.jobs.put(None)
        try:
            if self.busy or not grace:
                raise OSError("busy")
            self.proc.stdin.close()                       # the child ends at the end of its input
        except (OSError, ValueError):
            self.proc.kill()

    def reap(self, deadline: float) -> None:
        """Wait for the child until ``deadline`` (time.monotonic()), then kill it."""
        try:
            self.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout):
            try:
                f.close()
            except OSError:
                pass


class WorkerPool:
    """``processes`` worker processes, started now and importing ``modules``; tasks go
    to the least busy live one. If starting them is cut short (an error, a signal), the
    ones started are stopped before the exception goes on."""

    def __init__(self, processes: int = 1, modules: tuple[str, ...] = ("ndi_studio.edgefit.planner",)):
        self.processes = max(1, int(processes))
        self._workers: list[_Worker] = []
        try:
            for _ in range(self.processes):
                self._workers.append(_Worker(tuple(modules)))
        except BaseException:
            self.close(grace=False)
            raise

    @property
    def pids(self) -> list[int]:
        """The worker processes' ids (for a watchdog or a test)."""
        return [w.proc.pid for w in self._workers]

    def submit(self, fn: Callable, *args: Any, **kwargs: Any) -> "Task":
        """Run ``fn(*args, **kwargs)`` (a module-level function; picklable arguments) in a
        worker; with none alive, it runs in this process when its result is asked for."""
        task = Task(fn, args, kwargs)
        live = [w for w in self._workers if w.alive()]
        if live:
            min(live, key=lambda w: w.busy).take(task)
        else:
            task._answer = (None, "no worker process is left", [])
            task._done.set()
        return task

    def close(self, grace: bool = True) -> None:
        """Stop the workers now: a job that ends has used what it waited for, and a job
        that stops (an error, Ctrl-C, SIGTERM: ``grace`` False) does not wait for the
        rest. Idle workers get :data:`GRACE_S` in all to leave, then are killed."""
        for w in self._workers:
            w.finish(grace)
        deadline = time.monotonic() + (GRACE_S if grace else 0.0)
        for w in self._workers:
            w.reap(deadline)
        _MEMO.clear()                                       # what lost tasks built here


class Task:
    """A task sent to a worker; :meth:`result` waits for it, logs what it logged, and
    returns its value or raises its exception. A task whose worker was lost is run
    here instead (with a warning): the same value, since every task is a pure function."""

    def __init__(self, fn: Callable, args: tuple, kwargs: dict):
        self.fn, self.args, self.kwargs = fn, args, kwargs
        self._done = threading.Event()
        self._answer: tuple | None = None

    def result(self) -> Any:
        self._done.wait()
        ok, value, records = self._answer
        if ok is None:                                      # the worker was lost: run it here
            log.warning("%s: its task (%s) was run in the job's process instead", value,
                        getattr(self.fn, "__name__", "a task"))
            self._answer = (True, self.fn(*self.args, **self.kwargs), [])
            return self._answer[1]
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

    def close(self, grace: bool = True) -> None:
        """Stop the pool (``grace`` False: at once, for a job that failed or was stopped)."""
        if self._pool is not None:
            self._pool.close(grace)
            self._pool = None


if __name__ == "__main__":  # a worker child of WorkerPool
    sys.exit(_serve() if sys.argv[1:2] == ["--serve"] else 2)
