"""``ndi-studio mesh``: a scan becomes the part's surface mesh (mm, robot base frame).

Reads SCAN (point cloud PLY / PCD / XYZ / PTS, or mesh PLY / STL / OBJ), converts units
(``--units``, else guessed from the extent and said), brings it into the robot base
frame with ``calibration/hand_eye.json`` (or ``--hand-eye``; identity with a warning if
there is none), cleans it (ROI, outliers, table plane, steep veils, fixture and stray
clusters), thins a denser cloud to ``--mesh-spacing`` (0.5 mm), meshes a point cloud by
ball pivoting (a mesh input is repaired instead), fills the data gaps under w/2 across
(listed as ``filled_gaps``) and writes MESH atomically: the same chain, with the same
parameters (:func:`~ndi_studio.job.chain.chain_params`), as ``ndi-studio
plan``, so ``ndi-studio segment`` on MESH gives the plan's segments. It prints what was assumed, removed and kept; ``--report``
writes the same as JSON.

The ROI is ``--roi`` if given, else the ``[roi] box`` of ``--cell`` if a cell file is
given, else none (the whole scan).
"""

from __future__ import annotations

import json
import logging
import sys

from ..atomic import write_text
from ..config import load_cell
from ..config import parse_roi
from ..job.options import PlanOptions
from ..types import DEFAULT_MESH_SPACING as MESH_SPACING
from .numbers import number
from .plan import parse_mesh_spacing

NAME = "mesh"
HELP = "import, clean and mesh a scan: the part alone as a surface mesh (mm, robot base frame)"
EXAMPLE = "ndi-studio mesh scan.ply --out part.ply --units m --roi 1100,-300,-100,2000,350,300"

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("scan", help="scan file: point cloud (PLY, PCD, XYZ, PTS) or mesh (PLY, STL, OBJ)")
    parser.add_argument("--out", required=True, metavar="MESH.ply", help="output mesh (PLY, STL or OBJ)")
    parser.add_argument("--units", choices=("mm", "m"), help="units of the scan file (default: guessed from its size)")
    parser.add_argument("--roi", metavar="xmin,ymin,zmin,xmax,ymax,zmax",
                        help="region of interest, mm in the robot base frame (default: the cell's, if --cell)")
    parser.add_argument("--cell", metavar="cell.toml",
                        help="cell configuration (its [roi] box is used without --roi; its probe's scan width w "
                             "sets the data gaps filled: under w/2 across)")
    parser.add_argument("--hand-eye", metavar="hand_eye.json",
                        help="camera to base calibration (default: calibration/hand_eye.json if present)")
    parser.add_argument("--mesh-spacing", "--spacing", dest="mesh_spacing", type=number(0, 20, True), metavar="MM",
                        default=MESH_SPACING,
                        help="thin a denser point cloud to this spacing first, as `ndi-studio plan` does; 0 keeps "
                             f"every point (default {MESH_SPACING:g})")
    parser.add_argument("--max-slope", type=number(0, 90, unit="deg"), default=80.0, metavar="DEG",
                        help="drop faces steeper than this to the vertical view (veils, fixture sides); 90 keeps all "
                             "(default 80)")
    parser.add_argument("--no-table", action="store_true", help="do not look for a table plane")
    parser.add_argument("--report", metavar="REPORT.json", help="also write the import / clean / mesh reports as JSON")


def run(args) -> int:
    from ..job.pipeline import Pipeline  # Open3D loads only when the command runs
    from ..job.steps import new_job
    from ..meshio import write_triangle_mesh

    cell = load_cell(args.cell)  # the built-in cell without --cell
    options = PlanOptions(units=args.units, hand_eye=args.hand_eye, roi=parse_roi(args.roi),
                          mesh_spacing=parse_mesh_spacing(args.mesh_spacing))
    job = new_job(args.scan, cell, options)
    slope = None if args.max_slope >= 90 else args.max_slope
    Pipeline.for_options(options).run(job, stop="mesh", kwargs={
        "mesh": {"remove_table": not args.no_table, "max_slope_deg": slope}})
    res = job.part
    write_triangle_mesh(res.mesh, args.out)
    out = sys.stdout
    for note in res.scan["notes"]:
        out.write(f"import: {note}\n")
    out.write(f"import: {res.scan['kind']} of {res.scan['points']} points, frame from {res.scan['frame_source']}\n")
    out.write(res.clean.summary() + "\n")
    for r in res.clean.remnant_reasons:  # loud: the kept part may not be the part
        sys.stderr.write(f"WARNING: {r}\n")
    for c in res.clean.dropped_clusters:
        sys.stderr.write(f"WARNING: a separate {c['area_mm2']:.0f} mm² piece of the scan at ({c['centre'][0]:.0f}, "
                         f"{c['centre'][1]:.0f}, {c['centre'][2]:.0f}) mm was removed: one part is meshed per scan "
                         "(crop with --roi, or scan it on its own)\n")
    out.write(res.mesh_report.summary() + "\n")
    out.write(f"wrote {args.out}\n")
    if args.report:
        doc = _without_timings(res.to_dict())  # byte-identical run to run
        write_text(args.report, json.dumps(doc, indent=1, sort_keys=False, allow_nan=False) + "\n")
        out.write(f"wrote {args.report}\n")
    return 0


def _without_timings(x):
    if isinstance(x, dict):
        return {k: _without_timings(v) for k, v in x.items() if k != "seconds"}
    if isinstance(x, list):
        return [_without_timings(v) for v in x]
    return x
