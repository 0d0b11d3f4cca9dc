"""The whole ``ndi-studio plan`` job: scan in, verified plan (and RAPID) out.

One pipeline in noether's shape, composed from configuration:

1. mesh modifiers — import, clean, mesh (ball pivoting) and segment
   (:func:`~.segmentation.scan_to_segments`): scan in, segment meshes out;
2. a planner — ``edgefit`` (the paper's method) or a baseline: meshes in, a
   :class:`~ndi_studio.types.Plan` out;
3. tool-path modifiers — refinement, redundancy elimination, coverage fill
   (:mod:`.refine`): plan in, plan out;
4. the judge (:mod:`ndi_studio.coverage`) on the meshed scan, and the post-processor
   (:mod:`ndi_studio.postproc`) unless ``rapid`` is off.

Outputs in ``out_dir``: ``plan.json`` (contract of shared/coverage-model.md plus
``metrics`` and ``provenance``), ``mesh.ply``, ``segments/``, ``scanmap.png``,
``report.json`` and, with RAPID, ``rapid/*.mod``, ``trajectory.csv`` and
``post_report.json``. Units mm, base frame. The same input and configuration give
byte-identical plan.json and RAPID (timings live only in report.json).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..atomic import write_text
from ..config import CellConfig
from ..errors import NdiError
from ..meshio import write_triangle_mesh
from ..planio import write_plan
from ..types import Plan, ProbeSpec
from ..scan.importer import CalibrationWarning
from ..segment.files import write_segments
from ..segment.decomposition import FALLBACK_PLANNER, MESH_SPACING, chain_params, scan_to_segments

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlanOptions:
    """What the user chose for one plan job (None: take the cell's value or the default).

    method: planner name (see :func:`planners`); units: "mm" | "m" | None (guess);
    roi: (xmin, ymin, zmin, xmax, ymax, zmax) mm, base frame; hand_eye: a path or 4×4;
    scan_width / breadth: probe overrides, mm; spacing: pass point spacing d, mm;
    refine / redundancy / fill: the three tool-path modifiers; rapid: post-process;
    picture: draw scan map; name: RAPID program name; mesh_spacing: a denser point
    cloud is thinned to this spacing (mm) before meshing (None: keep every point) —
    0.5 mm keeps the rounded corners and thin edges the edge passes follow (1 mm lost
    up to 2 % of edge coverage on the samples) and keeps the job under 20 s;
    headlands: passes along the end edges (edge-fit only, :mod:`.headlands`);
    notch_cuts: split the part at the reflex corners of its outline before the
    Morse sweep (:mod:`.reflex_cuts`); accept_remnant: write RAPID even when cleaning
    flags the kept part as a remnant or finds a second part of comparable size
    (:attr:`~.clean.CleanReport.remnant`; without it the plan is written but no RAPID);
    keep_all: every separate piece of the scan larger than a footprint is planned as a
    part of its own in ``parts/part_NN/`` (see :func:`run_plan`); part_at: plan the
    piece with a point nearest this place (mm, base frame) instead of the largest.
    """

    method: str = "edgefit"
    units: str | None = None
    roi: tuple[float, ...] | None = None
    hand_eye: Any = None
    scan_width: float | None = None
    breadth: float | None = None
    spacing: float | None = None
    refine: bool = True
    redundancy: bool = True
    fill: bool = True
    rapid: bool = True
    picture: bool = True
    name: str | None = None
    mesh_spacing: float | None = MESH_SPACING
    headlands: bool = True
    notch_cuts: bool = True
    accept_remnant: bool = False
    keep_all: bool = False
    part_at: tuple[float, float, float] | None = None


@dataclass
class PlanJobResult:
    out_dir: Path
    plan: Plan
    figures: dict[str, Any]
    files: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    post_error: str | None = None
    robot_fit: dict[str, Any] | None = None
    placement: dict[str, Any] | None = None
    setups: list[dict[str, Any]] = field(default_factory=list)
    unplaced_passes: list[list[int]] = field(default_factory=list)
    #: with keep_all: one entry per further piece planned on its own (name, folder, at, result)
    parts: list[dict[str, Any]] = field(default_factory=list)
    #: with keep_all: the listed pieces still to plan (clean's dropped_clusters)
    parts_to_plan: list[dict[str, Any]] = field(default_factory=list)


def planners() -> dict[str, Any]:
    """Planner name → function(meshes, probe, spacing, **params) -> Plan (see
    :mod:`.methods`; params: fields of the method's parameter dataclass)."""
    from .planners import METHODS, plan_with

    return {name: (lambda meshes, probe, spacing, _n=name, **kw: plan_with(_n, meshes, probe, spacing, **kw))
            for name in METHODS}


def effective_cell(cell: CellConfig, options: PlanOptions) -> CellConfig:
    """The cell with the probe overrides of ``options`` applied."""
    probe = cell.probe
    if options.scan_width is not None:
        if not (0 < options.scan_width <= 500):
            raise NdiError(f"--scan-width {options.scan_width} must be positive and finite, at most 500 mm")
        probe = dataclasses.replace(probe, scan_width=float(options.scan_width))
    if options.breadth is not None:
        if not (0 < options.breadth <= 200):
            raise NdiError(f"--breadth {options.breadth} must be positive and finite, at most 200 mm")
        probe = dataclasses.replace(probe, breadth=float(options.breadth))
    return dataclasses.replace(cell, probe=probe)


PARTS_DIR = "parts"


def part_folder(index: int) -> str:
    """Folder (relative to ``out_dir``) of the ``index``-th further piece (0-based):
    ``parts/part_02`` for the first, the kept part being part 1."""
    return f"{PARTS_DIR}/part_{index + 2:02d}"


def run_plan(source: str | Path, out_dir: str | Path, cell: CellConfig,
             options: PlanOptions = PlanOptions()) -> PlanJobResult:
    """Run the whole job; raise NdiError on bad input or (after writing the plan) on an
    unsafe post-processing result.

    With ``options.keep_all`` the kept part is written to ``out_dir`` as always and
    every listed further piece (``report.json: dropped_clusters``) is planned the same
    way into ``out_dir/parts/part_NN/`` (its RAPID program named ``<name>_pNN``);
    ``report.json: parts`` lists them. One piece failing fails the run (NdiError
    naming each), as one part failing does.
    """
    job = _run_one(source, out_dir, cell, options)
    if not options.keep_all:
        return job
    failures = []
    base = options.name or _program_name(source)
    for k, c in enumerate(job.parts_to_plan):
        folder = part_folder(k)
        sub = dataclasses.replace(options, keep_all=False, part_at=tuple(c["at"]), name=f"{base}_p{k + 2:02d}")
        entry = {"name": f"part_{k + 2:02d}", "folder": folder, "at": c["at"], "area_mm2": c["area_mm2"]}
        try:
            part = _run_one(source, Path(out_dir) / folder, cell, sub)
            entry.update(status="ok", figures=part.figures, rapid=bool(part.files.get("rapid")),
                         warnings=len(part.warnings))
        except NdiError as e:
            entry.update(status="failed", reason=str(e))
            failures.append(f"{entry['name']}: {e}")
        job.parts.append(entry)
    _add_parts_to_report(job)
    if failures:
        raise NdiError(f"{len(failures)} of {len(job.parts) + 1} parts of the scan failed: " + "; ".join(failures),
                       f"see {Path(out_dir) / 'report.json'} (parts); plan a piece alone with --roi")
    return job


def _add_parts_to_report(job: PlanJobResult) -> None:
    path = job.out_dir / "report.json"
    doc = json.loads(path.read_text())
    doc["parts"] = job.parts
    write_text(path, json.dumps(doc, indent=1, default=str) + "\n")


def _run_one(source: str | Path, out_dir: str | Path, cell: CellConfig, options: PlanOptions) -> PlanJobResult:
    """One part of the scan through the whole job (see :func:`run_plan`)."""
    from ..coverage import judge
    from ..refine.chain import measured_surface

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise NdiError(f"--out {out} exists and is not a folder", "give a folder for the results")
    table = planners()
    if options.method not in table:
        raise NdiError(f"unknown planning method {options.method!r}", f"use one of {', '.join(table)}")
    if not options.headlands and options.method != "edgefit":
        raise NdiError(f"--no-headlands applies to the edgefit method, not {options.method!r}",
                       "drop --no-headlands, or plan with --method edgefit")
    cell = effective_cell(cell, options)
    probe: ProbeSpec = cell.probe_spec()
    if options.spacing is not None and not (0 < options.spacing <= probe.breadth):
        raise NdiError(f"--spacing {options.spacing} must be in (0, breadth = {probe.breadth:g}] mm",
                       "pass points no further apart than the probe breadth")
    sec: dict[str, float] = {}
    notes: list[str] = []

    # 1. mesh modifiers: scan -> part mesh -> segments
    roi = options.roi if options.roi is not None else tuple(cell.roi.box)
    clean, mesh_params, seg_params = chain_params(probe.scan_width, probe.breadth, mesh_spacing=options.mesh_spacing,
                                                  notch_cuts=options.notch_cuts)
    apart = options.keep_all or options.part_at is not None
    clean = dataclasses.replace(clean, part_at=options.part_at, separate_parts=apart)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibrationWarning)
        res = scan_to_segments(source, units=options.units, hand_eye=options.hand_eye, roi=roi,
                               clean=clean, mesh=mesh_params, segment=seg_params)
    for w in caught:
        if issubclass(w.category, CalibrationWarning):
            notes.append(str(w.message))
            log.warning("%s", w.message)
    sec.update({f"{k}_s": v for k, v in res.seconds.items()})
    notes.extend(res.scan.get("notes", []))
    remnant = bool(res.clean.remnant)
    for k, c in enumerate(res.clean.dropped_clusters):  # nothing larger than a footprint is dropped without a word
        if options.part_at is not None:
            continue  # planned as a piece of a --keep-all run: the others are parts of their own
        if options.keep_all:
            notes.append(f"a separate {c['area_mm2']:.0f} mm² piece of the scan at ({c['centre'][0]:.0f}, "
                         f"{c['centre'][1]:.0f}, {c['centre'][2]:.0f}) mm is planned as a part of its own in "
                         f"{part_folder(k)}/")
            continue
        notes.append(f"a separate {c['area_mm2']:.0f} mm² piece of the scan at ({c['centre'][0]:.0f}, "
                     f"{c['centre'][1]:.0f}, {c['centre'][2]:.0f}) mm was not planned: only one part is planned "
                     "per scan (report.json: pipeline.clean.dropped_clusters); crop it out with --roi, or scan it "
                     "on its own, or pass --keep-all to plan every piece")
    for r in res.clean.remnant_reasons:  # loud: the kept part may not be the part
        notes.append(f"REMNANT: {r}")
        log.warning("REMNANT: %s", r)
    out.mkdir(parents=True, exist_ok=True)
    files = {"mesh": str(write_triangle_mesh(res.mesh, out / "mesh.ply"))}
    files["segments"] = str(write_segments(out / "segments", res.segments, res.segment_report,
                                           Path(source).name, seg_params))
    ok = [s for s in res.segments if s.ok]
    fb = [s for s in res.segments if not s.ok and s.fallback]
    for s in res.segments:
        if s.split:
            notes.append(f"segment {s.id} ({s.area:.0f} mm²) comes from a re-split: {s.split}")
        if not s.ok and not s.fallback:
            notes.append(f"segment {s.id} ({s.area:.0f} mm²) is not planned: {s.reason}")
    for d in res.segment_report.dropped:
        notes.append(f"a {d['area_mm2']:.0f} mm² sliver at {d['centroid']} is not planned: {d['reason']}")
    for g in res.mesh_report.filled_gaps:
        notes.append(f"data gap {g['diameter_mm']:.1f} mm across ({g['area']:.0f} mm²) at {g['centre']} was filled: "
                     "the surface there was not measured")
    if not ok and not fb:
        raise NdiError(f"no segment of {source} passes the planner's preconditions or can be planned by the "
                       f"{FALLBACK_PLANNER} fallback",
                       f"see {out / 'segments' / 'segments.json'}; check the scan, ROI and units")

    # 2. planner (and the fallback planner for segments that still fail the preconditions)
    t = time.perf_counter()
    extra = {} if options.headlands else {"headlands": False}
    plan = None
    if ok:
        plan = table[options.method]([s.mesh for s in ok], probe, options.spacing, **extra)
        for seg in plan.segments:  # planner ids are list positions -> the segment file ids
            seg.id = int(ok[seg.id].id)
    fb_plan = None
    if fb:
        fb_plan = table[FALLBACK_PLANNER]([s.mesh for s in fb], probe, options.spacing)
        for seg in fb_plan.segments:
            seg.id = int(fb[seg.id].id)
        for s in fb:
            notes.append(f"segment {s.id} ({s.area:.0f} mm²) fails the preconditions ({s.fallback['reason']}): "
                         f"planned by the {FALLBACK_PLANNER} baseline, not refined")
    sec["plan_s"] = time.perf_counter() - t

    # 3. tool-path modifiers (refinement, redundancy, fill) — see refine.py — on the
    # well-posed segments; the fallback's segments follow unrefined
    refine_report = None
    if plan is not None:
        plan, refine_report = _modify(plan, [s.mesh for s in ok], ok, probe, options, sec,
                                      res.mesh_report.repair.unmeasured_centroids)
    if fb_plan is not None:
        if plan is None:
            plan = fb_plan
        else:
            plan.segments = list(plan.segments) + list(fb_plan.segments)

    # 3b. robot-aware tool-path modifier: run failing passes another way (postproc.robot_fit)
    verifier, fit_report = None, None
    if options.rapid:
        from ..postproc.post import Verifier
        from ..postproc.robot_fit import fit_plan

        t = time.perf_counter()
        try:
            verifier = Verifier(cell)
        except NdiError:  # a cell the post-processor refuses: it says why below
            verifier = None
        if verifier is not None:
            plan, fit = fit_plan(plan, verifier)
            fit_report = fit.to_dict()
            for c in fit.changes:
                notes.append(f"segment {c['segment']} pass {c['pass']} ({', '.join(c['problems'])} as planned): "
                             f"{c['fix']}")
            for c in fit.dropped_supplementary:
                notes.append(f"segment {c['segment']}: a supplementary pass of {c['scan_mm']:.0f} mm at "
                             f"({c['centre'][0]:.0f}, {c['centre'][1]:.0f}, {c['centre'][2]:.0f}) was left out: the "
                             f"robot cannot run it safely ({', '.join(c['problems'])}); the figures are without it")
        sec["robot_fit_s"] = time.perf_counter() - t

    # 4. judge on the meshed scan
    t = time.perf_counter()
    # on what the scan measured: a filled data gap may be a hole, so it is not claimed
    surface = measured_surface(res.mesh, res.mesh_report.repair.unmeasured_centroids)
    result = judge(surface, plan, cell.speeds)
    sec["judge_s"] = time.perf_counter() - t
    figures = result.to_dict()
    plan.extras["metrics"] = {"judged_on": "scanned mesh", **figures}
    plan.extras["provenance"] = {
        "tool": f"ndi-studio {__version__}",
        "input": Path(source).name,
        "method": options.method,
        "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(options).items()
                    if k not in ("hand_eye", "name")},
        "probe": probe.to_dict(),
    }
    if refine_report is not None:
        plan.extras["refinement"] = refine_report
    files["plan"] = str(write_plan(plan, out / "plan.json"))
    if options.picture:
        from ..scanmap_render import render_scan_map

        t = time.perf_counter()
        render_scan_map(surface, result, plan, out / "scanmap.png", title=f"{Path(source).name}: {options.method}")
        files["scanmap"] = str(out / "scanmap.png")
        sec["picture_s"] = time.perf_counter() - t

    notes = [n for i, n in enumerate(notes) if n not in notes[:i]]
    job = PlanJobResult(out, plan, figures, files, notes, sec)
    job.parts_to_plan = list(res.clean.dropped_clusters) if options.keep_all else []
    # 5. post-processor (not for a remnant unless accepted)
    if options.rapid and remnant and not options.accept_remnant:
        job.post_error = ("cleaning kept what looks like a remnant of the part, or the scan holds a second part: "
                          + "; ".join(res.clean.remnant_reasons))
        _write_report(job, res, refine_report)
        raise NdiError(f"the plan was written ({out / 'plan.json'}) but no RAPID: {job.post_error}",
                       "check the scan and the ROI (--roi, the cell's [roi] box); if the kept part is right, "
                       "pass --accept-remnant")
    if options.rapid:
        from ..postproc.post import post_process

        t = time.perf_counter()
        try:
            pr = post_process(plan, cell, out, options.name or _program_name(source), source="plan.json")
            files["rapid"] = [str(m) for m in pr.modules]
            files["trajectory"] = str(pr.trajectory)
            files["post_report"] = str(pr.report)
        except NdiError as e:
            job.post_error = str(e)
        sec["post_s"] = time.perf_counter() - t
        if job.post_error and verifier is not None:
            t = time.perf_counter()
            _place(job, plan, cell, verifier, options.name or _program_name(source))
            sec["placement_s"] = time.perf_counter() - t
    job.robot_fit = fit_report
    _write_report(job, res, refine_report)
    if job.post_error:
        hint = ""
        if job.placement is not None:
            hint = f"suggested placement: {job.placement['instruction']} (report.json: suggested_placement)"
        elif job.setups:
            hint = (f"no single placement reaches the whole part: {len(job.setups)} setups proposed in report.json "
                    f"(setups), " + "; ".join(f"setup {k + 1}: {s['instruction']}" for k, s in enumerate(job.setups)))
        raise NdiError(f"the plan was written ({out / 'plan.json'}) but no RAPID: {job.post_error}", hint or None)
    return job


def _place(job: PlanJobResult, plan: Plan, cell: CellConfig, verifier, name: str) -> None:
    """After a refused program: the smallest move of the part that makes every target
    safe, or else the fewest setups, each with its verified RAPID under
    ``setups/NN/`` (valid for the part placed as suggested: re-scan to confirm)."""
    from ..postproc.placement import plan_setups, search_placement, transform_plan
    from ..postproc.post import post_process

    why = "targets unsafe where the part was scanned: " + _offence_kinds(job.out_dir / "post_report.json")
    found = search_placement(plan, verifier)
    if found is not None:
        job.placement = found.to_dict(why)
        log.warning("suggested placement: %s", found.sentence())
        return
    setups, left = plan_setups(plan, verifier)
    if not setups:
        return
    if len(setups) == 1 and not left:  # one placement does reach it all: a suggestion, not a setup
        job.placement = setups[0].to_dict(why)
        log.warning("suggested placement: %s", setups[0].sentence())
        return
    for k, st in enumerate(setups):
        d = st.to_dict(why)
        sub = transform_plan(plan, st.T, set(st.passes))
        sdir = job.out_dir / "setups" / f"{k + 1:02d}"
        d["passes"] = [[int(a), int(b)] for a, b in st.passes]
        d["segments"] = sorted({int(a) for a, _ in st.passes})
        d["scan_length_mm"] = round(st.scan_length_mm, 1)
        sub.extras.pop("metrics", None)  # the whole plan's figures, not this setup's
        sub.extras["setup"] = {k2: d[k2] for k2 in ("T", "instruction", "passes")}
        d["plan"] = str(write_plan(sub, sdir / "plan.json").relative_to(job.out_dir))
        try:
            pr = post_process(sub, cell, sdir, f"{name}_setup{k + 1}", source=f"setups/{k + 1:02d}/plan.json")
            d["rapid"] = [str(Path(m).relative_to(job.out_dir)) for m in pr.modules]
        except NdiError as e:
            d["rapid"] = None
            d["post_error"] = str(e)
        job.setups.append(d)
    job.unplaced_passes = [[int(a), int(b)] for a, b in left]


def _offence_kinds(report_path: Path) -> str:
    try:
        doc = json.loads(report_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "see post_report.json"
    kinds: dict[str, int] = {}
    for o in doc.get("offences", []):
        for pr in o.get("problems", []):
            kinds[pr] = kinds.get(pr, 0) + 1
    return ", ".join(f"{v} × {k}" for k, v in sorted(kinds.items())) or "see post_report.json"


def _program_name(source: str | Path) -> str:
    return Path(source).stem or "NdiScan"


def _modify(plan, meshes, ok, probe, options, sec, unmeasured=None):
    """The tool-path modifiers: potential field, redundancy, coverage fill (each switchable);
    the judge does not stand on the ``unmeasured`` triangles (filled data gaps)."""
    from ..refine.chain import RefineParams, refine_plan

    t = time.perf_counter()
    params = RefineParams(refine=options.refine, redundancy=options.redundancy, fill=options.fill)
    plan, report = refine_plan(plan, {int(s.id): m for s, m in zip(ok, meshes)}, probe, params, unmeasured)
    sec["refine_s"] = time.perf_counter() - t
    sec.update({f"refine_{k}_s": v for k, v in report.seconds.items()})
    return plan, report.to_dict()


def _relative(files: dict, base: Path) -> dict:
    """``files`` with paths relative to the output folder (the folder may be moved)."""
    def rel(v):
        if isinstance(v, list):
            return [rel(x) for x in v]
        try:
            return str(Path(v).relative_to(base))
        except ValueError:
            return str(v)
    return {k: rel(v) for k, v in files.items()}


def _write_report(job: PlanJobResult, res, refine_report) -> None:
    job.files["report"] = str(job.out_dir / "report.json")
    files = _relative(job.files, job.out_dir)
    doc = {
        "schema": "ndi-studio/plan-report@1",
        "figures_on_scanned_mesh": job.figures,
        "warnings": job.warnings,
        "segments": [s.to_dict() for s in res.segments],
        "filled_gaps": res.mesh_report.filled_gaps,
        "dropped_clusters": res.clean.dropped_clusters,
        "dropped_segments": res.segment_report.dropped if res.segment_report is not None else [],
        "pipeline": {k: v for k, v in res.to_dict().items() if k not in ("segments",)},
        "refinement": refine_report,
        "uncovered": [u for s in job.plan.segments for u in s.diagnostics.get("uncovered", [])],
        "rapid": None if not files.get("rapid") else {"modules": files["rapid"],
                                                      "trajectory": files.get("trajectory")},
        "post_error": job.post_error,
        "robot_fit": job.robot_fit,
        "suggested_placement": job.placement,
        "setups": job.setups,
        "unplaced_passes": job.unplaced_passes,
        "seconds": {k: round(v, 3) for k, v in job.seconds.items()},
        "files": files,
    }
    write_text(job.out_dir / "report.json", json.dumps(doc, indent=1, default=str) + "\n")
