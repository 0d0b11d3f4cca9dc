"""Benchmark of scan → mesh → segments (paper Sec. III-A) on ~200,000-point scans.

Each case is a simulated scan (``ndi_studio.samples.scanner``) written to a binary PLY;
a fresh Python process then runs ``scan_to_segments`` on the file (import, clean, mesh,
segment) and reports seconds per stage and its peak resident memory
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``, which includes the interpreter, numpy
and Open3D themselves). Target: under 10 s and 2 GB for a 200,000-point scan on this
2-core machine. Writes docs/bench/mesh.md atomically and prints the table.

Usage: ``python bench/bench_mesh.py`` (``--child FILE`` is the worker mode).
"""

from __future__ import annotations

import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

TARGET_S = 10.0
TARGET_MB = 2048.0
N_POINTS = 200_000


def child(path: str) -> int:
    import numpy as np

    from ndi_studio.job.chain import scan_to_segments

    t = time.perf_counter()
    res = scan_to_segments(path, units="mm", hand_eye=np.eye(4))
    total = time.perf_counter() - t
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out = dict(res.seconds, total=total, rss_mb=rss_mb, points=res.scan["points"],
               kept=res.clean.kept_points, triangles=res.mesh_report.triangles, area=res.mesh_report.area,
               segments=len(res.segments), ok=sum(s.ok for s in res.segments),
               ball_pivoting=res.mesh_report.seconds.get("ball_pivoting", 0.0))
    print(json.dumps(out))
    return 0


def _cases():
    """(label, part, ScanParams) with ~N_POINTS points in the scan."""
    from ndi_studio.samples.parts import make_part
    from ndi_studio.samples.scanner import ScanParams

    plate = make_part("plate")
    airfoil = make_part("airfoil")
    hole = make_part("plate_hole")
    # a table scan sees the table around the part too: ~3.4x the part's points at one spacing
    return [
        ("plate, part only", plate, ScanParams(spacing=math.sqrt(plate.area / N_POINTS))),
        ("airfoil, part only", airfoil, ScanParams(spacing=math.sqrt(airfoil.area / N_POINTS) * 0.97)),
        ("plate_hole on table + fixture", hole, ScanParams(spacing=0.845, table=True)),
    ]


def main() -> int:
    import open3d as o3d

    from ndi_studio.atomic import write_text
    from ndi_studio.samples.scanner import simulate_scan

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, part, sp in _cases():
            sim = simulate_scan(part, sp)
            path = Path(tmp) / f"{part.name}.ply"
            o3d.io.write_point_cloud(str(path), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sim.points)))
            best = None
            for _ in range(2):  # best of two fresh processes
                r = subprocess.run([sys.executable, __file__, "--child", str(path)], capture_output=True, text=True,
                                   cwd=ROOT)
                if r.returncode:
                    sys.stderr.write(r.stderr)
                    return 1
                fig = json.loads(r.stdout.strip().splitlines()[-1])
                if best is None or fig["total"] < best["total"]:
                    best = fig
            best["label"], best["spacing"] = label, sp.spacing
            rows.append(best)
            print(f"{label}: {best['points']} points, {best['total']:.2f} s, {best['rss_mb']:.0f} MB", flush=True)
    ok = all(r["total"] < TARGET_S and r["rss_mb"] < TARGET_MB for r in rows)
    lines = [
        "## Scan → mesh → segments (`bench/bench_mesh.py`)\n",
        f"Simulated scans (0.05 mm noise, 0.1 % outliers) written to PLY, then `scan_to_segments` in a fresh "
        f"process: import, clean (outliers, table, steep faces, clusters), ball-pivoting mesh + repair, Morse "
        f"segmentation + precondition checks. Best of two runs. Peak RSS includes Python, numpy and Open3D. "
        f"Target: < {TARGET_S:g} s and < {TARGET_MB / 1024:g} GB for a {N_POINTS:,}-point scan. "
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}.\n",
        "| scan | spacing mm | points | kept | triangles | import s | clean s | mesh s (BPA) | segment s | "
        "total s | peak RSS MB | segments (ok) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        lines.append(f"| {r['label']} | {r['spacing']:.3f} | {r['points']:,} | {r['kept']:,} | {r['triangles']:,} | "
                     f"{r['import']:.2f} | {r['clean']:.2f} | {r['mesh']:.2f} ({r['ball_pivoting']:.2f}) | "
                     f"{r['segment']:.2f} | **{r['total']:.2f}** | {r['rss_mb']:.0f} | {r['segments']} ({r['ok']}) |")
    lines.append("")
    lines.append(f"Target met: {'yes' if ok else 'NO'}.\n")
    text = "\n".join(lines)
    write_text(ROOT / "docs" / "bench" / "mesh.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--child":
        sys.exit(child(sys.argv[2]))
    sys.exit(main())
