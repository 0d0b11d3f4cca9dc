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


#: how long the handler looks again for a thread that was being started when it ran, s
QUIET_S = 0.05


def settle(timeout_s: float = SETTLE_S, quiet_s: float = QUIET_S) -> None:
    """Join every other live non-daemon thread, within ``timeout_s`` in all, until a
    look ``quiet_s`` after the last join finds none: a signal that lands while the
    main thread starts SciPy's workers (``Thread.start`` waits for the new thread to
    register) would otherwise miss the one being started, which then ran on into freed
    arrays (reproduced: 1 in 80 signals with both cores loaded)."""
    deadline = time.monotonic() + timeout_s
    me = threading.current_thread()
    looked_again = False
    while time.monotonic() < deadline:
        others = [t for t in threading.enumerate() if t is not me and not t.daemon and t.is_alive()]
        if not others:
            if looked_again:
                return
            looked_again = True
            time.sleep(quiet_s)
            continue
        looked_again = False
        for t in others:
            t.join(max(0.0, deadline - time.monotonic()))


def handler(signum: int, frame: Any) -> None:
    """SIGINT → ``KeyboardInterrupt``, SIGTERM → ``Interrupted``, once the worker
    threads have finished."""
    settle()
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    from .transaction import Interrupted

    raise Interrupted()
