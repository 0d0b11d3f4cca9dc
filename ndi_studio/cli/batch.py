"""``ndi-studio batch``: the night's parts, each planned by the one job in its own process.

INBOX is a folder of scans (one part per scan, named after the file) or a
``batch.toml`` manifest (per part a name, the scan, and optional roi, units, method and
cell overrides: see :mod:`ndi_studio.batch.inbox`). Per part ``OUTDIR/NAME/`` holds
what ``plan`` writes plus ``log.txt`` and ``batch.json``, always the old complete result
or the new complete one (a locked transaction); a part that fails leaves its reason in
``OUTDIR/NAME.failed/``. Across parts: ``summary.json``, ``summary.html`` and a table.
Exit 0 when every part is planned (or unchanged), 3 when some parts failed (listed),
2 for a usage error, 1 for an internal error (a bug), 130 / 143 when interrupted.
"""

from __future__ import annotations

import time
from pathlib import Path

from ..config import load_cell
from ..errors import NdiError
from .numbers import number

NAME = "batch"
#: the exit status when the batch ran but some parts failed (a cron job tells it from a bug's 1)
SOME_FAILED = 3
HELP = "plan a folder (or manifest) of scans, each part in its own process; skip the unchanged ones"
EXAMPLE = "ndi-studio batch inbox/ --out night/ --cell cell.toml --jobs 2 --timeout 600"


def add_arguments(p) -> None:
    p.add_argument("inbox", help="a folder of scans, or a batch.toml manifest")
    p.add_argument("--out", required=True, metavar="OUTDIR", help="output folder: one sub-folder per part")
    p.add_argument("--cell", metavar="cell.toml", help="cell configuration for every part (the manifest may "
                   "override keys per part)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="parts planned at once on this machine (default: the number of cores)")
    p.add_argument("--timeout", type=number(0, 86400, unit="s"), default=None, metavar="S",
                   help="stop a part after S seconds (default: no limit)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run the parts on a dask.distributed cluster "
                   "(tcp://host:8786), or local:N for a LocalCluster of N workers")
    p.add_argument("--retry-failed", action="store_true", help="run again the parts that failed with the same "
                   "scan, options and cell (default: they are reported, not rerun)")
    p.add_argument("--mesh-spacing", type=number(0, 20, True), default=None, metavar="S",
                   help="thin a denser scan to S mm before meshing (default: as `plan`)")


def _check_hand_eye() -> None:
    """Every part's scan is brought into the base frame by the project's hand-eye file:
    a poor one stops the batch before it starts (NdiError); its verdict is printed."""
    from ..scan.handeye_frame import DEFAULT_PATH, hand_eye_verdict, read_hand_eye

    if DEFAULT_PATH.is_file():
        read_hand_eye(DEFAULT_PATH)
        line = hand_eye_verdict(DEFAULT_PATH)
        if line:
            print(line)


def run(args) -> int:
    from ..batch.inbox import ignored_entries, read_inbox
    from ..batch.runner import run_batch
    from ..batch.summary import print_table, write_summary
    from ..workers import available_cores
    from .plan import cores_option, parse_mesh_spacing

    jobs = cores_option("--jobs", args.jobs, 1) if args.jobs is not None else available_cores()
    parts = read_inbox(args.inbox)
    cell = load_cell(args.cell)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise NdiError(f"--out {out} exists and is not a folder", "give a folder for the batch's results")
    _check_hand_eye()
    options = {"picture": True}     # the scan map goes into every part's report.html
    if args.mesh_spacing is not None:
        options["mesh_spacing"] = parse_mesh_spacing(args.mesh_spacing)
    t0 = time.perf_counter()
    rows = run_batch(parts, out, cell, options, jobs=jobs, timeout=args.timeout, scheduler=args.scheduler,
                     retry_failed=args.retry_failed)
    doc = write_summary(out, rows, time.perf_counter() - t0, ignored_entries(args.inbox))
    print_table(doc)
    failed = [r for r in doc["parts"] if r["status"] == "failed"]
    for r in failed:
        print(f"failed: {r['name']}: {r['reason']}")
    print(f"summary: {out / 'summary.json'}, {out / 'summary.html'}")
    return SOME_FAILED if failed else 0
