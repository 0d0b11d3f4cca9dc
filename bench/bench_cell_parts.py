"""Parts the robot and the cell must shape the plan for: the whole `ndi-studio plan`
job on generated families of the held-out cases of issue 28, several draws each.

Families (each draw with its own seed: sizes, placement and lean drawn in ranges):

* ``taper``: a flat trapezoid panel rising 6–10° away from the robot, its centre
  300–350 mm in front (near the wrist singularity);
* ``cylinder``: a convex cylinder patch (axis along y) with a hole, 330–350 mm out,
  whose near rim leans towards the robot (the wrist centre near the axis-3 fold);
* ``dome``: a 180 mm spherical cap at x = 330–350 mm; ``shell``: a 230 mm cap at
  x = 360–370 mm;
* ``strip_bar``: a wavy strip lying on the scanner's fixture bar, on a table;
* ``plate_post``: a plate with a 25 mm hole and a 20 mm locating post 100 mm tall
  standing in it, on a table;
* ``clamped``: a generated part (``random_part``) on a table with two clamps over its
  long edges.

Per draw: reachability at the scanned placement, whether RAPID was written where the
part lies and how much it covers (judged on the true surface), the area given up with
its reasons, the suggested move or setups for the rest (and their coverage together,
on the true surface), and the collision check of the written program.

Writes docs/bench/cell_parts.md. Usage: ``python bench/bench_cell_parts.py [--draws 3]
[--jobs 2]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import open3d as o3d

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.atomic import write_text  # noqa: E402
from ndi_studio.config import default_cell  # noqa: E402
from ndi_studio.coverage import SurfaceModel, judge  # noqa: E402
from ndi_studio.errors import NdiError  # noqa: E402
from ndi_studio.job.options import PlanOptions  # noqa: E402
from ndi_studio.job.run import run_plan  # noqa: E402
from ndi_studio.planio import read_plan  # noqa: E402
from ndi_studio.samples.cell_cases import FAMILIES, make_case  # noqa: E402
from ndi_studio.samples.scanner import simulate_scan  # noqa: E402

def _write_cloud(points: np.ndarray, path: Path) -> None:
    o3d.io.write_point_cloud(str(path), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)))


def run_case(family: str, draw: int, tmp: str) -> dict:
    t0 = time.perf_counter()
    part, params = make_case(family, draw)
    sim = simulate_scan(part, params)
    tmpd = Path(tmp) / f"{family}_{draw}"
    tmpd.mkdir(parents=True, exist_ok=True)
    scan = tmpd / "scan.ply"
    _write_cloud(sim.points, scan)
    out = tmpd / "out"
    row: dict = {"family": family, "draw": draw, "part": part.description}
    try:
        run_plan(scan, out, default_cell(), PlanOptions(picture=False))
        row["exit"] = 0
    except NdiError as e:
        row["exit"] = 2
        row["error"] = str(e).splitlines()[0][:140]
    rep_path = out / "report.json"
    if not rep_path.exists():
        row["total_s"] = time.perf_counter() - t0
        return row
    rep = json.loads(rep_path.read_text())
    truth = SurfaceModel.from_mesh(part.mesh)
    plan = read_plan(out / "plan.json")
    fig = judge(truth, plan, default_cell().speeds).to_dict()
    row["bound"] = fixture_bound(truth, params.fixtures, default_cell())
    row.update(reach=(rep.get("reachability") or {}).get("share"), coverage=fig["coverage"], edge=fig["edge_coverage"],
               rapid=bool(rep.get("rapid")))
    post = json.loads((out / "post_report.json").read_text()) if (out / "post_report.json").exists() else {}
    col = post.get("collision") or {}
    row["collision"] = ("clear" if col.get("checked") and not col.get("collisions") and post.get("ok")
                        else "not checked" if not col.get("checked") else "colliding")
    given = {}
    for u in rep.get("uncovered", []):
        r = u.get("reason", "")
        if r.startswith("blocked") or r.startswith("unreachable"):
            given[r] = given.get(r, 0.0) + u["area_mm2"]
    row["given_up"] = given
    row["placement"] = (rep.get("suggested_placement") or {}).get("instruction")
    setups = rep.get("setups") or []
    row["setups"] = len(setups)
    if setups and all(s.get("rapid") for s in setups) and not rep.get("unplaced_passes"):
        whole = []
        for s in setups:
            sub = read_plan(out / s["plan"])
            T = np.linalg.inv(np.asarray(s["T"], dtype=float))   # back onto the part where it lies
            from ndi_studio.postproc.placement import transform_plan

            whole.append(transform_plan(sub, T))
        from ndi_studio.types import Plan

        union = Plan(plan.probe, [g for p in whole for g in p.segments], {})
        u = judge(truth, union, default_cell().speeds).to_dict()
        row["setups_union"] = (u["coverage"], u["edge_coverage"])
    row["total_s"] = time.perf_counter() - t0
    return row


def fixture_bound(truth: SurfaceModel, fixtures, cell) -> float | None:
    """The most any program of the cell's tool can cover beside the fixture boxes: the
    share of the true surface farther, in plan view, than the probe body's radius plus
    the collision margin less half the scan width from every box (a vertical probe body
    passing a box at its margin, the footprint's long side towards it). None: no
    fixtures."""
    from ndi_studio.robots.link_shapes import DEFAULT_TOOL_RADIUS_MM

    if not fixtures:
        return None
    reach = DEFAULT_TOOL_RADIUS_MM + cell.collision.margin - 0.5 * cell.probe.scan_width
    c = truth.centroids[:, :2]
    blocked = np.zeros(len(c), dtype=bool)
    for x0, y0, _, x1, y1, _ in fixtures:
        dx = np.maximum(np.maximum(x0 - c[:, 0], c[:, 0] - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - c[:, 1], c[:, 1] - y1), 0.0)
        blocked |= np.hypot(dx, dy) < reach
    return float(truth.areas[~blocked].sum() / truth.areas.sum())


def _pct(v):
    return "–" if v is None else f"{100 * v:.1f} %"


def report(rows: list[dict]) -> str:
    from ndi_studio.robots.link_shapes import DEFAULT_TOOL_RADIUS_MM

    lines = ["## Parts the cell shapes the plan for (`bench/bench_cell_parts.py`)\n",
             "The whole `ndi-studio plan` job (default cell, the scan's table and fixtures as obstacles) on generated "
             "families of the held-out cases of issue 28, judged on the true surfaces. *reach*: `report.json: "
             "reachability`. *RAPID in place*: a program for the part where it lies (it leaves out only what the "
             "robot cannot inspect safely there: *given up*, with its reasons, is in `uncovered`). *for the rest*: "
             "the suggested move or setups for the whole part; *setups together*: their coverage on the true "
             "surface. *bound*: the most any program of this tool can cover beside the fixtures (true surface farther in "
             "plan view than the probe body's radius + the collision margin − w/2 from every fixture box: "
             f"{DEFAULT_TOOL_RADIUS_MM:.0f} + {default_cell().collision.margin:.0f} − "
             f"{0.5 * default_cell().probe.scan_width:.0f} mm).\n",
             "| family | draw | part | exit | reach | RAPID in place | coverage / edge of the program | bound | given up | "
             "collision check | for the rest | setups together | s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        given = "; ".join(f"{a:.0f} mm² {k}" for k, a in sorted(r.get("given_up", {}).items())) or "–"
        rest = r.get("placement") or (f"{r['setups']} setups" if r.get("setups") else "–")
        su = r.get("setups_union")
        lines.append(
            f"| {r['family']} | {r['draw']} | {r['part']} | {r['exit']} | {_pct(r.get('reach'))} | "
            f"{'yes' if r.get('rapid') else 'no' + (': ' + r['error'] if r.get('error') else '')} | "
            f"{_pct(r.get('coverage'))} / {_pct(r.get('edge'))} | {_pct(r.get('bound'))} | {given} | {r.get('collision', '–')} | {rest} | "
            f"{'–' if not su else _pct(su[0]) + ' / ' + _pct(su[1])} | {r['total_s']:.0f} |")
    n = len(rows)
    in_place = sum(1 for r in rows if r.get("rapid"))
    full = [r for r in rows if (r.get("reach") or 0.0) >= 0.9995]
    lines += ["", "Measured:", "",
              f"- RAPID where the part lies: {in_place} of {n}; of the {len(full)} draws whose reachability is "
              f"100 %: {sum(1 for r in full if r.get('rapid'))}",
              f"- every written program collision-checked and clear: "
              f"{sum(1 for r in rows if r.get('collision') == 'clear')} of {in_place}",
              f"- exit 0: {sum(1 for r in rows if r.get('exit') == 0)} of {n}"]
    bounded = [r for r in rows if r.get("bound") is not None and r.get("coverage") is not None]
    if bounded:
        lines.append("- beside fixtures, coverage below the bound by: " + ", ".join(
            f"{r['family']} {r['draw']} {100 * (r['bound'] - r['coverage']):.1f} points" for r in bounded)
            + " (the bound assumes a probe passing every box at exactly the margin, footprint long side on; "
              "the planner's loops keep 1 mm more, and the scanned fixture stands up to a scan spacing proud of "
              "the true one)")
    lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--out", default=str(ROOT / "docs" / "bench" / "cell_parts.md"))
    a = ap.parse_args(argv)
    cases = [(f, d) for f in a.families.split(",") for d in range(a.draws)]
    with tempfile.TemporaryDirectory(prefix="ndi_cell_parts_") as tmp:
        if a.jobs > 1:
            import multiprocessing

            with ProcessPoolExecutor(a.jobs, mp_context=multiprocessing.get_context("spawn")) as ex:
                rows = list(ex.map(run_case, *zip(*cases), [tmp] * len(cases)))
        else:
            rows = [run_case(f, d, tmp) for f, d in cases]
    text = report(rows)
    write_text(Path(a.out), text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
