"""The selector of issue 39 (ndi_studio/refine/selection) against today's refinement,
on generated parts: a measurement, not wired into the job.

Per seed, :func:`ndi_studio.samples.random_parts.random_part` draws a part; its scan
is simulated and run through the job's pipeline up to the ``refine`` stage (load →
mesh → segment → plan → refine, no robot fit). The candidate library of each
well-posed segment is: today's refined passes (planned and supplementary, every point
set to scan), the edge-fit planner's passes and, where the job planned one, its pass
count with one pass fewer. The selector chooses among all segments' candidates at once
on the measured part (coverage targets 99 % / 98 %; crossings within each segment), the chosen passes are routed
(:func:`ndi_studio.refine.route.route_plan`), and both plans are judged on the
measured part with :func:`ndi_studio.coverage.judge` (the judge's inspection time:
scan + transit + pass starts).

Prints a table: today's and the selected plan's inspection time, coverage, edge
coverage, redundancy and passes on the mesh (and the selector's own coverage figures,
before the route); the selection's gap, atoms, columns and
solve time. Usage:
``python bench/bench_selection.py [--seeds 0-4]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import open3d as o3d

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.config import default_cell  # noqa: E402
from ndi_studio.coverage import judge  # noqa: E402
from ndi_studio.job.options import PlanOptions  # noqa: E402
from ndi_studio.job.pipeline import Pipeline  # noqa: E402
from ndi_studio.job.steps import new_job, surface  # noqa: E402
from ndi_studio.refine.pass_atlas import PassAtlas  # noqa: E402
from ndi_studio.refine.route import route_plan  # noqa: E402
from ndi_studio.refine.selection import SelectionParams, select_passes  # noqa: E402
from ndi_studio.refine.selection.crossings import grouped_crossing_moves  # noqa: E402
from ndi_studio.samples.random_parts import random_part  # noqa: E402
from ndi_studio.samples.scanner import simulate_scan  # noqa: E402
from ndi_studio.surface.directions import ScanAxes, scan_axes  # noqa: E402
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


def selected_plan(job, model, params: SelectionParams) -> tuple[Plan, dict]:
    """Today's segments with their passes selected from the libraries, all segments
    together on the measured part ``model`` (a footprint over a seam stands on the
    neighbour, as in today's refinement; crossings within each segment, in its scan
    frame); the certificate and what was chosen."""
    cands, group, axes_of = [], [], {}
    for seg in job.refined.segments:
        sid = int(seg.id)
        mesh = next((s.mesh for s in job.segments if int(s.id) == sid), None)
        ax = ScanAxes.from_dict(seg.diagnostics.get("axes") or {})
        if ax is None and mesh is not None:
            ax = scan_axes(np.asarray(mesh.vertices), np.asarray(mesh.triangles))
        lib = library(job, sid)
        cands += lib
        group += [sid] * len(lib)
        axes_of[sid] = ax
    atlases = [PassAtlas(model, p, job.probe) for p in cands]
    sel = select_passes(model, cands, atlases, job.probe, job.cell.speeds, params,
                        crossings=grouped_crossing_moves(cands, group, axes_of))
    segs = [SegmentPlan(seg.id, [sel.passes[i] for i, k in enumerate(sel.used) if group[k] == int(seg.id)],
                        seg.diagnostics) for seg in job.refined.segments]
    tot = {**sel.certificate, "mode": sel.mode, "chosen": f"{len(cands)}->{len(sel.used)}",
           "model": f"{sel.coverage:.4f} / {sel.edge_coverage or 0:.4f}"}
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
    plan, tot = selected_plan(job, model, params)
    sel_s = time.perf_counter() - t
    new = judge(model, plan, job.cell.speeds)
    return {"seed": seed, "today": today, "new": new, "tot": tot, "select_s": sel_s}


def row(r: dict) -> str:
    a, b, t = r["today"], r["new"], r["tot"]
    return (f"| {r['seed']} | {a.inspection_time_s:.1f} | {b.inspection_time_s:.1f} | "
            f"{a.coverage:.4f} / {a.edge_coverage or 0:.4f} | {b.coverage:.4f} / {b.edge_coverage or 0:.4f} | {t['model']} | "
            f"{a.redundant:.3f} / {b.redundant:.3f} | {a.passes} / {b.passes} | {t['gap']:.4f} | {t['atoms']} | "
            f"{t['columns']} | {t['solve_s']:.2f} | {r['select_s']:.1f} | {t['mode']} {t['status']} {t['chosen']} |")


def seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs" / "bench" / "selection.md"),
                    help="the Markdown table written (default docs/bench/selection.md)")
    args = ap.parse_args(argv)
    params = SelectionParams()
    lines = ["| seed | today s | selected s | today cov / edge | selected cov / edge | selector's own cov / edge "
             "| redundant today / sel "
             "| passes today / sel | gap | atoms | columns | solve s | select s (incl. atlases) | mode, status, candidates |",
             "|" + " --- |" * 14]
    print("\n".join(lines))
    with tempfile.TemporaryDirectory() as tmp:
        for s in seeds(args.seeds):
            lines.append(row(run_seed(s, Path(tmp), params)))
            print(lines[-1], flush=True)
    head = ["# The selector against today's refinement (issue 39, step 2)", "",
            f"`python bench/bench_selection.py --seeds {args.seeds}`: generated parts, the library of today's refined "
            "passes, the edge-fit passes and the plan with one pass fewer, selected together on the measured mesh, "
            "routed and judged on it. Not yet in the job.", ""]
    Path(args.out).write_text("\n".join(head + lines) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
