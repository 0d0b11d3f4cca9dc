"""``ndi-studio plan``: a scan (or mesh) in, a verified coverage plan and RAPID out."""

from __future__ import annotations

import json
from pathlib import Path

from ..config import load_cell, parse_roi
from ..errors import NdiError
from ..job.options import PlanOptions
from .numbers import number

NAME = "plan"
HELP = "plan a part: scan -> mesh -> segments -> coverage plan -> refined plan -> verified RAPID"
EXAMPLE = "ndi-studio plan scan.ply --out out/part --cell cell.toml"


def add_arguments(p) -> None:
    p.add_argument("input", help="scan (PLY, PCD, XYZ, PTS point cloud) or mesh (PLY, STL, OBJ)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--method", default="edgefit", help="planner: edgefit (default), raster or propagate")
    p.add_argument("--cell", metavar="cell.toml", help="cell configuration overriding the built-in one")
    p.add_argument("--units", choices=("mm", "m"), help="units of the input (default: guessed from its size)")
    p.add_argument("--roi", metavar="xmin,ymin,zmin,xmax,ymax,zmax", help="region of interest, mm, base frame")
    p.add_argument("--hand-eye", metavar="hand_eye.json", help="camera → base calibration "
                   "(default: calibration/hand_eye.json if present, else identity with a warning)")
    p.add_argument("--scan-width", type=number(0, 500), metavar="W", help="probe scan width w, mm (default: the cell's)")
    p.add_argument("--breadth", type=number(0, 200), metavar="B", help="probe footprint breadth b, mm (default: the cell's)")
    p.add_argument("--spacing", type=number(0, 200), metavar="D", help="pass point spacing d ≤ b, mm (default: b)")
    p.add_argument("--no-refine", action="store_true", help="skip the potential-field refinement")
    p.add_argument("--no-redundancy", action="store_true", help="skip redundant-point elimination")
    p.add_argument("--no-fill", action="store_true", help="skip supplementary passes for uncovered area")
    p.add_argument("--no-headlands", action="store_true",
                   help="no passes along the end edges (edgefit; the passes then run to the end edges)")
    p.add_argument("--no-notch-cuts", action="store_true",
                   help="do not split the part at the inner corners of its outline (the Morse sweep alone)")
    p.add_argument("--no-rapid", action="store_true", help="do not post-process to RAPID")
    p.add_argument("--cores", type=int, default=0, metavar="N",
                   help="cores the job may use: the segments of a part are planned side by side "
                        "(default 0: every core; 1: one process; more than this process may use: capped to them); "
                        "the plan is the same for any")
    p.add_argument("--no-picture", action="store_true",
                   help="do not draw the pictures (scanmap.png, segments.png, passes.png)")
    p.add_argument("--truth", metavar="TRUTH.ply",
                   help="true surface mesh (mm, base frame: a CAD export, or `sample --truth`): the plan is also "
                        "judged on it (report.json figures_on_true_surface, scanmap_truth.png, report.html)")
    p.add_argument("--accept-remnant", action="store_true",
                   help="write RAPID even if cleaning kept only a remnant of the part or found a second part")
    p.add_argument("--keep-all", action="store_true",
                   help="plan every separate piece of the scan larger than a footprint as a part of its own "
                        "(in OUT/parts/part_NN/); default: the largest piece, the others listed in report.json")
    p.add_argument("--name", help="RAPID program name (default: the input file name)")
    p.add_argument("--mesh-spacing", type=number(0, 20, True), metavar="S", default=PlanOptions.mesh_spacing,
                   help="thin a denser scan to S mm before meshing; 0 keeps every point "
                        f"(default: {PlanOptions.mesh_spacing:g})")


def parse_mesh_spacing(value: float) -> float | None:
    """``--mesh-spacing`` in mm → PlanOptions.mesh_spacing (0 → None: keep every point)."""
    if value is None or value == 0:
        return None
    if not value > 0 or value > 20:
        raise NdiError(f"--mesh-spacing {value:g} must be between 0 and 20 mm",
                       "use 0.5-1 mm for a probe tens of mm wide, 0 to keep every scan point")
    return float(value)


def _truth(path: str | None) -> str | None:
    """The --truth mesh's absolute path, refused before planning when it is not a mesh file."""
    if path is None:
        return None
    from ..meshio import MESH_EXTENSIONS

    p = Path(path)
    if not p.is_file():
        raise NdiError(f"--truth {path}: no such file", "give the true surface mesh (PLY, STL or OBJ)")
    if p.suffix.lower() not in MESH_EXTENSIONS:
        raise NdiError(f"--truth {path}: unsupported mesh format {p.suffix!r}", f"use one of {', '.join(MESH_EXTENSIONS)}")
    return str(p.resolve())


def cores_option(flag: str, value: int, lo: int) -> int:
    """A count of cores or parallel parts given as ``flag``: at least ``lo`` (0: every
    core) or a user error; more than the cores this process may run on is capped to
    them, with a note (``--cores 100000`` started 342 processes)."""
    from ..workers import available_cores

    if value < lo:
        raise NdiError(f"{flag} {value} must be {'0 (every core)' if lo == 0 else lo} or more",
                       f"use e.g. {flag} 2, or leave it out")
    n = available_cores()
    if value > n:
        print(f"note: {flag} {value} is more than the {n} core{'s' if n > 1 else ''} this process may use: using {n}")
        return n
    return value


def run(args) -> int:
    from ..job.run import run_plan  # the pipeline (Open3D, Pinocchio, cvxpy) loads only when the command runs
    from ..transaction import final_path, output_folder

    options = PlanOptions(
        method=args.method, units=args.units, roi=parse_roi(args.roi), hand_eye=args.hand_eye,
        scan_width=args.scan_width, breadth=args.breadth, spacing=args.spacing,
        refine=not args.no_refine, redundancy=not args.no_redundancy, fill=not args.no_fill,
        rapid=not args.no_rapid, picture=not args.no_picture, name=args.name,
        mesh_spacing=parse_mesh_spacing(args.mesh_spacing), headlands=not args.no_headlands,
        notch_cuts=not args.no_notch_cuts, accept_remnant=args.accept_remnant,
        keep_all=args.keep_all, truth=_truth(args.truth),
    )
    cores = cores_option("--cores", args.cores, 0)
    cell = load_cell(args.cell)
    with output_folder(args.out, "plan") as stage:
        job = run_plan(args.input, stage, cell, options, cores=cores)
    for w in job.warnings:
        print(f"note: {w}")
    print(json.dumps(job.figures))
    for k, v in job.files.items():
        for f in (v if isinstance(v, list) else [v]):
            print(f"  {k}: {final_path(f, stage, args.out)}")
    for part in job.parts:
        print(f"  {part['name']}: {Path(args.out) / part['folder']} "
              f"(coverage {100 * part['figures']['coverage']:.2f} %, RAPID {'yes' if part['rapid'] else 'no'})")
    return 0
