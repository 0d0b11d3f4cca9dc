"""A helper child process that dies with the process that started it (issue 38).

The job's helper children — the worker processes (:mod:`ndi_studio.workers`) and the
pictures' render child (:mod:`ndi_studio.scanmap_render`) — end when their input ends,
but a child busy importing or computing does not read its input: after a ``kill -9``
of the job they ran on (measured: 342 workers alive after the job was killed). So each
asks the kernel, first thing, for a signal when its parent dies
(``prctl(PR_SET_PDEATHSIG)``, Linux) and leaves at once if the parent is already gone
(it died before the request took effect).

The kernel sends the signal when the parent *thread* that started the child ends, not
the process: a child is started by the thread that runs the job and stopped by it
(:func:`ndi_studio.job.run.run_job`), so it never outlives that thread anyway.
"""

from __future__ import annotations

import ctypes
import os
import signal

#: prctl option: the signal this process gets when its parent dies (linux/prctl.h)
PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int, sig: int = signal.SIGKILL) -> bool:
    """Ask the kernel for ``sig`` when the parent process ``parent`` (its pid) dies;
    if it is gone already, send ``sig`` to this process now. Returns whether the
    kernel took the request (False where there is no ``prctl``: not Linux)."""
    armed = False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        armed = libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):          # not Linux: the end of input stops the child
        pass
    if parent and os.getppid() != parent:      # the parent died before the request took effect
        os.kill(os.getpid(), sig)
    return armed

