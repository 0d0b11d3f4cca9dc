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
from .clean import CleanParams
from .importer import CalibrationWarning
from .meshing import MeshParams
from .segment_files import write_segments
from .segmentation import SegmentParams, scan_to_segments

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
    (:attr:`~.clean.CleanReport.remnant`; without it the plan is written but no RAPID).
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
    mesh_spacing: float | None = 0.5
    headlands: bool = True
    notch_cuts: bool = True
    accept_remnant: bool = False


@dataclass
class PlanJobResult:
    out_dir: Path
    plan: Plan
    figures: dict[str, Any]
    files: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    post_error: str | None = None


def planners() -> dict[str, Any]:
    """Planner name → function(meshes, probe, spacing, **params) -> Plan (see
    :mod:`.methods`; params: fields of the method's parameter dataclass)."""
    from .methods import METHODS, plan_with

    return {name: (lambda meshes, probe, spacing, _n=name, **kw: plan_with(_n, meshes, probe, spacing, **kw))
            for name in METHODS}


def effective_cell(cell: CellConfig, options: PlanOptions) -> CellConfig:
    """The cell with the probe overrides of ``options`` applied."""
    probe = cell.probe
    if options.scan_width is not None:
        if options.scan_width <= 0:
            raise NdiError(f"--scan-width {options.scan_width} must be positive")
        probe = dataclasses.replace(probe, scan_width=float(options.scan_width))
    if options.breadth is not None:
        if options.breadth <= 0:
            raise NdiError(f"--breadth {options.breadth} must be positive")
        probe = dataclasses.replace(probe, breadth=float(options.breadth))
    return dataclasses.replace(cell, probe=probe)


def run_plan(source: str | Path, out_dir: str | Path, cell: CellConfig,
             options: PlanOptions = PlanOptions()) -> PlanJobResult:
    """Run the whole job; raise NdiError on bad input or (after writing the plan) on an
    unsafe post-processing result."""
    from ..coverage import SurfaceModel, judge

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
    seg_params = SegmentParams(probe_width=probe.scan_width, notch_cuts=options.notch_cuts)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibrationWarning)
        res = scan_to_segments(source, units=options.units, hand_eye=options.hand_eye, roi=roi,
                               clean=CleanParams(target_spacing=options.mesh_spacing), mesh=MeshParams(),
                               segment=seg_params)
    for w in caught:
        if issubclass(w.category, CalibrationWarning):
            notes.append(str(w.message))
            log.warning("%s", w.message)
    sec.update({f"{k}_s": v for k, v in res.seconds.items()})
    notes.extend(res.scan.get("notes", []))
    remnant = bool(res.clean.remnant)
    for r in res.clean.remnant_reasons:  # loud: the kept part may not be the part
        notes.append(f"REMNANT: {r}")
        log.warning("REMNANT: %s", r)
    out.mkdir(parents=True, exist_ok=True)
    files = {"mesh": str(write_triangle_mesh(res.mesh, out / "mesh.ply"))}
    files["segments"] = str(write_segments(out / "segments", res.segments, res.segment_report,
                                           Path(source).name, seg_params))
    ok = [s for s in res.segments if s.ok]
    for s in res.segments:
        if not s.ok:
            notes.append(f"segment {s.id} ({s.area:.0f} mm²) is not planned: {s.reason}")
    if not ok:
        raise NdiError(f"no segment of {source} passes the planner's preconditions",
                       f"see {out / 'segments' / 'segments.json'}; check the scan, ROI and units")

    # 2. planner
    t = time.perf_counter()
    extra = {} if options.headlands else {"headlands": False}
    plan = table[options.method]([s.mesh for s in ok], probe, options.spacing, **extra)
    for seg in plan.segments:  # planner ids are list positions -> the segment file ids
        seg.id = int(ok[seg.id].id)
    sec["plan_s"] = time.perf_counter() - t

    # 3. tool-path modifiers (refinement, redundancy, fill) — see refine.py
    plan, refine_report = _modify(plan, [s.mesh for s in ok], ok, probe, options, sec)

    # 4. judge on the meshed scan
    t = time.perf_counter()
    surface = SurfaceModel.from_mesh(res.mesh)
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
    _write_report(job, res, refine_report)
    if job.post_error:
        raise NdiError(f"the plan was written ({out / 'plan.json'}) but no RAPID: {job.post_error}")
    return job


def _program_name(source: str | Path) -> str:
    return Path(source).stem or "NdiScan"


def _modify(plan, meshes, ok, probe, options, sec):
    """The tool-path modifiers: potential field, redundancy, coverage fill (each switchable)."""
    from .refine import RefineParams, refine_plan

    t = time.perf_counter()
    params = RefineParams(refine=options.refine, redundancy=options.redundancy, fill=options.fill)
    plan, report = refine_plan(plan, {int(s.id): m for s, m in zip(ok, meshes)}, probe, params)
    sec["refine_s"] = time.perf_counter() - t
    sec.update({f"refine_{k}_s": v for k, v in report.seconds.items()})
    return plan, report.to_dict()


def _write_report(job: PlanJobResult, res, refine_report) -> None:
    doc = {
        "schema": "ndi-studio/plan-report@1",
        "figures_on_scanned_mesh": job.figures,
        "warnings": job.warnings,
        "segments": [s.to_dict() for s in res.segments],
        "pipeline": {k: v for k, v in res.to_dict().items() if k not in ("segments",)},
        "refinement": refine_report,
        "uncovered": [u for s in job.plan.segments for u in s.diagnostics.get("uncovered", [])],
        "rapid": None if not job.files.get("rapid") else {"modules": job.files["rapid"],
                                                          "trajectory": job.files.get("trajectory")},
        "post_error": job.post_error,
        "seconds": {k: round(v, 3) for k, v in job.seconds.items()},
        "files": job.files,
    }
    job.files["report"] = str(job.out_dir / "report.json")
    write_text(job.out_dir / "report.json", json.dumps(doc, indent=1, default=str) + "\n")
