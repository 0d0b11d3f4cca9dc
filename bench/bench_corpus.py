"""The generated corpus: the whole `ndi-studio plan` job on parts nobody hand-picked.

Per seed, :func:`ndi_studio.samples.random_parts.random_part` draws a part (outline,
surface, placement in reach, scan artefacts) with an exact true surface; its scan is
simulated, written as a PLY point cloud and planned by ``run_plan`` (import → clean →
mesh → segment → edge-fit plan → refine + fill → robot fit → judge → RAPID), and the
plan is judged with ``ndi_studio.coverage.judge`` on the part's **true** mesh.

When the job writes no RAPID but suggests a placement, the scan is moved by the
suggested ``T`` and planned again: the row then says whether that re-plan wrote RAPID
(the target: RAPID written, or a placement with which the moved scan writes RAPID).

*scan → plan s*: import, clean, mesh, segment, plan, refine and robot fit (the judge on
the scan, the picture and RAPID excluded), as in the earlier coverage benchmarks.

Writes docs/bench/corpus.md. Usage:
``python bench/bench_corpus.py [--seeds 0-39] [--jobs 1]`` (one part at a time by
default, so the times are those of a 2-core machine running one job).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.atomic import write_text  # noqa: E402
from ndi_studio.config import default_cell  # noqa: E402
from ndi_studio.coverage import SurfaceModel, judge  # noqa: E402
from ndi_studio.errors import NdiError  # noqa: E402
from ndi_studio.job.options import PlanOptions  # noqa: E402
from ndi_studio.job.run import run_plan  # noqa: E402
from ndi_studio.planio import read_plan  # noqa: E402
from ndi_studio.samples.parts import PART_NAMES, make_part  # noqa: E402
from ndi_studio.samples.random_parts import random_part  # noqa: E402
from ndi_studio.samples.scanner import LABEL_PART, ScanParams, simulate_scan  # noqa: E402

PLAN_STEPS = ("import_s", "clean_s", "mesh_s", "segment_s", "plan_s", "refine_s", "robot_fit_s")


def _write_cloud(points: np.ndarray, path: Path) -> None:
    o3d.io.write_point_cloud(str(path), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)))


def _unscanned(part, sim, spacing: float) -> float:
    """Share of the true area (triangle centroids, area-weighted) farther than
    max(2 mm, 3 scan spacings) from every scan point of the part: what the scanner never
    saw (dropouts, a missing steep band), which no plan made from the scan can know."""
    v, t = part.vertices, part.triangles
    p = v[t]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    d, _ = cKDTree(sim.points[sim.labels == LABEL_PART]).query(p.mean(axis=1), workers=-1)
    return float(area[d > max(2.0, 3.0 * spacing)].sum() / area.sum())


def _scanned_truth(truth: SurfaceModel, cov, sim, spacing: float, w: float) -> dict:
    """Coverage and edge coverage on the *scanned truth*: the true surface within
    max(2 mm, 3 scan spacings) of a scan point of the part (what a plan made from the
    scan can know is there)."""
    d, _ = cKDTree(sim.points[sim.labels == LABEL_PART]).query(truth.centroids, workers=-1)
    seen = d <= max(2.0, 3.0 * spacing)
    a, got = truth.areas, cov.tri_inspected
    band = truth.edge_band(0.5 * w) & seen
    return {"coverage_seen": float(a[got & seen].sum() / max(a[seen].sum(), 1e-12)),
            "edge_seen": float(a[got & band].sum() / a[band].sum()) if band.any() else None}


def _job(scan: Path, out: Path) -> tuple[dict, str | None]:
    """(report.json, error text or None)."""
    try:
        run_plan(scan, out, default_cell(), PlanOptions(picture=False))
        err = None
    except NdiError as e:
        err = str(e)
    rep = out / "report.json"
    return (json.loads(rep.read_text()) if rep.exists() else {}), err


def _case(seed: int | str):
    """(name, SamplePart, ScanParams, row fields) of a generated seed or a named sample
    (scanned as ``make bench-coverage`` scans it: ``ScanParams()``, seed 0)."""
    if isinstance(seed, str):
        part = make_part(seed)
        return seed, part, ScanParams(), {"seed": seed, "outline": seed, "holes": part.n_holes,
                                           "surface": "sample", "table": False}
    rs = random_part(seed)
    o, s = rs.spec["outline"], rs.spec["surface"]
    return f"random_{seed}", rs.part, rs.scan, {
        "seed": seed, "outline": o["kind"] + (f" {o['variant']}" if o.get("variant") else ""),
        "holes": o.get("n_holes", 0), "surface": s["kind"] + (f" {s['variant']}" if s.get("variant") else ""),
        "table": bool(rs.spec["scan"]["table"])}


def run_seed(seed: int | str, tmp: str) -> dict:
    tmpd = Path(tmp)
    t0 = time.perf_counter()
    name, part, scan_params, fields = _case(seed)
    sim = simulate_scan(part, scan_params)
    scan = tmpd / f"{name}.ply"
    _write_cloud(sim.points, scan)
    out = tmpd / name
    rep, err = _job(scan, out)
    row = {**fields, "points": int(len(sim.points)), "area": float(part.area),
           "unscanned": _unscanned(part, sim, scan_params.spacing)}
    if not (out / "plan.json").exists():
        row.update(error=(err or "no plan").splitlines()[0][:120])
        return row
    plan = read_plan(out / "plan.json")
    truth = SurfaceModel.from_mesh(part.mesh)
    cov = judge(truth, plan, default_cell().speeds)
    fig = cov.to_dict()
    row.update(_scanned_truth(truth, cov, sim, scan_params.spacing, plan.probe.scan_width))
    fm = rep.get("figures_on_scanned_mesh") or {}
    row["edge_gap"] = (fm["edge_coverage"] - fig["edge_coverage"]
                       if fm.get("edge_coverage") is not None and fig["edge_coverage"] is not None else None)
    pat = rep.get("pattern") or {}
    bound = pat.get("redundant_bound")
    row.update(crossings=pat.get("crossings"), bound=bound,
               excess=None if bound is None else fig["redundant"] - bound,
               transit_over_scan=fig["transit_length_mm"] / fig["scan_length_mm"] if fig["scan_length_mm"] else None)
    sec = rep.get("seconds", {})
    row.update(segments=len(plan.segments), passes=sum(len(g.passes) for g in plan.segments),
               coverage=fig["coverage"], edge=fig["edge_coverage"], redundant=fig["redundant"],
               efficiency=fig["efficiency"], seconds=sum(sec.get(k, 0.0) for k in PLAN_STEPS),
               filled_gaps=len(rep.get("filled_gaps", []) or []),
               fits=len((rep.get("robot_fit") or {}).get("changed_passes", [])),
               reach=(rep.get("reachability") or {}).get("share"))
    given = {}
    for u in rep.get("uncovered", []):
        if u["reason"].startswith(("blocked by", "unreachable")):
            given[u["reason"]] = given.get(u["reason"], 0.0) + u["area_mm2"]
    row["given_up_mm2"] = sum(given.values())
    sp = rep.get("suggested_placement")
    if rep.get("rapid") and not given:
        row["rapid"] = "yes"
    elif rep.get("rapid"):
        row["rapid"] = "yes, leaving out " + ", ".join(f"{a:.0f} mm² {k}" for k, a in sorted(given.items()))
        row["partial"] = True
    if sp and (not rep.get("rapid") or given):
        moved = tmpd / f"{name}_moved.ply"
        pcd = o3d.io.read_point_cloud(str(scan))
        pcd.transform(np.asarray(sp["T"]))
        o3d.io.write_point_cloud(str(moved), pcd)
        rep2, err2 = _job(moved, tmpd / f"{name}_moved")
        left2 = sum(u["area_mm2"] for u in rep2.get("uncovered", [])
                    if u["reason"].startswith(("blocked by", "unreachable")))
        verdict = ("complete RAPID" if rep2.get("rapid") and left2 == 0 else
                   f"RAPID leaving out {left2:.0f} mm²" if rep2.get("rapid") else
                   "no RAPID: " + (err2 or "?").splitlines()[0][:60])
        row["rapid"] = (row["rapid"] + "; for all of it" if rep.get("rapid") else "") + \
            f" after move ({sp['instruction']}): {verdict}"
        row["placement_ok"] = bool(rep2.get("rapid")) and left2 == 0
    elif rep.get("setups"):
        u = rep.get("setups_union")
        what = (f"{len(rep['setups'])} setups, each with RAPID ({100 * u['coverage']:.2f} % / "
                f"{100 * u['edge_coverage']:.2f} % together; no single placement of the search makes every "
                "target feasible)" if u else f"{len(rep['setups'])} setups, refused")
        row["rapid"] = (row["rapid"] + "; for all of it: " if rep.get("rapid") else "") + what
        row["setups_ok"] = bool(u)
    elif not rep.get("rapid"):
        row["rapid"] = "no: " + (err or "?").splitlines()[0][:100]
    row["total_s"] = time.perf_counter() - t0
    return row


def _p(v, unit=" %"):
    return "–" if v is None else f"{100 * v:.2f}{unit}"


def _pct(v, q):
    return float(np.percentile(np.asarray(v, float), q)) if len(v) else float("nan")


def report(rows: list[dict], title: str = "Generated corpus") -> str:
    ok = [r for r in rows if "error" not in r]
    what = (f"{len(rows)} generated parts (seeds {rows[0]['seed']}–{rows[-1]['seed']}; "
            "`ndi-studio sample random --seed N`, each with its drawn scan)" if title.startswith("Generated")
            else f"the {len(rows)} sample parts (scanned with `ScanParams()`, seed 0, as `make bench-coverage` does)")
    flag = " --samples" if not title.startswith("Generated") else ""
    lines = [f"## {title}, the whole job (`bench/bench_corpus.py{flag}`)\n",
             f"The whole `ndi-studio plan` job on {what}, judged on their true "
             "surfaces. *s*: scan → refined plan (import, clean, mesh, segment, plan, refine, robot fit). "
             "*fits*: passes the robot fit ran another way; *gaps*: data gaps filled in the mesh.\n",
             "*unscanned*: share of the true area the simulated scan has no point within max(2 mm, 3 spacings) "
             "of (dropouts, a missing band on steep faces): no plan made from the scan can know it is there.\n",
             "*reach*: `report.json: reachability` — the share of the part's area with an inspection pose the robot "
             "reaches where the part lies.\n",
             "*coverage*, *edge*, *redundant*, *efficiency*: of the plan.json the job wrote, which is the program "
             "where the part lies: what the robot cannot inspect safely there (out of reach, or blocked by a fixture, "
             "the table or the part) is left out and listed, so a part lying partly out of reach scores low here and "
             "the *RAPID* column says what a move or setups would add.\n",
             "*on scanned truth*: coverage / edge on the true surface within max(2 mm, 3 spacings) of a scan point. "
             "*bound*: the redundancy the part's shape forces (`report.json: pattern.redundant_bound`: per segment, "
             "each slice across its scan direction needs ⌈W/w⌉ passes, overlapping by ⌈W/w⌉·w − W); *excess*: "
             "redundant − bound. *crossings*: inspecting moves crossing inside a segment, in its scan plane. "
             "*transit/scan*: transit length over scan length (the coverage model's, on the true surface). "
             "*mesh − truth*: edge coverage on the scanned mesh (report.json) less that on the true surface.\n",
             "| seed | outline | holes | surface | table | points | unscanned | segments | passes | coverage | edge | "
             "on scanned truth | redundant | bound | excess | efficiency | crossings | transit/scan | mesh − truth | s | "
             "gaps | fits | reach | RAPID |",
             "|" + "---|" * 24]
    for r in rows:
        head = (f"| {r['seed']} | {r['outline']} | {r['holes']} | {r['surface']} | {'yes' if r['table'] else 'no'} | "
                f"{r['points']:,} | {100 * r['unscanned']:.2f} % |")
        if "error" in r:
            lines.append(head + " |" * 16 + " error: " + r["error"] + " |")
            continue
        lines.append(head + f" {r['segments']} | {r['passes']} | {100 * r['coverage']:.2f} % | "
                     f"{100 * r['edge']:.2f} % | {_p(r.get('coverage_seen'))} / {_p(r.get('edge_seen'))} | "
                     f"{100 * r['redundant']:.2f} % | {_p(r.get('bound'))} | {_p(r.get('excess'), ' pts')} | "
                     f"{r['efficiency']:.3f} | {'–' if r.get('crossings') is None else r['crossings']} | "
                     f"{'–' if r.get('transit_over_scan') is None else format(r['transit_over_scan'], '.2f')} | "
                     f"{_p(r.get('edge_gap'), ' pts')} | "
                     f"{r['seconds']:.1f} | {r['filled_gaps']} | {r['fits']} | "
                     f"{'–' if r.get('reach') is None else format(100 * r['reach'], '.1f') + ' %'} | {r['rapid']} |")
    lines += ["", "| figure | min | 10th percentile | median |", "|---|---|---|---|"]
    for key, name, scale, unit in (("coverage", "coverage", 100, " %"), ("edge", "edge coverage", 100, " %"),
                                   ("redundant", "redundant", 100, " %"), ("efficiency", "efficiency", 1, ""),
                                   ("seconds", "scan → refined plan, s", 1, "")):
        v = [r[key] * scale for r in ok]
        lo = min(v) if v else float("nan")
        lines.append(f"| {name} | {lo:.2f}{unit} | {_pct(v, 10):.2f}{unit} | {_pct(v, 50):.2f}{unit} |")
    n = len(rows)
    good = sum(1 for r in ok if r["coverage"] >= 0.99 and r["edge"] >= 0.98)
    floor = sum(1 for r in ok if r["coverage"] >= 0.97 and r["edge"] >= 0.95)
    rapid = sum(1 for r in ok if r["rapid"] == "yes" or r.get("placement_ok") or r.get("setups_ok"))
    in_place = sum(1 for r in ok if r["rapid"] == "yes")
    partial = sum(1 for r in ok if r.get("partial"))
    full = [r for r in ok if r.get("reach") == 1.0]
    full_rapid = sum(1 for r in full if r["rapid"] == "yes")
    full_any = sum(1 for r in full if r["rapid"].startswith("yes"))
    med = {k: _pct([r[k] for r in ok], 50) for k in ("redundant", "efficiency", "seconds")}
    seen = [r for r in ok if r["unscanned"] <= 0.01]
    good_seen = sum(1 for r in seen if r["coverage"] >= 0.99 and r["edge"] >= 0.98)
    floor_seen = sum(1 for r in seen if r["coverage"] >= 0.97 and r["edge"] >= 0.95)
    lines += ["", "Targets (as measured):", "",
              f"- plan.json written: {len(ok)} of {n}; RAPID written, or a placement whose moved scan writes RAPID, "
              f"or setups each with RAPID: {rapid} of {n}",
              f"- RAPID at the scanned placement: {in_place + partial} of {n} ({in_place} complete, {partial} leaving "
              f"out what the robot cannot inspect safely there, listed with its reasons); of the {len(full)} parts "
              f"whose reachability is 100 %: {full_any} ({full_rapid} complete)",
              f"- coverage ≥ 99 % and edge ≥ 98 %: {good} of {n} ({100 * good / n:.0f} %; target ≥ 90 %)",
              f"- coverage ≥ 97 % and edge ≥ 95 %: {floor} of {n} (target: all)",
              f"- of the {len(seen)} parts whose scan saw at least 99 % of the true area: coverage ≥ 99 % and "
              f"edge ≥ 98 % on {good_seen}, coverage ≥ 97 % and edge ≥ 95 % on {floor_seen}",
              f"- median redundant {100 * med['redundant']:.2f} % (target ≤ 20 %); median efficiency "
              f"{med['efficiency']:.3f} (target ≥ 0.85); median scan → refined plan {med['seconds']:.1f} s "
              "(target < 20 s)", ""]
    groups = [("all parts", ok)]
    if title.startswith("Generated") and len(ok) > 1:
        groups += [("seeds 0–39", [r for r in ok if r["seed"] < 40]), ("seeds 40–79", [r for r in ok if r["seed"] >= 40])]
    groups = [(g, rs) for g, rs in groups if rs]
    groups += [(g + ", reachability 100 %", [r for r in rs if r.get("reach") == 1.0]) for g, rs in list(groups)]
    lines += ["Plan quality (issue 29's targets, as measured):", "",
              "| parts | n | cov ≥ 99 & edge ≥ 98 (≥ 90 %) | ≥ 97 / 95 on scanned truth (all) | median excess "
              "(≤ 10 pts) | worst excess (≤ 25) | median efficiency (≥ 0.88) | 10th pct efficiency (≥ 0.80) | "
              "median crossings (0) | median transit/scan (≤ 0.5) | edge mesh − truth within ±0.5 pts (all) | "
              "median s (< 20) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for g, rs in groups:
        if not rs:
            continue
        n_ = len(rs)
        good_ = sum(1 for r in rs if r["coverage"] >= 0.99 and r["edge"] >= 0.98)
        seen_ = sum(1 for r in rs if (r.get("coverage_seen") or 0) >= 0.97 and (r.get("edge_seen") or 1.0) >= 0.95)
        ex = [r["excess"] for r in rs if r.get("excess") is not None]
        cr = [r["crossings"] for r in rs if r.get("crossings") is not None]
        ts = [r["transit_over_scan"] for r in rs if r.get("transit_over_scan") is not None]
        ef = [r["efficiency"] for r in rs]
        gap = [r["edge_gap"] for r in rs if r.get("edge_gap") is not None]
        lines.append(f"| {g} | {n_} | {good_} ({100 * good_ / n_:.0f} %) | {seen_} of {n_} | "
                     f"{100 * _pct(ex, 50):.1f} pts | {100 * max(ex, default=float('nan')):.1f} pts | "
                     f"{_pct(ef, 50):.3f} | {_pct(ef, 10):.3f} | {_pct(cr, 50):.0f} | {_pct(ts, 50):.2f} | "
                     f"{sum(1 for x in gap if abs(x) <= 0.005)} of {len(gap)} (worst {100 * max(gap, key=abs, default=0):+.2f}) | "
                     f"{_pct([r['seconds'] for r in rs], 50):.1f} |")
    lines.append("")
    return "\n".join(lines) + "\n"


def _parse_seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out.extend(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-39")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--samples", action="store_true",
                    help="the six sample parts instead (written to docs/bench/samples_job.md)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    seeds = list(PART_NAMES) if args.samples else _parse_seeds(args.seeds)
    if args.out is None:
        args.out = str(ROOT / "docs" / "bench" / ("samples_job.md" if args.samples else "corpus.md"))
    with tempfile.TemporaryDirectory(prefix="ndi_corpus_") as d:
        if args.jobs > 1:
            # spawn, not fork: a forked worker of this process (Open3D's and BLAS's threads
            # already started) sat idle without running a part
            with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as ex:
                rows = list(ex.map(run_seed, seeds, [d] * len(seeds)))
        else:
            rows = []
            for s in seeds:
                rows.append(run_seed(s, d))
                print(json.dumps(rows[-1], default=str), flush=True)
    if not args.samples:
        rows.sort(key=lambda r: r["seed"])
    text = report(rows, "The six sample parts" if args.samples else "Generated corpus")
    write_text(Path(args.out), text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
