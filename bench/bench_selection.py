"""The selector of issue 39 (ndi_studio/refine/selection) against today's refinement,
on generated parts: a measurement, not wired into the job.

Per seed, :func:`ndi_studio.samples.random_parts.random_part` draws a part; its scan
is simulated and run through the job's pipeline up to the ``refine`` stage (load →
mesh → segment → plan → refine, no robot fit). The candidate library of each
well-posed segment is: today's refined passes (planned and supplementary, every point
set to scan), the edge-fit planner's passes and, where the job planned one, its pass
count with one pass fewer. The selector chooses among them on the segment's measured
surface (coverage targets 99 % / 98 %), the chosen passes are routed
(:func:`ndi_studio.refine.route.route_plan`), and both plans are judged on the
measured part with :func:`ndi_studio.coverage.judge` (the judge's inspection time:
scan + transit + pass starts).

Prints a table: today's and the selected plan's inspection time, coverage, edge
coverage, redundancy and passes on the mesh; the selection's gap, atoms, columns and
solve time (summed over segments; the gap is the largest). Usage:
``python bench/bench_selection.py [--seeds 0-4]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import open3d as o3d

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.config import default_cell  # noqa: E402
from ndi_studio.coverage import judge  # noqa: E402
from ndi_studio.job.options import PlanOptions  # noqa: E402
from ndi_studio.job.pipeline import Pipeline  # noqa: E402
from ndi_studio.job.steps import new_job, surface  # noqa: E402
from ndi_studio.refine.chain import measured_surface  # noqa: E402
from ndi_studio.refine.pass_atlas import PassAtlas  # noqa: E402
from ndi_studio.refine.route import route_plan  # noqa: E402
from ndi_studio.refine.selection import SelectionParams, select_passes  # noqa: E402
from ndi_studio.samples.random_parts import random_part  # noqa: E402
from ndi_studio.samples.scanner import simulate_scan  # noqa: E402
from ndi_studio.surface.directions import ScanAxes  # noqa: E402
from ndi_studio.types import Pass, Plan, SegmentPlan  # noqa: E402


def library(job, sid: int) -> list[Pass]:
    """The candidates of segment ``sid`` (module docstring), each of two points or more."""
    out = []
    for plan in (job.refined, job.planned, job.planned_fewer):
        if plan is None:
            continue
        for seg in plan.segments:
            if int(seg.id) == sid:
                out += [p.like(p.points.copy(), p.quats.copy(), [True] * len(p)) for p in seg.passes if len(p) >= 2]
    return out


def selected_plan(job, params: SelectionParams) -> tuple[Plan, dict]:
    """Today's segments with their passes selected from the library; the summed
    certificate (the largest gap)."""
    unmeasured = job.part.mesh_report.repair.unmeasured_centroids
    segs, tot = [], {"gap": 0.0, "atoms": 0, "columns": 0, "solve_s": 0.0, "modes": []}
    for seg in job.refined.segments:
        mesh = next((s.mesh for s in job.segments if int(s.id) == int(seg.id) and s.ok), None)
        cands = library(job, int(seg.id))
        if mesh is None or not cands:
            segs.append(seg)
            continue
        model = measured_surface(mesh, unmeasured)
        atlases = [PassAtlas(model, p, job.probe) for p in cands]
        sel = select_passes(model, cands, atlases, job.probe, job.cell.speeds, params,
                            axes=ScanAxes.from_dict(seg.diagnostics.get("axes") or {}))
        c = sel.certificate
        tot["gap"] = max(tot["gap"], c["gap"])
        for k in ("atoms", "columns", "solve_s"):
            tot[k] += c[k]
        tot["modes"].append(f"{sel.mode}:{c['status']}:{len(cands)}->{len(sel.used)}")
        segs.append(SegmentPlan(seg.id, sel.passes, seg.diagnostics))
    return route_plan(Plan(job.refined.probe, segs, job.refined.extras)), tot


def run_seed(seed: int, tmp: Path, params: SelectionParams) -> dict:
    rs = random_part(seed)
    sim = simulate_scan(rs.part, rs.scan)
    scan = tmp / f"random_{seed}.ply"
    o3d.io.write_point_cloud(str(scan), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sim.points)))
    opts = PlanOptions(picture=False, rapid=False)
    job = new_job(scan, default_cell(), opts)
    Pipeline.for_options(opts).run(job, stop="refine")
    model = surface(job)
    today = judge(model, job.refined, job.cell.speeds)
    t = time.perf_counter()
    plan, tot = selected_plan(job, params)
    sel_s = time.perf_counter() - t
    new = judge(model, plan, job.cell.speeds)
    return {"seed": seed, "today": today, "new": new, "tot": tot, "select_s": sel_s}


def row(r: dict) -> str:
    a, b, t = r["today"], r["new"], r["tot"]
    return (f"| {r['seed']} | {a.inspection_time_s:.1f} | {b.inspection_time_s:.1f} | "
            f"{a.coverage:.4f} / {a.edge_coverage or 0:.4f} | {b.coverage:.4f} / {b.edge_coverage or 0:.4f} | "
            f"{a.redundant:.3f} / {b.redundant:.3f} | {a.passes} / {b.passes} | {t['gap']:.4f} | {t['atoms']} | "
            f"{t['columns']} | {t['solve_s']:.2f} | {r['select_s']:.1f} | {' '.join(t['modes'])} |")


def seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-4")
    args = ap.parse_args(argv)
    params = SelectionParams()
    print("| seed | today s | selected s | today cov / edge | selected cov / edge | redundant today / sel "
          "| passes today / sel | gap | atoms | columns | solve s | select s (incl. atlases) | per segment |")
    print("|" + " --- |" * 13)
    with tempfile.TemporaryDirectory() as tmp:
        for s in seeds(args.seeds):
            print(row(run_seed(s, Path(tmp), params)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
