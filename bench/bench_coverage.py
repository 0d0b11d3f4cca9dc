"""Coverage benchmark: every sample part, from its simulated scan, planned with every
method and refinement switch, judged against the part's TRUE surface.

For each sample part: simulate the scan (``ScanParams()``, seed 0; ``--table`` adds
table and fixture), run ``scan_to_segments`` (import, clean, mesh, segment), plan the
segments that pass the preconditions with

- ``edgefit`` as planned, then ``+ refine`` (potential field), ``+ redundancy``,
  ``full`` (+ coverage fill: the guarantee) and ``full --no-refine``;
- the baselines ``raster`` [1] and ``propagate`` [2], as planned and with the full
  refinement,

and judge each plan with ``ndi_studio.coverage.judge`` on ``make_part(name).mesh`` (the
plan is made on the scanned mesh, measured on the truth). A second table times the
scan map and the refinement on a 100,000-vertex segment with 5,000 pass points.

Writes docs/bench/coverage.md (atomically; ``bench/run_all.py coverage`` also collects
it into docs/benchmarks.md) and the scan-map pictures docs/img/scanmap_<part>_before.png
/ _after.png of a hard part (the edge-fit plan before and after refinement, on the true
surface). Usage: ``python bench/bench_coverage.py [--parts a,b] [--table]
[--picture-part taper] [--no-pictures]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import open3d as o3d

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.atomic import write_text  # noqa: E402
from ndi_studio.config import default_cell  # noqa: E402
from ndi_studio.coverage import SurfaceModel  # noqa: E402
from ndi_studio.job.options import PlanOptions  # noqa: E402
from ndi_studio.job.pipeline import Pipeline  # noqa: E402
from ndi_studio.job.steps import Job, new_job  # noqa: E402
from ndi_studio.samples.parts import PART_NAMES, make_part  # noqa: E402
from ndi_studio.samples.scanner import ScanParams, simulate_scan  # noqa: E402
from ndi_studio.scan.importer import scan_from_arrays  # noqa: E402
from ndi_studio.types import ProbeSpec  # noqa: E402

TARGETS = {"coverage": 0.99, "edge_coverage": 0.98, "redundant": 0.25, "efficiency": 0.80}
SPEED_TARGET_S = 5.0
PART_TARGET_S = 20.0

# (label, method, refinement switches or None for the plan as made)
VARIANTS = [
    ("edgefit", "edgefit", None),
    ("edgefit + refine", "edgefit", dict(refine=True, redundancy=False, fill=False)),
    ("edgefit + refine + redundancy", "edgefit", dict(refine=True, redundancy=True, fill=False)),
    ("**edgefit full** (+ fill)", "edgefit", dict(refine=True, redundancy=True, fill=True)),
    ("edgefit full --no-refine", "edgefit", dict(refine=False, redundancy=True, fill=True)),
    ("raster [1]", "raster", None),
    ("raster + full refinement", "raster", dict(refine=True, redundancy=True, fill=True)),
    ("propagate [2]", "propagate", None),
    ("propagate + full refinement", "propagate", dict(refine=True, redundancy=True, fill=True)),
]
FULL = "**edgefit full** (+ fill)"


def pct(v) -> str:
    return "n/a" if v is None else f"{100 * v:.2f} %"


def _fork(job: Job, **options) -> Job:
    """A copy of ``job`` with other options, its own notes and timings."""
    return dataclasses.replace(job, options=dataclasses.replace(job.options, **options), notes=list(job.notes),
                               seconds=dict(job.seconds), files={})


def run_part(name: str, probe: ProbeSpec, table: bool, speeds, pictures: dict) -> dict:
    """The six variants of one sample through the job's own steps (as `plan` runs
    them: the same mesh, segments, planners and modifiers), judged on the true surface."""
    part = make_part(name)
    truth = SurfaceModel.from_mesh(part.mesh)
    t = time.perf_counter()
    sim = simulate_scan(part, ScanParams(table=table))
    cell = dataclasses.replace(default_cell(), speeds=speeds)
    cell = dataclasses.replace(cell, probe=dataclasses.replace(cell.probe, scan_width=probe.scan_width,
                                                               breadth=probe.breadth))
    options = PlanOptions(picture=False, rapid=False)
    job = new_job(name, cell, options)
    pipeline = Pipeline.for_options(options)
    pipeline.run(job, stop="segment", kwargs={"load": {"scan": scan_from_arrays(sim.points, source=name)}})
    t_seg = time.perf_counter() - t
    ok = [s for s in job.segments if s.ok]
    out = {"part": name, "scan_points": len(sim.points), "segments": len(job.segments), "segments_ok": len(ok),
           "scan_to_segments_s": t_seg, "rows": []}
    planned: dict[str, Job] = {}
    for method in ("edgefit", "raster", "propagate"):
        j = _fork(job, method=method)
        pipeline.run_stage(j, "plan")
        planned[method] = j
    for label, method, steps in VARIANTS:
        base = planned[method]
        t_plan = base.seconds["plan_s"]
        t_ref = 0.0
        unc = 0.0
        supp = 0
        j = _fork(base, **(steps or {}))
        if steps is not None:
            pipeline.run_stage(j, "refine")
            t_ref = j.seconds["refine_s"]
            unc = j.refine_report["totals"]["uncovered_area_mm2"]
            supp = j.refine_report["totals"]["supplementary_passes"]
        pipeline.run_stage(j, "judge", model=truth)
        r = j.coverage
        d = r.to_dict()
        row = dict(label=label, method=method, plan_s=t_plan, refine_s=t_ref, uncovered_seg_mm2=unc,
                   supplementary=supp, **d)
        out["rows"].append(row)
        if name in pictures and label in ("edgefit", FULL):
            pictures[name][label] = (j.plan, r)
        print(f"  {name:10s} {label:32s} cov {pct(d['coverage'])}  edge {pct(d['edge_coverage'])}  "
              f"red {pct(d['redundant'])}  eff {d['efficiency']:.3f}  passes {d['passes']}  "
              f"time {d['inspection_time_s']:.1f} s  plan {t_plan:.1f} s  refine {t_ref:.1f} s", flush=True)
    out["area_mm2"] = truth.total_area
    return out, truth


def speed_case(n_points: int = 5000) -> dict:
    """Scan map + refinement on a ~100,000-vertex curved panel with ~5,000 pass points."""
    from scipy.spatial import Delaunay

    from ndi_studio.baselines.raster import RasterParams, plan_raster
    from ndi_studio.coverage import SurfaceModel as SM
    from ndi_studio.surface.directions import scan_axes
    from ndi_studio.surface.poses import SurfaceQuery
    from ndi_studio.refine.chain import RefineParams, edge_passes, refine_plan
    from ndi_studio.refine.potential_field import FieldParams, apply_potential_field
    from ndi_studio.refine.redundancy import decomposition_order, mark_redundant
    from ndi_studio.refine.scan_map import ScanMap

    size, h, radius = 300.0, 0.95, 400.0
    n = int(math.ceil(size / h)) + 1
    u = np.linspace(-size / 2, size / 2, n)
    uu, ss = np.meshgrid(u, u)
    uv = np.column_stack([uu.ravel(), ss.ravel()])
    tri = Delaunay(uv).simplices
    phi = uv[:, 1] / radius
    xyz = np.column_stack([350.0 + uv[:, 0], radius * np.sin(phi), 80.0 - radius + radius * np.cos(phi)])
    nz = np.cross(xyz[tri[:, 1]] - xyz[tri[:, 0]], xyz[tri[:, 2]] - xyz[tri[:, 0]])[:, 2]
    tri[nz < 0] = tri[nz < 0][:, ::-1]
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(xyz), o3d.utility.Vector3iVector(tri.astype(np.int32)))
    probe = ProbeSpec()
    first = plan_raster([mesh], probe, RasterParams(spacing=1.0))
    length = sum(float(np.linalg.norm(np.diff(p.points, axis=0), axis=1).sum()) for p in first.passes())
    spacing = length / (n_points - len(first.passes()))      # ~n_points points in all
    plan = plan_raster([mesh], probe, RasterParams(spacing=spacing))
    passes = plan.passes()
    pts = sum(len(p) for p in passes)
    best = None
    for _ in range(3):          # best of three: the machine is shared with other jobs
        sec = {}
        t = time.perf_counter()
        model = SM.from_mesh(mesh)
        axes = scan_axes(model.vertices, model.triangles)
        query = SurfaceQuery(model.vertices, model.triangles, axes.v3)
        sec["setup (judge surface, ray scene, k-d trees)"] = time.perf_counter() - t
        t = time.perf_counter()
        smap = ScanMap(query, probe, model)
        smap.set_passes(passes)
        sec["scan map (k-d tree, footprints, counts)"] = time.perf_counter() - t
        t = time.perf_counter()
        held = edge_passes(passes, axes.v2, axes.origin, 0.25 * probe.scan_width)
        _, frep = apply_potential_field(smap, query, held, FieldParams())
        sec["potential field (eq. 6), incremental"] = time.perf_counter() - t
        t = time.perf_counter()
        mark_redundant(smap, decomposition_order(smap.passes, axes.v2, axes.origin))
        sec["redundancy marking (binary order)"] = time.perf_counter() - t
        if best is None or sum(sec.values()) < sum(best.values()):
            best = sec
    sec = best
    paper = sum(sec.values())
    t = time.perf_counter()
    _, rep = refine_plan(plan, [mesh], probe, RefineParams())
    full = time.perf_counter() - t
    return {"vertices": len(mesh.vertices), "triangles": len(mesh.triangles), "points": pts, "passes": len(passes),
            "spacing": spacing, "seconds": sec, "paper_total": paper, "full_total": full, "full_split": rep.seconds,
            "field": frep.to_dict()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default=",".join(PART_NAMES))
    ap.add_argument("--table", action="store_true", help="scan the parts on their table and fixture")
    ap.add_argument("--picture-part", default="taper")
    ap.add_argument("--no-pictures", action="store_true")
    ap.add_argument("--no-speed", action="store_true")
    args = ap.parse_args(argv)
    probe = default_cell().probe_spec()
    speeds = default_cell().speeds
    names = [n for n in args.parts.split(",") if n]
    pictures = {} if args.no_pictures else {args.picture_part: {}}
    results, truths = [], {}
    for name in names:
        print(f"== {name}", flush=True)
        r, truth = run_part(name, probe, args.table, speeds, pictures)
        results.append(r)
        truths[name] = truth
    speed = None if args.no_speed else speed_case()
    pics = []
    for name, got in pictures.items():
        if name not in truths or len(got) < 2:
            continue
        from ndi_studio.scanmap_render import render_scan_map

        for label, tag in (("edgefit", "before"), (FULL, "after")):
            plan, r = got[label]
            path = ROOT / "docs" / "img" / f"scanmap_{name}_{tag}.png"
            used = render_scan_map(truths[name], r, plan, path,
                                   title=f"{name}: edge-fit plan {'before' if tag == 'before' else 'after'} "
                                         "refinement (true surface)")
            pics.append((path, used))
    text = report(results, speed, pics, args.table)
    write_text(ROOT / "docs" / "bench" / "coverage.md", text)
    print(text)
    return 0


def report(results, speed, pics, table: bool) -> str:
    L = ["## Coverage on the true surfaces (`bench/bench_coverage.py`)", ""]
    L.append(f"Every sample part scanned by the simulated scanner (`ScanParams()`, seed 0, 0.5 mm grid, 0.05 mm "
             f"noise, 0.1 % outliers{', on its table and fixture' if table else ''}), then `scan_to_segments` "
             f"(thinned to {PlanOptions().mesh_spacing:g} mm and meshed as `ndi-studio plan` does), "
             "planned on the scanned segments, **judged on the part's true surface** with the coverage model "
             "(`ndi_studio.coverage.judge`; default cell: probe 32 × 10 mm, scan 50 mm/s, transit 250 mm/s, "
             f"2 s per pass start). Machine: {platform.machine()}, {os.cpu_count()} cores, Python "
             f"{platform.python_version()} (shared with other jobs while measured: times are indicative).")
    L.append("")
    L.append("### Headline: the paper's method with the guarantee against its two baselines")
    L.append("")
    L.append("| part | method | coverage | edge coverage | redundant | efficiency | scan / bound | inspection s | passes |")
    L.append("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in results:
        for row in r["rows"]:
            if row["label"] in (FULL, "raster [1]", "propagate [2]"):
                L.append(f"| {r['part']} | {row['label']} | {pct(row['coverage'])} | {pct(row['edge_coverage'])} | "
                         f"{pct(row['redundant'])} | {row['efficiency']:.3f} | {row['scan_length_over_bound']:.2f} | "
                         f"{row['inspection_time_s']:.1f} | {row['passes']} |")
    L.append("")
    L.append("### Every variant")
    L.append("")
    L.append("Scan length against the plain lower bound area / w; planning time = scan→segments (shared by all "
             "rows of a part) + planner + refinement; *uncovered* is what the refinement lists as not coverable "
             "on the scanned segments (mm²; with the fill off, what it left red); *supp.* the supplementary passes it added (after joining).")
    L.append("")
    L.append("| part | variant | coverage | edge cov. | redundant | efficiency | scan mm | scan / bound | "
             "inspection s | passes | supp. | uncovered mm² | scan→seg s | plan s | refine s |")
    L.append("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in results:
        for row in r["rows"]:
            L.append(f"| {r['part']} | {row['label']} | {pct(row['coverage'])} | {pct(row['edge_coverage'])} | "
                     f"{pct(row['redundant'])} | {row['efficiency']:.3f} | {row['scan_length_mm']:.0f} | "
                     f"{row['scan_length_over_bound']:.2f} | {row['inspection_time_s']:.1f} | {row['passes']} | "
                     f"{row['supplementary']} | {row['uncovered_seg_mm2']:.0f} | {r['scan_to_segments_s']:.1f} | "
                     f"{row['plan_s']:.1f} | {row['refine_s']:.1f} |")
    L.append("")
    L.append("### Targets (edgefit + refinement + guarantee, true surfaces)")
    L.append("")
    L.append("| part | coverage ≥ 99 % | edge ≥ 98 % | redundant ≤ 25 % | efficiency ≥ 0.80 | scan → refined plan < 20 s |")
    L.append("| --- | --- | --- | --- | --- | --- |")
    for r in results:
        row = next(x for x in r["rows"] if x["label"] == FULL)
        total = r["scan_to_segments_s"] + row["plan_s"] + row["refine_s"]

        def mark(ok, txt):
            return f"{'met' if ok else '**missed**'} ({txt})"
        eff = f"{row['efficiency']:.3f}"
        L.append(f"| {r['part']} | {mark(row['coverage'] >= TARGETS['coverage'], pct(row['coverage']))} | "
                 f"{mark((row['edge_coverage'] or 0) >= TARGETS['edge_coverage'], pct(row['edge_coverage']))} | "
                 f"{mark(row['redundant'] <= TARGETS['redundant'], pct(row['redundant']))} | "
                 f"{mark(row['efficiency'] >= TARGETS['efficiency'], eff)} | "
                 f"{mark(total < PART_TARGET_S, f'{total:.1f} s')} |")
    L.append("")
    if speed is not None:
        L.append("### Scan map and refinement speed")
        L.append("")
        L.append(f"Curved panel 300 × 300 mm (R 400 mm): {speed['vertices']:,} vertices, {speed['triangles']:,} "
                 f"triangles; raster plan with {speed['passes']} passes, {speed['points']:,} pass points "
                 f"({speed['spacing']:.2f} mm apart). Target: scan map + refinement < {SPEED_TARGET_S:g} s. "
                 "Best of three runs for the paper's steps; one run of the whole `refine_plan`.")
        L.append("")
        L.append("| step | seconds |")
        L.append("| --- | ---: |")
        for k, v in speed["seconds"].items():
            L.append(f"| {k} | {v:.2f} |")
        ok = speed["paper_total"] < SPEED_TARGET_S
        no_setup = speed["paper_total"] - speed["seconds"]["setup (judge surface, ray scene, k-d trees)"]
        L.append(f"| **scan map + refinement (paper Sec. IV)** | **{speed['paper_total']:.2f}** "
                 f"({'met' if ok else 'NOT met'}; {no_setup:.2f} without the setup) |")
        split = ", ".join(f"{k} {v:.2f}" for k, v in speed["full_split"].items())
        L.append(f"| whole `refine_plan` with the judge checks and the fill | {speed['full_total']:.2f} ({split}) |")
        L.append("")
    if pics:
        L.append("### Scan maps")
        L.append("")
        for path, used in pics:
            L.append(f"![{path.stem}](../img/{path.name}) (renderer: {used})")
        L.append("")
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    sys.exit(main())
