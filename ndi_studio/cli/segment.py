"""``ndi-studio segment``: split a surface mesh into segments the planner can take.

Reads MESH (PLY / STL / OBJ; mm in the robot base frame as ``ndi-studio mesh`` writes
it; ``--units m`` for a file in metres, otherwise a mesh only a few units across is
taken as metres and the log says so), runs the Morse-style decomposition and the
precondition checks (one boundary loop, one-to-one projection onto the segment's PCA
v1-v2 plane), and writes ``DIR/segment_NN.ply`` for every segment plus
``DIR/segments.json`` (schema ``ndi-studio/segments@1``: per segment the file, area,
boundary length, PCA axes, eigenvalues and extent, whether it passed and why not).
Old ``segment_NN.ply`` files of an earlier run in DIR are removed. Every file is
written atomically; the output is byte-identical for the same input.

The smallest cell planned alone is ``2 x scan_width²`` of the cell's probe (``--cell``),
or ``--min-cell-area``.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import numpy as np

from ..config import load_cell
from ..errors import NdiError
from ..job.options import PlanOptions
from .numbers import number

NAME = "segment"
HELP = "split a surface mesh into segments with no holes and a one-to-one projection (Morse decomposition)"
EXAMPLE = "ndi-studio segment part.ply --out segments/"

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("mesh", help="surface mesh (PLY, STL, OBJ), mm in the robot base frame")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder for segment_NN.ply and segments.json")
    parser.add_argument("--units", choices=("mm", "m"), help="units of the mesh file (default: guessed from its size)")
    parser.add_argument("--cell", metavar="cell.toml", help="cell configuration (the probe's scan width)")
    parser.add_argument("--min-cell-area", type=number(0, 1e7, True, unit="mm²"), metavar="MM2",
                        help="merge cells smaller than this into a neighbour (default 2 x scan_width²)")
    parser.add_argument("--step", type=number(0, 50), default=1.0, metavar="MM", help="sweep station spacing (default 1 mm)")
    parser.add_argument("--no-notch-cuts", action="store_true",
                        help="do not split the part at the inner corners of its outline (the Morse sweep alone)")


def run(args) -> int:
    from ..job.pipeline import Pipeline  # Open3D loads only when the command runs
    from ..job.steps import new_job
    from ..scan.importer import MESH_EXTENSIONS
    from ..segment.files import write_segments
    from ..transaction import output_folder

    path = Path(args.mesh)
    if path.suffix.lower() not in MESH_EXTENSIONS and path.exists():
        raise NdiError(f"{path}: {path.suffix!r} is not a mesh format", f"give a mesh ({', '.join(MESH_EXTENSIONS)}); "
                       "mesh a scan first with `ndi-studio mesh`")
    cell = load_cell(args.cell)
    options = PlanOptions(units=args.units, hand_eye=np.eye(4), notch_cuts=not args.no_notch_cuts)
    job = new_job(path, cell, options)
    pipeline = Pipeline.for_options(options, mesh_given=True)
    pipeline.run(job, stop="load")
    for note in job.scan.notes:
        (log.warning if job.scan.units_read == "m" else log.info)("%s: %s", path, note)
    pipeline.run(job, "mesh", "segment", kwargs={"segment": {"min_cell_area": args.min_cell_area,
                                                             "station_step": args.step}})
    segments = job.segments
    out = Path(args.out)
    with output_folder(out, "segment") as stage:
        write_segments(stage, segments, job.segment_report, str(path), job.segment_params)
    w = sys.stdout
    ok = sum(s.ok for s in segments)
    w.write(f"{len(segments)} segment(s), {ok} pass the planner's preconditions\n")
    for s in segments:
        state = "ok" if s.ok else f"FAILS: {s.reason}"
        w.write(f"  segment_{s.id:02d}: {s.area:.0f} mm², {s.extent[0]:.0f} x {s.extent[1]:.0f} mm, "
                f"boundary {s.boundary_length:.0f} mm, {state}\n")
    w.write(f"wrote {out / 'segments.json'}\n")
    return 0
