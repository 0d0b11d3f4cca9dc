"""The collision check of whole programs: how long, and what it finds on the samples.

    python bench/bench_collision.py [--repeats 3] [--out docs/bench/collision.md] [--samples-spacing 1.0]

1. **A 10,000-target program**: ``sample_plans.curved_plate_plan()`` (40 passes of 250
   points) over its own surface as a 1 mm mesh, on a table 30 mm below, with a fixture
   block beside it. ``post_process`` with these obstacles, every motion sampled (the
   check's own sample count is in the table); the collision stage's seconds in
   process, median of ``--repeats``.
2. **The six samples on their tables**: ``ndi-studio sample NAME --table`` at
   ``--samples-spacing``, then ``ndi-studio plan``: whether RAPID is written, the
   transits lifted, the closest obstacle of each link and the check's seconds.

Target (issue 17): the check of a 10,000-target program under 10 s on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.atomic import write_text  # noqa: E402

SAMPLES = ("plate", "airfoil", "nosecone", "stiffener", "taper", "plate_hole")


def curved_cell():
    """The curved plate's surface (1 mm grid), a table 30 mm under its lowest point and
    a 100 mm tall fixture block beside it."""
    from ndi_studio.postproc.obstacles import Obstacle, columns, part_obstacle, table_obstacle

    xs, ys = np.arange(280.0, 470.0 + 1e-9, 1.0), np.arange(-170.0, 170.0 + 1e-9, 1.0)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    gz = 50.0 + (gx - 375.0) ** 2 / 1500.0
    v = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    nx, ny = len(xs), len(ys)
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    a = (i * ny + j).ravel()
    t = np.vstack([np.column_stack([a, a + ny, a + ny + 1]), np.column_stack([a, a + ny + 1, a + 1])])
    fx, fy = np.meshgrid(np.arange(300.0, 340.0, 2.0), np.arange(190.0, 230.0, 2.0), indexing="ij")
    block = np.column_stack([fx.ravel(), fy.ravel(), np.full(fx.size, 150.0)])
    fv, ft = columns(block, 4.0, 20.0)
    return [part_obstacle(v, t), table_obstacle([0.0, 0.0, 1.0, -20.0]), Obstacle("fixture_1", "mesh", fv, ft)]


def program_case(repeats: int) -> list[str]:
    from ndi_studio.config import load_cell
    from ndi_studio.postproc.post import post_process
    from ndi_studio.postproc.sample_plans import curved_plate_plan

    plan, cell, obstacles = curved_plate_plan(), load_cell(None), curved_cell()
    secs, whole, doc = [], [], None
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            res = post_process(plan, cell, d, "curved", obstacles=obstacles)
            whole.append(time.perf_counter() - t)
            secs.append(res.timings["collision_s"])
            doc = json.loads(res.report.read_text())
    col = doc["collision"]
    lines = ["### A 10,000-target program", "",
             f"`curved_plate_plan()`: {doc['n_targets']:,} robot targets in {doc['n_passes']} passes; the part "
             f"{len(obstacles[0].triangles):,} triangles, a table, a fixture block "
             f"({len(obstacles[2].triangles):,} triangles). {col['n_motions']} motions, "
             f"{col['n_samples']:,} samples checked; median of {repeats} runs in process.", "",
             "| stage | seconds | target |", "| --- | ---: | --- |",
             f"| collision check (model, every motion, clearances) | {statistics.median(secs):.2f} | "
             f"{'met' if statistics.median(secs) < 10 else 'missed'}: < 10 s |",
             f"| whole `post_process` (IK, checks, collision, RAPID, files) | {statistics.median(whole):.2f} | |", "",
             "| link | closest obstacle | clearance (mm) |", "| --- | --- | ---: |"]
    for link, v in col["closest_obstacle_per_link"].items():
        lines.append(f"| {link} | {v['obstacle']} | {v['clearance_mm']:.1f} |")
    return lines + [""]


def samples_case(spacing: float) -> list[str]:
    lines = ["### The six samples on their tables", "",
             f"`ndi-studio sample NAME --table --spacing {spacing:g}` then `ndi-studio plan` (default cell).", "",
             "| sample | RAPID | obstacles | motions | samples | lifted transits | closest link: obstacle (mm) | "
             "check (s) |", "| --- | --- | --- | ---: | ---: | ---: | --- | ---: |"]
    with tempfile.TemporaryDirectory() as d:
        for name in SAMPLES:
            scan, out = Path(d) / f"{name}.ply", Path(d) / name
            subprocess.run([sys.executable, "-m", "ndi_studio", "sample", name, "--out", str(scan), "--table",
                            "--spacing", str(spacing)], check=True, capture_output=True)
            r = subprocess.run([sys.executable, "-m", "ndi_studio", "plan", str(scan), "--out", str(out)],
                               capture_output=True, text=True)
            post = json.loads((out / "post_report.json").read_text()) if (out / "post_report.json").is_file() else {}
            rep = json.loads((out / "report.json").read_text()) if (out / "report.json").is_file() else {}
            col = post.get("collision", {})
            worst = min(col.get("closest_obstacle_per_link", {}).items(), key=lambda kv: kv[1]["clearance_mm"],
                        default=None)
            closest = f"{worst[0]}: {worst[1]['obstacle']} ({worst[1]['clearance_mm']:.1f})" if worst else "-"
            lines.append(f"| {name} | {'written' if r.returncode == 0 and post.get('ok') else 'REFUSED'} | "
                         f"{', '.join(o['name'] for o in col.get('obstacles', []))} | {col.get('n_motions', '-')} | "
                         f"{col.get('n_samples', '-')} | {len(col.get('lifted_transits', []))} | {closest} | "
                         f"{rep.get('seconds', {}).get('post_collision_s', float('nan')):.2f} |")
    return lines + [""]


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--samples-spacing", type=float, default=1.0)
    ap.add_argument("--skip-samples", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "docs" / "bench" / "collision.md"))
    a = ap.parse_args(argv)
    lines = ["## Collision check (`bench/bench_collision.py`)", "",
             f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores.", ""]
    lines += program_case(a.repeats)
    if not a.skip_samples:
        lines += samples_case(a.samples_spacing)
    write_text(a.out, "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
