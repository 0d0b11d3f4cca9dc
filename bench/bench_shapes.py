"""Shapes outside the sample set: the whole `ndi-studio plan` job on parts the planner
was not developed on, judged against their TRUE surfaces.

Each shape is built exactly (``ndi_studio.samples.parts`` builders: outline pieces on a
parametric surface), scanned by the simulated scanner (``ScanParams()``, seed 0),
written as a PLY point cloud and planned by ``run_plan`` (import → clean → mesh →
segment → edge-fit plan → refine + fill → judge → RAPID), once as is and once with
``--no-notch-cuts`` (the Morse sweep alone) for the shapes with inner corners. The
plan is judged with ``ndi_studio.coverage.judge`` on the shape's true mesh.

Writes docs/bench/shapes.md (``bench/run_all.py shapes`` also collects it into
docs/benchmarks.md). Usage: ``python bench/bench_shapes.py [--shapes a,b]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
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
from ndi_studio.samples import parts as P  # noqa: E402
from ndi_studio.samples.scanner import ScanParams, simulate_scan  # noqa: E402


def _flat(cx: float, cy: float, z: float) -> P.ParamSurface:
    return P.ParamSurface(lambda uv: np.column_stack([cx + uv[:, 0], cy + uv[:, 1], np.full(len(uv), z)]))


def _polygon(pts):
    return [P.line(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]


def _area(pts) -> float:
    x, y = np.asarray(pts, float).T
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _flat_polygon(name, text, pts, centre=(350.0, 0.0), z=40.0):
    return P._build(name, text, [_polygon(pts)], _flat(*centre, z), _area(pts))


def _l_fillet(r=12.0):
    loop = [P.line((-110, -90), (110, -90)), P.line((110, -90), (110, -10)), P.line((110, -10), (r, -10)),
            P.arc((r, -10 + r), r, -math.pi / 2, -math.pi), P.line((0, -10 + r), (0, 90)),
            P.line((0, 90), (-110, 90)), P.line((-110, 90), (-110, -90))]
    area = 220 * 80 + 110 * 100 + (1 - math.pi / 4) * r * r
    return P._build("l_fillet", f"L plate 220 x 180 mm, {r:g} mm inner fillet", [loop], _flat(350, 0, 40), area)


def _two_holes():
    loops = [P.rounded_rectangle(240, 160, 15), P.circle_hole((-50, 20), 20), P.circle_hole((55, -25), 25)]
    area = 240 * 160 - (4 - math.pi) * 15 ** 2 - math.pi * (20 ** 2 + 25 ** 2)
    return P._build("two_holes", "plate 240 x 160 mm with 40 and 50 mm holes", loops, _flat(350, 0, 35), area)


def _cylinder(R=180.0):
    def fn(uv):
        a = uv[:, 1] / R
        return np.column_stack([350 + uv[:, 0], R * np.sin(a), 40 - R + R * np.cos(a)])

    return P._build("cylinder", f"200 x 200 mm panel curved over R {R:g} mm", [P.rounded_rectangle(200, 200, 10)],
                    P.ParamSurface(fn), 200 * 200 - (4 - math.pi) * 100)


def _rotated():
    a = math.radians(30)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    pts = [tuple(rot @ np.array(p)) for p in [(-120, -60), (120, -60), (120, 60), (-120, 60)]]
    return _flat_polygon("rotated", "240 x 120 mm plate turned 30° about z", pts, centre=(380, 0), z=30)


SHAPES = {
    "l_plate": lambda: _flat_polygon("l_plate", "L plate 220 x 180 mm (arms 80 and 110 mm)",
                                     [(-110, -90), (110, -90), (110, -10), (0, -10), (0, 90), (-110, 90)]),
    "l_fillet": _l_fillet,
    "t_plate": lambda: _flat_polygon("t_plate", "T plate: 240 x 60 mm bar on an 80 x 120 mm stem",
                                     [(-40, -90), (40, -90), (40, 30), (120, 30), (120, 90), (-120, 90),
                                      (-120, 30), (-40, 30)]),
    "u_plate": lambda: _flat_polygon("u_plate", "U plate 240 x 160 mm, 120 x 80 mm opening",
                                     [(-120, -80), (120, -80), (120, 80), (60, 80), (60, 0), (-60, 0),
                                      (-60, 80), (-120, 80)]),
    "notched": lambda: _flat_polygon("notched", "240 x 160 mm plate, 60 x 50 mm notch in one side",
                                     [(-120, -80), (120, -80), (120, 80), (30, 80), (30, 30), (-30, 30),
                                      (-30, 80), (-120, 80)]),
    "two_holes": _two_holes,
    "cylinder": _cylinder,
    "rotated": _rotated,
}
#: shapes with inner corners: also planned with the Morse sweep alone
NOTCHED = ("l_plate", "l_fillet", "t_plate", "u_plate", "notched")


def run_shape(name: str, tmp: Path, notch_cuts: bool) -> dict:
    part = SHAPES[name]()
    scan = tmp / f"{name}.ply"
    if not scan.exists():
        sim = simulate_scan(part, ScanParams())
        o3d.io.write_point_cloud(str(scan), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sim.points)))
    out = tmp / f"{name}_{int(notch_cuts)}"
    t = time.perf_counter()
    rapid = "yes"
    try:
        job = run_plan(scan, out, default_cell(), PlanOptions(picture=False, notch_cuts=notch_cuts))
        plan = job.plan
        if job.post_error:
            rapid = "no: " + job.post_error.splitlines()[0][:80]
    except NdiError as e:
        from ndi_studio.planio import read_plan

        if not (out / "plan.json").exists():
            return {"name": name, "notch_cuts": notch_cuts, "error": str(e).splitlines()[0][:100]}
        plan = read_plan(out / "plan.json")
        rapid = "no: " + str(e).splitlines()[0][:80]
    seconds = time.perf_counter() - t
    r = judge(SurfaceModel.from_mesh(part.mesh), plan, default_cell().speeds).to_dict()
    return {"name": name, "text": part.description, "notch_cuts": notch_cuts, "segments": len(plan.segments),
            "passes": sum(len(s.passes) for s in plan.segments), "seconds": seconds, "rapid": rapid, **r}


def report(rows: list[dict]) -> str:
    lines = ["## Shapes outside the sample set (`bench/bench_shapes.py`)\n",
             "The whole `ndi-studio plan` job (scan simulated with `ScanParams()`, seed 0) on shapes the planner "
             "was not developed on, judged on their true surfaces. *notch cuts* off = `--no-notch-cuts` (the "
             "Morse sweep alone). *s*: the whole job (with judge on the scan and RAPID; no picture).\n",
             "| shape | notch cuts | segments | passes | coverage | edge | redundant | efficiency | s | RAPID |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['name']} | {'on' if r['notch_cuts'] else 'off'} | | | | | | | | error: {r['error']} |")
            continue
        lines.append(f"| {r['name']} | {'on' if r['notch_cuts'] else 'off'} | {r['segments']} | {r['passes']} | "
                     f"{100 * r['coverage']:.2f} % | {100 * r['edge_coverage']:.2f} % | {100 * r['redundant']:.2f} % | "
                     f"{r['efficiency']:.3f} | {r['seconds']:.1f} | {r['rapid']} |")
    lines.append("")
    lines += [f"- `{name}`: {SHAPES[name]().description}" for name in dict.fromkeys(r["name"] for r in rows)]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", default=",".join(SHAPES))
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="ndi_shapes_") as d:
        for name in [n for n in args.shapes.split(",") if n]:
            if name not in SHAPES:
                print(f"unknown shape {name!r}: one of {', '.join(SHAPES)}", file=sys.stderr)
                return 2
            for cuts in ((True, False) if name in NOTCHED else (True,)):
                print(f"== {name} notch_cuts={cuts}", flush=True)
                rows.append(run_shape(name, Path(d), cuts))
                print(rows[-1], flush=True)
    text = report(rows)
    write_text(ROOT / "docs" / "bench" / "shapes.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
