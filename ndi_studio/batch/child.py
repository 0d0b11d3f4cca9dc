"""The process of one batch part: ``python -m ndi_studio.batch.child TASK.pkl ROW.json PARENT_PID``.

Reads the pickled task, plans the part (:func:`~.part.run_part`) and writes its row as
JSON (atomically); SIGTERM (a timeout) stops it cleanly: the part's transaction
removes its staging folder and no row is written. It dies with the batch: on Linux
the kernel sends it SIGTERM when its parent dies (``PR_SET_PDEATHSIG``, even after a
``kill -9`` of the batch), and it then also removes the task's temporary folder.
"""

from __future__ import annotations

import ctypes
import json
import os
import pickle
import shutil
import signal
import sys
from pathlib import Path

PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int) -> None:
    """Ask the kernel for SIGTERM when the parent process dies (Linux), and leave at
    once if it is already gone."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):      # not Linux: the batch's own cleanup only
        pass
    if parent and os.getppid() != parent:
        os.kill(os.getpid(), signal.SIGTERM)


def _exiting(pid: int) -> bool:
    """Whether process ``pid`` is gone or on its way out: its main thread has exited
    (a zombie, ``Z`` or ``X`` in /proc) while the others still are."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat[stat.rfind(")") + 2:][:1] in ("Z", "X")


def _orphaned(parent: int, wait_s: float = 5.0) -> bool:
    """Whether the parent is gone. The kernel's death signal comes when the parent
    *thread* exits: the process may still be exiting, its other threads holding it, so
    this process is handed to another parent a moment later; wait for that, or see the
    parent's main thread gone."""
    import time

    t0 = time.monotonic()
    while time.monotonic() - t0 < wait_s:
        if os.getppid() != parent or _exiting(parent):
            return True
        time.sleep(0.05)
    return False


def main(argv: list[str]) -> int:
    from ..atomic import write_text
    from ..interrupts import handler
    from ..transaction import Interrupted
    from .part import run_part

    signal.signal(signal.SIGTERM, handler)     # raises Interrupted once worker threads are done
    parent = int(argv[2]) if len(argv) > 2 else 0
    try:
        die_with_parent(parent)
        task = pickle.loads(Path(argv[0]).read_bytes())
        row = run_part(task)
        write_text(argv[1], json.dumps(row, default=str) + "\n")
    except Interrupted:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)     # stopping already
        if parent and _orphaned(parent):      # the batch died: nobody else removes its folder
            shutil.rmtree(Path(argv[0]).parent, ignore_errors=True)
        return 143
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
