"""``ndi-studio evaluate``: judge a plan on a surface with the coverage model.

Reads SURFACE (PLY/STL/OBJ, mm, robot base frame: the true surface of a synthetic
part, else the scanned mesh) and PLAN (plan.json), prints ONE JSON line with the
figures of shared/coverage-model.md (coverage, edge_coverage, redundant,
scan_length_mm, transit_length_mm, efficiency, inspection_time_s, passes, plus
area_mm2, inspected_area_mm2, edge_area_mm2, lower_bound_scan_length_mm,
scan_length_over_bound, sweep_positions, holding_positions; edge_coverage is null for a
surface without boundary) and, with --png, draws the scan map (renderer logged; see
ndi_studio.scanmap_render). Speeds come from the cell file (--cell, else the default
cell); the probe is the plan's.
"""

from __future__ import annotations

import json
import logging
import sys

from ..config import load_cell

NAME = "evaluate"
HELP = "judge a plan on a surface with the coverage model; print the figures as one JSON line"
EXAMPLE = "ndi-studio evaluate part.ply plan.json --png scanmap.png --cell cell.toml"

log = logging.getLogger(__name__)


def add_arguments(parser) -> None:
    parser.add_argument("surface", help="surface mesh (PLY/STL/OBJ, mm, robot base frame)")
    parser.add_argument("plan", help="plan.json written by `ndi-studio plan`")
    parser.add_argument("--png", metavar="MAP.png", help="also draw the scan map to this PNG")
    parser.add_argument("--cell", metavar="cell.toml", help="cell configuration (speeds, pass start time)")
    parser.add_argument("--renderer", choices=("auto", "open3d", "matplotlib"), default="auto",
                        help="scan-map renderer: Open3D offscreen, matplotlib, or auto (Open3D, "
                             "falling back to matplotlib); default auto")


def run(args) -> int:
    import open3d as o3d  # loads only when the command runs

    from ..coverage import SurfaceModel, judge
    from ..meshio import read_triangle_mesh
    from ..planio import read_plan

    cell = load_cell(args.cell)
    # Open3D prints its own warnings to stdout; keep stdout for the one JSON line
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        mesh = read_triangle_mesh(args.surface)
    plan = read_plan(args.plan)
    if plan.probe != cell.probe_spec():
        log.warning("the plan's probe %s differs from the cell's %s; judging with the plan's",
                    plan.probe.to_dict(), cell.probe_spec().to_dict())
    surface = SurfaceModel.from_mesh(mesh)
    result = judge(surface, plan, cell.speeds)
    if result.sweep_positions and not result.holding_positions:
        log.warning("the water column holds at no sweep position: is the plan on this surface "
                    "(same frame, mm)?")
    if args.png:
        from ..scanmap_render import render_scan_map

        used = render_scan_map(surface, result, plan, args.png, renderer=args.renderer)
        log.info("scan map renderer: %s", used)
    sys.stdout.write(json.dumps(result.to_dict(), allow_nan=False) + "\n")
    sys.stdout.flush()
    return 0
