"""Running one step of the window's session off the UI thread: cancelling it, putting
the session back as it was, and telling the technician how far it has got.

Cancel: :class:`StepControl` raises :class:`Cancelled` inside the worker thread
(``PyThreadState_SetAsyncExc``); it lands at the worker's next Python instruction — a
long call into C (ball pivoting, a solver) finishes first. :class:`Cancelled`
derives from BaseException, so the pipeline's ``except Exception`` clauses do not
swallow it. A step that writes files (export; calibrate while it writes) cannot be
cancelled then: a half-written result is worse than waiting.

Progress: the fraction shown is an estimate — elapsed time over the step's expected
time (its last run in this session, else :data:`SECONDS_PER_MPOINT` times the scan's
size) — and the text is the pipeline's latest log line; both are labelled as such.
"""

from __future__ import annotations

import copy
import ctypes
import logging
import threading
import time
from dataclasses import dataclass, field

#: rough seconds per million scan points of each step on 2 cores (from the scale
#: benchmark, docs/bench/scale.md: 200k points), for the progress estimate only
SECONDS_PER_MPOINT = {"calibrate": 5.0, "scan": 2.0, "mesh": 40.0, "segment": 10.0, "plan": 25.0, "refine": 35.0,
                      "export": 30.0, "robot": 10.0}
MIN_EXPECTED_S = 2.0


class Cancelled(BaseException):
    """Raised in the worker thread when the technician cancels the step."""


@dataclass
class Progress:
    """What the status bar shows while a step runs: ``fraction`` (an estimate, 0..0.99),
    ``elapsed_s``, ``expected_s`` and the pipeline's latest log line."""

    step: str
    fraction: float
    elapsed_s: float
    expected_s: float
    stage: str

    def line(self) -> str:
        tail = f" - {self.stage}" if self.stage else ""
        return f"{self.step}: {self.elapsed_s:.0f} s of ~{self.expected_s:.0f} s (estimate){tail}"


@dataclass
class StepControl:
    """The running step's handle: its thread, whether it may be cancelled now, when it
    started and what it is expected to take (seconds)."""

    step: str = ""
    thread_id: int | None = None
    cancellable: bool = False
    started: float = 0.0
    expected_s: float = MIN_EXPECTED_S
    stage: str = ""
    cancel_requested: bool = False
    last_seconds: dict[str, float] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def begin(self, step: str, n_points: int, cancellable: bool) -> None:
        with self._lock:
            self.step, self.thread_id, self.cancellable = step, threading.get_ident(), cancellable
            self.started, self.stage, self.cancel_requested = time.monotonic(), "", False
            guess = SECONDS_PER_MPOINT.get(step, 10.0) * max(n_points, 1) / 1e6
            self.expected_s = max(MIN_EXPECTED_S, self.last_seconds.get(step, guess))

    def end(self, seconds: float | None) -> None:
        """The step is over (``seconds`` it took when it completed): no cancel can land now."""
        with self._lock:
            if seconds is not None and self.step:
                self.last_seconds[self.step] = seconds
            self.thread_id, self.cancellable, self.step = None, False, ""

    def set_cancellable(self, on: bool) -> None:
        with self._lock:
            self.cancellable = on

    def cancel(self) -> bool:
        """Ask the running step to stop; False when nothing runs or it cannot be cancelled now."""
        with self._lock:
            if self.thread_id is None or not self.cancellable or self.cancel_requested:
                return False
            n = ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self.thread_id), ctypes.py_object(Cancelled))
            self.cancel_requested = n == 1
            return self.cancel_requested

    def progress(self) -> Progress | None:
        with self._lock:
            if self.thread_id is None:
                return None
            el = time.monotonic() - self.started
            return Progress(self.step, min(0.99, el / self.expected_s), el, max(self.expected_s, el), self.stage)


class StageLog(logging.Handler):
    """Keeps the pipeline's latest INFO line as the running step's stage text."""

    def __init__(self, control: StepControl):
        super().__init__(logging.INFO)
        self.control = control

    def emit(self, record: logging.LogRecord) -> None:
        self.control.stage = record.getMessage().splitlines()[0][:120]


def snapshot(obj, names: tuple[str, ...]) -> dict:
    """Shallow copies of ``obj``'s attributes ``names`` (containers copied one level,
    the job dataclass copied field by field) to put back after a cancel."""
    out = {}
    for n in names:
        v = getattr(obj, n)
        out[n] = copy.copy(v) if isinstance(v, (dict, list)) or hasattr(v, "__dataclass_fields__") else v
    return out


def restore(obj, saved: dict) -> None:
    for n, v in saved.items():
        setattr(obj, n, v)
