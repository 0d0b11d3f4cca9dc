"""``ndi-studio post``: plan.json → verified ABB RAPID modules and trajectory.csv.

Writes ``DIR/rapid/<NAME>.mod`` (split into ``<NAME>_2.mod``… when the program has
more robtargets than ``[motion] max_targets_per_module``), ``DIR/trajectory.csv`` and
``DIR/post_report.json``; older NDI Studio modules in ``DIR/rapid`` are removed (one
program per folder). If any target is unsafe nothing is written under ``DIR/rapid``,
the report lists the targets and the command exits with status 2.
"""

from __future__ import annotations

import argparse

from ..config import load_cell

NAME = "post"
HELP = "turn plan.json into verified ABB RAPID modules and trajectory.csv"
EXAMPLE = "ndi-studio post out/plan.json --out out --cell cell.toml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("plan", metavar="PLAN.json", help="plan written by `ndi-studio plan`")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (rapid/, trajectory.csv)")
    parser.add_argument("--cell", metavar="CELL.toml", help="cell configuration (default: the built-in cell)")
    parser.add_argument("--name", metavar="NAME",
                        help="program/module name (default: the part name in the plan, else the file name)")
    parser.add_argument("--environment", metavar="ENV.json",
                        help="the cell's obstacles for the collision check (default: environment.json beside "
                             "the plan, written by `ndi-studio plan`)")


def run(args: argparse.Namespace) -> int:
    from ..postproc.post import post_plan_file  # Pinocchio loads only when the command runs

    cell = load_cell(args.cell)
    from ..transaction import final_path, output_folder

    with output_folder(args.out, "post", carry=True) as stage:
        res = post_plan_file(args.plan, stage, cell, args.name, environment=args.environment)
    s = res.summary
    col = s["collision"]
    if col["checked"]:
        worst = min(col["closest_obstacle_per_link"].items(), key=lambda kv: kv[1]["clearance_mm"], default=None)
        closest = f"; closest: {worst[0]} {worst[1]['clearance_mm']:.1f} mm from {worst[1]['obstacle']}" if worst else ""
        print(f"collision: {col['n_motions']} motions clear of {', '.join(o['name'] for o in col['obstacles'])}"
              f" ({len(col['lifted_transits'])} transit(s) lifted{closest})")
    else:
        print("WARNING: motions not checked for collision: no environment.json beside the plan "
              "(give --environment, or post the plan from the folder `ndi-studio plan` wrote)")
    print(f"post: {res.n_targets} robot targets in {res.n_passes} passes, all verified "
          f"(min |j5| {s['min_abs_j5_deg']:.1f} deg, peak axis speed {100 * s['max_axis_speed_ratio']:.0f}% of max)")
    if s["axis_speed_flags"]:
        print(f"note: at {len(s['axis_speed_flags'])} target(s) an axis would exceed its speed at the planned TCP "
              f"speed; the controller slows down there (listed in {final_path(res.report, stage, args.out)})")
    for m in res.modules:
        print(f"  wrote {final_path(m, stage, args.out)}")
    print(f"  wrote {final_path(res.trajectory, stage, args.out)}")
    print(f"  wrote {final_path(res.report, stage, args.out)}")
    return 0
