"""Build random parts for a range of seeds, scan them, and tally what was drawn.

    python scripts/random_corpus.py [FIRST] [LAST]      (default 0 39)

Prints one line per seed (kinds, holes, build and scan seconds, points, mesh checks) and
the tally of outline kinds, variants and surface kinds. Lengths mm, base frame.
"""

from __future__ import annotations

import collections
import sys
import time

import numpy as np

from ndi_studio.samples.random_outlines import OUTLINE_KINDS
from ndi_studio.samples.random_parts import random_part
from ndi_studio.samples.random_surfaces import SURFACE_KINDS
from ndi_studio.samples.scanner import LABEL_PART, simulate_scan


def main(first: int = 0, last: int = 39) -> int:
    tally: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    builds, scans, points = [], [], []
    for seed in range(first, last + 1):
        t0 = time.perf_counter()
        s = random_part(seed)
        tb = time.perf_counter() - t0
        t0 = time.perf_counter()
        scan = simulate_scan(s.part, s.scan)
        ts = time.perf_counter() - t0
        o, f, sc = s.spec["outline"], s.spec["surface"], s.spec["scan"]
        p = s.part
        v, tri = p.vertices, p.triangles
        e = np.sort(np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
        e, cnt = np.unique(e, axis=0, return_counts=True)
        length = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
        bverts = np.unique(e[cnt == 1])
        bd = p.boundary_distance(v[bverts[:: max(1, len(bverts) // 400)]]).max()
        area_err = abs(p.mesh.get_surface_area() - p.area) / p.area
        builds.append(tb)
        scans.append(ts)
        points.append(len(scan.points))
        for key, val in (("outline", o["kind"]), ("outline variant", f"{o['kind']}/{o.get('variant')}"),
                         ("surface", f["kind"]), ("surface variant", f"{f['kind']}/{f.get('variant')}"),
                         ("holes", o["n_holes"]), ("table", sc["table"]), ("dropouts", len(sc["dropouts"])),
                         ("steep band", (sc["steep_band"] or {}).get("kind", "none")),
                         ("redrawn", s.attempt > 0)):
            tally[key][val] += 1
        pl = s.spec["placement"]
        print(f"{seed:3d} {o['kind']:<15} {str(o.get('variant')):<10} h{o['n_holes']} {f['kind']:<10} "
              f"{str(f.get('variant')):<9} slope {f['max_slope_deg']:5.1f} area {p.area:8.0f} "
              f"r {pl['centre_radius']:5.0f} rot {pl['rotation_deg']:6.1f} z {pl['lowest_z']:5.1f} "
              f"build {tb:5.2f}s scan {ts:5.2f}s pts {len(scan.points):7d} "
              f"(part {(scan.labels == LABEL_PART).sum():6d}) "
              f"sp {sc['spacing']:.3f} tab {int(sc['table'])} drop {len(sc['dropouts'])} "
              f"edge {np.median(length):.3f} [{length.min():.2f}, {length.max():.2f}] bd {bd:.1e} "
              f"area err {100 * area_err:.3f}% att {s.attempt}", flush=True)
    print()
    for key, c in tally.items():
        print(f"{key:<16} " + ", ".join(f"{k}: {n}" for k, n in sorted(c.items(), key=lambda kv: str(kv[0]))))
    missing = [k for k in OUTLINE_KINDS if k not in tally["outline"]] + \
              [k for k in SURFACE_KINDS if k not in tally["surface"]]
    print(f"build s: median {np.median(builds):.2f}, max {np.max(builds):.2f}; scan s: median {np.median(scans):.2f}, "
          f"max {np.max(scans):.2f}; points: min {min(points)}, median {int(np.median(points))}, max {max(points)}")
    print("missing kinds:", missing or "none")
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main(*(int(a) for a in sys.argv[1:3])))
