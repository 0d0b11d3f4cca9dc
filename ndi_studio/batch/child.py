"""The process of one batch part: ``python -m ndi_studio.batch.child TASK.pkl ROW.json``.

Reads the pickled task, plans the part (:func:`~.part.run_part`) and writes its row as
JSON (atomically); SIGTERM (a timeout) stops it cleanly: the part's transaction
removes its staging folder and no row is written.
"""

from __future__ import annotations

import json
import pickle
import signal
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    from ..atomic import write_text
    from ..transaction import Interrupted
    from .part import run_part

    def stop(signum, frame):
        raise Interrupted()

    signal.signal(signal.SIGTERM, stop)
    task = pickle.loads(Path(argv[0]).read_bytes())
    try:
        row = run_part(task)
    except Interrupted:
        return 143
    write_text(argv[1], json.dumps(row, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
