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
import math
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
from ndi_studio.samples.parts import ParamSurface, build_part, circle_hole, line, rounded_rectangle  # noqa: E402
from ndi_studio.samples.random_parts import random_part  # noqa: E402
from ndi_studio.samples.scanner import ScanParams, simulate_scan  # noqa: E402

FAMILIES = ("taper", "cylinder", "dome", "shell", "strip_bar", "plate_post", "clamped")


def _cap(name: str, diameter: float, x: float, rng) -> tuple:
    R = float(rng.uniform(1.3, 1.8)) * diameter          # sphere radius: sag 7-10 % of the span
    top = float(rng.uniform(50.0, 70.0))
    y = float(rng.uniform(-30.0, 30.0))
    surf = ParamSurface(lambda uv: np.column_stack([x + uv[:, 0], y + uv[:, 1],
                                                    top - (uv[:, 0] ** 2 + uv[:, 1] ** 2) / (2.0 * R)]))
    r = diameter / 2.0
    part = build_part(name, f"{diameter:g} mm spherical cap, sphere radius {R:.0f} mm, at ({x:.0f}, {y:.0f}) mm",
                      [rounded_rectangle(diameter, diameter, r - 0.5)], surf, math.pi * r * r)
    return part, ScanParams(spacing=1.0, seed=int(rng.integers(1 << 30)))


def make_case(family: str, draw: int):
    """(SamplePart, ScanParams, description) of one draw of a family."""
    rng = np.random.default_rng([FAMILIES.index(family), draw])
    if family == "taper":
        L, wide, narrow = rng.uniform(200, 260), rng.uniform(170, 220), rng.uniform(60, 90)
        tilt = math.radians(rng.uniform(6.0, 10.0))
        cx = rng.uniform(300.0, 350.0)
        origin = np.array([cx - 0.5 * L * math.cos(tilt), rng.uniform(-20, 20), 30.0])
        e1 = np.array([math.cos(tilt), 0.0, math.sin(tilt)])
        surf = ParamSurface(lambda uv: origin[None, :] + uv[:, :1] * e1[None, :] + uv[:, 1:2] * np.array([[0, 1.0, 0]]))
        loop = [line((0, -wide / 2), (L, -narrow / 2)), line((L, -narrow / 2), (L, narrow / 2)),
                line((L, narrow / 2), (0, wide / 2)), line((0, wide / 2), (0, -wide / 2))]
        part = build_part("taper", f"taper {L:.0f} mm, {wide:.0f} → {narrow:.0f} mm, {math.degrees(tilt):.1f}°, "
                          f"centre x {cx:.0f} mm", [loop], surf, 0.5 * (wide + narrow) * L)
        return part, ScanParams(spacing=1.0, seed=draw)
    if family == "cylinder":
        R, cx = rng.uniform(110.0, 160.0), rng.uniform(330.0, 350.0)
        W, H, z0 = rng.uniform(180.0, 220.0), rng.uniform(140.0, 180.0), rng.uniform(40.0, 60.0)
        surf = ParamSurface(lambda uv: np.column_stack([cx + R * np.sin(uv[:, 0] / R), uv[:, 1],
                                                        z0 + R * (np.cos(uv[:, 0] / R) - 1.0)]))
        hole = (rng.uniform(-30, 30), rng.uniform(-30, 30))
        part = build_part("cylinder", f"cylinder patch R {R:.0f} mm, {W:.0f} × {H:.0f} mm, 30 mm hole, x {cx:.0f} mm",
                          [rounded_rectangle(W, H, 10.0), circle_hole(hole, 15.0)], surf, W * H - math.pi * 225.0)
        return part, ScanParams(spacing=1.0, seed=draw)
    if family == "dome":
        return (*_cap("dome", 180.0, float(rng.uniform(330.0, 350.0)), rng), )
    if family == "shell":
        return (*_cap("shell", 230.0, float(rng.uniform(360.0, 370.0)), rng), )
    if family == "strip_bar":
        L, W, amp, wl = rng.uniform(260, 320), rng.uniform(50, 70), rng.uniform(3, 6), rng.uniform(120, 180)
        cx, cy, z0 = rng.uniform(320, 360), rng.uniform(-60, 60), rng.uniform(40, 60)
        ang = math.radians(rng.uniform(60, 120))
        c, s = math.cos(ang), math.sin(ang)
        surf = ParamSurface(lambda uv: np.column_stack([cx + c * uv[:, 0] - s * uv[:, 1], cy + s * uv[:, 0] + c * uv[:, 1],
                                                        z0 + amp * np.sin(2 * math.pi * uv[:, 0] / wl)]))
        part = build_part("strip_bar", f"wavy strip {L:.0f} × {W:.0f} mm, ±{amp:.0f} mm, on a fixture bar",
                          [rounded_rectangle(L, W, 5.0)], surf, L * W)
        return part, ScanParams(spacing=1.0, seed=draw, table=True)
    if family == "plate_post":
        W, H = rng.uniform(180, 240), rng.uniform(140, 180)
        cx, cy, z0 = rng.uniform(330, 370), rng.uniform(-40, 40), rng.uniform(30, 45)
        hx, hy = rng.uniform(-0.2, 0.2) * W, rng.uniform(-0.2, 0.2) * H
        surf = ParamSurface(lambda uv: np.column_stack([cx + uv[:, 0], cy + uv[:, 1], np.full(len(uv), z0)]))
        part = build_part("plate_post", f"plate {W:.0f} × {H:.0f} mm, 25 mm hole, 100 mm post in it",
                          [rounded_rectangle(W, H, 8.0), circle_hole((hx, hy), 12.5)], surf,
                          W * H - math.pi * 12.5 ** 2)
        px, py = cx + hx, cy + hy
        post = (px - 10.0, py - 10.0, z0 - 20.0, px + 10.0, py + 10.0, z0 + 100.0)
        return part, ScanParams(spacing=1.0, seed=draw, table=True, fixtures=(post,))
    if family == "clamped":
        rs = random_part(1000 + draw)
        lo, hi = rs.part.bounds()
        long_axis = 0 if hi[0] - lo[0] >= hi[1] - lo[1] else 1
        clamps = []
        for side in (0, 1):
            at = float(rng.uniform(0.3, 0.7))
            c = np.empty(2)
            c[long_axis] = lo[long_axis] + at * (hi[long_axis] - lo[long_axis])
            edge = lo[1 - long_axis] if side == 0 else hi[1 - long_axis]
            c[1 - long_axis] = edge + (-8.0 if side == 0 else 8.0)
            clamps.append((c[0] - 12.0, c[1] - 12.0, lo[2] - 30.0, c[0] + 12.0, c[1] + 12.0, hi[2] + 25.0))
        scan = ScanParams(**{**rs.scan.__dict__, "table": True, "fixtures": tuple(clamps)})
        return rs.part, scan
    raise ValueError(family)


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


def _pct(v):
    return "–" if v is None else f"{100 * v:.1f} %"


def report(rows: list[dict]) -> str:
    lines = ["## Parts the cell shapes the plan for (`bench/bench_cell_parts.py`)\n",
             "The whole `ndi-studio plan` job (default cell, the scan's table and fixtures as obstacles) on generated "
             "families of the held-out cases of issue 28, judged on the true surfaces. *reach*: `report.json: "
             "reachability`. *RAPID in place*: a program for the part where it lies (it leaves out only what the "
             "robot cannot inspect safely there: *given up*, with its reasons, is in `uncovered`). *for the rest*: "
             "the suggested move or setups for the whole part; *setups together*: their coverage on the true "
             "surface.\n",
             "| family | draw | part | exit | reach | RAPID in place | coverage / edge of the program | given up | "
             "collision check | for the rest | setups together | s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        given = "; ".join(f"{a:.0f} mm² {k}" for k, a in sorted(r.get("given_up", {}).items())) or "–"
        rest = r.get("placement") or (f"{r['setups']} setups" if r.get("setups") else "–")
        su = r.get("setups_union")
        lines.append(
            f"| {r['family']} | {r['draw']} | {r['part']} | {r['exit']} | {_pct(r.get('reach'))} | "
            f"{'yes' if r.get('rapid') else 'no' + (': ' + r['error'] if r.get('error') else '')} | "
            f"{_pct(r.get('coverage'))} / {_pct(r.get('edge'))} | {given} | {r.get('collision', '–')} | {rest} | "
            f"{'–' if not su else _pct(su[0]) + ' / ' + _pct(su[1])} | {r['total_s']:.0f} |")
    n = len(rows)
    in_place = sum(1 for r in rows if r.get("rapid"))
    full = [r for r in rows if r.get("reach") == 1.0]
    lines += ["", "Measured:", "",
              f"- RAPID where the part lies: {in_place} of {n}; of the {len(full)} draws whose reachability is "
              f"100 %: {sum(1 for r in full if r.get('rapid'))}",
              f"- every written program collision-checked and clear: "
              f"{sum(1 for r in rows if r.get('collision') == 'clear')} of {in_place}",
              f"- exit 0: {sum(1 for r in rows if r.get('exit') == 0)} of {n}", ""]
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
