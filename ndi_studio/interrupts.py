"""Ctrl-C and SIGTERM without a crash: the command line's signal handler.

The command line turns SIGINT into ``KeyboardInterrupt`` and SIGTERM into
:class:`~ndi_studio.transaction.Interrupted` in the main thread, so the output
transaction cleans up (exit 130 / 143, nothing half-written). A Python exception
raised while the main thread waits for native worker threads — SciPy's ``cKDTree``
queries with ``workers=-1`` run in Python threads the main thread joins — would
abandon those workers mid-write into arrays the unwinding then frees, and the process
died of a segmentation fault instead (reproduced: 1 run in ~20 with a signal at a
random moment of a plan). So :func:`handler` first lets the other non-daemon threads
finish (at most :data:`SETTLE_S` in all), then raises.
"""

from __future__ import annotations

import signal
import threading
import time
from typing import Any

#: the longest the handler waits for worker threads before it raises anyway, s
SETTLE_S = 10.0


def settle(timeout_s: float = SETTLE_S) -> None:
    """Join every other live non-daemon thread, within ``timeout_s`` in all."""
    deadline = time.monotonic() + timeout_s
    me = threading.current_thread()
    for t in threading.enumerate():
        if t is me or t.daemon or not t.is_alive():
            continue
        t.join(max(0.0, deadline - time.monotonic()))


def handler(signum: int, frame: Any) -> None:
    """SIGINT → ``KeyboardInterrupt``, SIGTERM → ``Interrupted``, once the worker
    threads have finished."""
    settle()
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    from .transaction import Interrupted

    raise Interrupted()
