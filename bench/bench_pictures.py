"""The report pictures: how long ``ndi-studio plan`` spends drawing them.

    python bench/bench_pictures.py [--part airfoil] [--points 200000] [--repeats 3]
                                   [--out docs/bench/pictures.md]

The scan: ``ndi-studio sample PART --seed 0`` at the spacing that gives about
``--points`` points (the count at 0.5 mm, scaled by the square of the spacing), planned
``--repeats`` times by a whole ``ndi-studio plan SCAN --out DIR`` in a fresh process.
The pictures (``scanmap.png``, ``segments.png``, ``passes.png``: one offscreen render
child for all, then matplotlib composes each) are the run's own
``report.json: seconds.picture_s``; the whole run's wall seconds beside it. The
renderer is Filament's ``OffscreenRenderer`` (Open3D 0.19, OpenGL on Mesa's llvmpipe
through EGL surfaceless); ``--renderer-check`` also times the child's start-up alone
(import Open3D, make a renderer, draw one tiny frame).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.atomic import write_text  # noqa: E402
from ndi_studio.render_child import render_env  # noqa: E402

sys.path.insert(0, str(ROOT / "bench"))
from bench_scale import _cli, _points_in  # noqa: E402  (the scale benchmark's helpers)

BEFORE_S = 4.9      # the pictures of a 200k-point airfoil plan on Open3D 0.20 (docs/bench/scale.md, 2 cores)

_STARTUP = """
import time; t = time.perf_counter()
import open3d.visualization.rendering as rendering
r = rendering.OffscreenRenderer(64, 48)
r.render_to_image()
print(time.perf_counter() - t)
"""


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", default="airfoil")
    ap.add_argument("--points", type=int, default=200000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "docs" / "bench" / "pictures.md"))
    a = ap.parse_args(argv)
    import open3d

    work = Path(tempfile.mkdtemp(prefix="bench_pictures_"))
    probe = work / "probe.ply"
    subprocess.run(_cli("sample", a.part, "--out", probe, "--spacing", 0.5, "--seed", 0), check=True,
                   capture_output=True, cwd=ROOT)
    spacing = 0.5 * math.sqrt(_points_in(probe) / a.points)
    scan = work / "scan.ply"
    subprocess.run(_cli("sample", a.part, "--out", scan, "--spacing", f"{spacing:.6f}", "--seed", 0), check=True,
                   capture_output=True, cwd=ROOT)
    n = _points_in(scan)
    pics, walls, starts = [], [], []
    for k in range(a.repeats):
        out = work / f"run{k}"
        t = time.perf_counter()
        r = subprocess.run(_cli("plan", scan, "--out", out), capture_output=True, text=True, cwd=ROOT)
        walls.append(time.perf_counter() - t)
        if r.returncode:
            raise SystemExit(f"plan failed: {r.stderr[-2000:]}")
        pics.append(json.loads((out / "report.json").read_text())["seconds"]["picture_s"])
        s = subprocess.run([sys.executable, "-c", _STARTUP], capture_output=True, text=True, env=render_env())
        starts.append(float(s.stdout.strip().splitlines()[-1]))
        print(f"run {k + 1}: pictures {pics[-1]:.2f} s, plan {walls[-1]:.1f} s, renderer start-up {starts[-1]:.2f} s",
              file=sys.stderr)
    med = statistics.median(pics)
    lines = ["## The report pictures (`bench/bench_pictures.py`)", "",
             f"`ndi-studio plan` on `ndi-studio sample {a.part} --spacing {spacing:.3f}` ({n:,} points); Open3D "
             f"{open3d.__version__}, Filament's OffscreenRenderer on OpenGL (Mesa llvmpipe, EGL surfaceless); "
             f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores; {a.repeats} runs, medians "
             "(min–max).", "",
             "| figure | seconds |", "| --- | ---: |",
             f"| pictures (`report.json: seconds.picture_s`: scan map, segments, passes) | {med:.2f} "
             f"({min(pics):.2f}–{max(pics):.2f}) |",
             f"| of which the render child's start-up alone (import, renderer, one frame) | "
             f"{statistics.median(starts):.2f} ({min(starts):.2f}–{max(starts):.2f}) |",
             f"| the whole `ndi-studio plan` run | {statistics.median(walls):.1f} ({min(walls):.1f}–{max(walls):.1f}) |",
             f"| pictures before, Open3D 0.20's legacy Visualizer on Mesa (docs/bench/scale.md at 200k) | {BEFORE_S:.1f} |",
             ""]
    write_text(a.out, "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
