"""Benchmark of the edge-fit planner: seconds per step on a ~100,000-vertex segment,
and the coverage of the plans of the sample parts' truth meshes (before refinement).

Writes the tables to docs/bench/planner.md (atomically) and prints them. Target:
planning a 100,000-vertex segment takes under 5 s.
"""

from __future__ import annotations

import math
import platform
import sys
import time
from pathlib import Path

import numpy as np
import open3d as o3d
from scipy.spatial import Delaunay

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.atomic import write_text  # noqa: E402
from ndi_studio.coverage import judge  # noqa: E402
from ndi_studio.edgefit.planner import EdgeFitParams, plan_segment  # noqa: E402
from ndi_studio.samples.parts import make_part  # noqa: E402
from ndi_studio.types import Plan, ProbeSpec  # noqa: E402

TARGET_S = 5.0


def curved_panel(size: float = 300.0, h: float = 0.93, radius: float = 400.0) -> o3d.geometry.TriangleMesh:
    """A size × size mm cylindrical panel (axis along x, radius ``radius``) triangulated
    at ~h mm: a regular grid in (x, arc length), lifted onto the cylinder."""
    n = int(math.ceil(size / h)) + 1
    u = np.linspace(-size / 2, size / 2, n)
    uu, ss = np.meshgrid(u, u)
    uv = np.column_stack([uu.ravel(), ss.ravel()])
    tri = Delaunay(uv).simplices
    phi = uv[:, 1] / radius
    xyz = np.column_stack([350.0 + uv[:, 0], radius * np.sin(phi), 80.0 - radius + radius * np.cos(phi)])
    n3 = np.cross(xyz[tri[:, 1]] - xyz[tri[:, 0]], xyz[tri[:, 2]] - xyz[tri[:, 0]])
    down = n3[:, 2] < 0
    tri[down] = tri[down][:, ::-1]
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(xyz), o3d.utility.Vector3iVector(tri.astype(np.int32)))


def main() -> int:
    probe = ProbeSpec()
    mesh = curved_panel()
    nv, nt = len(mesh.vertices), len(mesh.triangles)
    plan_segment(mesh, probe)  # warm-up (imports, solver set-up)
    runs = []
    for _ in range(3):
        tm: dict[str, float] = {}
        t = time.perf_counter()
        seg = plan_segment(mesh, probe, EdgeFitParams(), timings=tm)
        tm["total"] = time.perf_counter() - t
        runs.append(tm)
    best = min(runs, key=lambda r: r["total"])
    lines = [
        "## Edge-fit planner (`bench/bench_planner.py`)",
        "",
        f"Segment: 300 × 300 mm cylindrical panel (R 400 mm), {nv:,} vertices, {nt:,} triangles; "
        f"probe w = {probe.scan_width:g} mm, b = {probe.breadth:g} mm, d = b. Best of 3 runs after a warm-up; "
        f"{platform.machine()}, Python {platform.python_version()}.",
        f"Result: N = {seg.diagnostics['n_passes']}, {sum(len(p) for p in seg.passes)} pass points.",
        "",
        "| step | seconds |",
        "| --- | ---: |",
    ]
    for k, v in best.items():
        if k != "total":
            lines.append(f"| {k} | {v:.3f} |")
    ok = best["total"] < TARGET_S
    lines.append(f"| **total** | **{best['total']:.2f}** (target < {TARGET_S:g} s: {'met' if ok else 'NOT met'}) |")
    lines += [
        "",
        "Sample parts, truth meshes, plan before any refinement, judged by `ndi_studio.coverage.judge`:",
        "",
        "| part | vertices | N | plan s | coverage | edge coverage | fallback |",
        "| --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for name in ("plate", "airfoil", "stiffener", "taper", "nosecone", "plate_hole"):
        part = make_part(name)
        t = time.perf_counter()
        s = plan_segment(part.mesh, probe)
        dt = time.perf_counter() - t
        r = judge(part.mesh, Plan(probe, [s]))
        lines.append(f"| {name} | {len(part.mesh.vertices):,} | {s.diagnostics['n_passes']} | {dt:.2f} | "
                     f"{100 * r.coverage:.2f} % | {100 * r.edge_coverage:.2f} % | "
                     f"{'yes' if s.diagnostics['fallback'] else 'no'} |")
    text = "\n".join(lines) + "\n"
    write_text(ROOT / "docs" / "bench" / "planner.md", text)
    print(text)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
