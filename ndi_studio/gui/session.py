"""The GUI's state and steps: one technician's session, without any window code.

A :class:`Session` holds what the technician has done so far — calibration, scan,
part mesh, segments, plan (as planned and as refined), the coverage judge's result
and the export — and runs each step by calling the same pipeline functions the CLI
calls (``ndi-studio calibrate`` / ``plan``): :func:`~ndi_studio.calibration.hand_eye.calibrate_folder`,
:func:`~ndi_studio.scan.importer.load_scan`,
:func:`~ndi_studio.segment.decomposition.scan_to_mesh` and
:func:`~ndi_studio.segment.decomposition.decompose`,
:func:`~ndi_studio.job.plan_job.planners` (or
:func:`~ndi_studio.edgefit.planner.plan_segments` when the operator picked corners),
:func:`~ndi_studio.refine.chain.refine_plan`, :func:`~ndi_studio.coverage.judge`,
:func:`~ndi_studio.planio.write_plan` and :func:`~ndi_studio.postproc.post.post_process`.
Nothing here re-implements an algorithm; this module only sequences the steps, keeps
their results, and turns them into plain Open3D geometry for the 3-D view
(:meth:`Session.layers`) and text for the panels.

Steps (:data:`STEPS`, in the order a technician runs them): calibrate, scan, mesh,
segment, plan, refine, export. :meth:`Session.run` is the one entry point the window
uses: it runs a step, never raises :class:`~ndi_studio.errors.NdiError` (the message
comes back in the :class:`StepResult` and the log) and leaves the session usable. A
step that succeeds invalidates the results of the later steps (a new mesh drops the
segments, the plan …). One step runs at a time (a lock; the window runs steps in a
worker thread).

Units and frames: mm, mm², s; everything in the robot base frame (the scan is brought
there by the hand-eye calibration on import), as in ``shared/coverage-model.md``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import open3d as o3d

from .. import __version__
from ..atomic import write_text
from ..config import CellConfig, load_cell
from ..errors import NdiError
from ..job.plan_job import PlanOptions, effective_cell, planners
from ..types import Plan, ProbeSpec

log = logging.getLogger(__name__)

STEPS = ("calibrate", "scan", "mesh", "segment", "plan", "refine", "export")
REFINE_UNAVAILABLE = "refinement not available"

# distinct segment colours (RGB 0..1), cycled by segment id; failed segments are grey
SEGMENT_COLORS = ((0.27, 0.51, 0.71), (0.87, 0.56, 0.20), (0.35, 0.63, 0.35), (0.62, 0.42, 0.70),
                  (0.76, 0.38, 0.38), (0.36, 0.66, 0.70), (0.74, 0.70, 0.30), (0.55, 0.45, 0.35))
FAILED_COLOR = (0.55, 0.55, 0.55)
MESH_COLOR = (0.72, 0.74, 0.77)
SCAN_COLOR = (0.30, 0.35, 0.42)
SCAN_LINE = (0.08, 0.08, 0.08)
TRANSIT_LINE = (0.55, 0.55, 0.55)
PASS_POINT = (0.10, 0.10, 0.10)
SKIP_POINT = (1.0, 0.55, 0.0)
CORNER_POINT = (0.85, 0.0, 0.85)

FIGURE_ROWS = (("coverage", "coverage", "pct"), ("edge_coverage", "edge coverage", "pct"),
               ("redundant", "redundant", "pct"), ("efficiency", "efficiency", "pct"),
               ("inspection_time_s", "inspection time", "s"), ("passes", "passes", "int"),
               ("scan_length_mm", "scan length", "mm"))


class _Refused(NdiError):
    """The export's program was refused (``post_error`` says why): the export is kept
    as OUT.failed/, the previous one in OUT."""

    def __init__(self, stage: Path, reason: str):
        super().__init__(f"RAPID refused: {reason}")


@dataclass
class StepResult:
    """What one step did: ``ok``; a one-line ``summary``; the user-facing ``error``
    (the NdiError message) when it failed; ``notes`` (warnings the pipeline raised);
    wall-clock ``seconds``."""

    step: str
    ok: bool
    summary: str = ""
    error: str | None = None
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0


@dataclass(frozen=True)
class LogEntry:
    level: str     # "info" | "warning" | "error"
    step: str
    text: str

    def line(self) -> str:
        tag = {"info": "", "warning": "warning: ", "error": "ERROR: "}[self.level]
        return f"[{self.step}] {tag}{self.text}"


@dataclass
class Layer:
    """One piece of the 3-D view: ``kind`` "mesh" | "lines" | "points"; ``size``: line
    width or point size in pixels; ``group``: the view switch it belongs to; ``key``:
    changes when the content does (an unchanged layer need not be uploaded again)."""

    name: str
    geometry: Any
    kind: str
    group: str
    size: float = 1.0
    key: str = ""


class _Capture(logging.Handler):
    """Collects the pipeline's warnings (logging and warnings.warn) during one step."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        msg = record.getMessage()
        if msg not in self.messages:
            self.messages.append(msg)


class Session:
    """One technician's session (see the module docstring).

    ``cell``: the cell configuration (or ``cell_path`` to load one; default: the
    built-in cell); ``options``: the plan options (the same dataclass ``ndi-studio plan``
    fills from its flags; the GUI defaults to no scan-map PNG); ``out_dir``: where
    export writes.
    """

    def __init__(self, cell: CellConfig | None = None, *, cell_path: str | Path | None = None,
                 options: PlanOptions | None = None, out_dir: str | Path = "out/gui"):
        self.base_cell = cell if cell is not None else load_cell(cell_path)
        self.options = options if options is not None else PlanOptions(picture=False)
        self.out_dir = Path(out_dir)
        self.cell = effective_cell(self.base_cell, self.options)
        self.log: list[LogEntry] = []
        self.results: list[StepResult] = []
        self.calibration: Any = None          # HandEyeResult
        self.calibration_path: Path | None = None
        self.scan_path: Path | None = None
        self.scan = None                      # importer.Scan
        self.pipeline = None                  # segmentation.PipelineResult (mesh + reports)
        self.segments: list = []              # segmentation.Segment
        self.segment_report = None
        self.segment_params = None
        self.planned_plan: Plan | None = None  # as the planner made it
        self.plan: Plan | None = None          # planned, or refined
        self.refine_report: Any = None
        self.refined = False
        self.coverage: Any = None             # coverage.CoverageResult on the meshed scan
        self.figures: dict[str, Any] | None = None
        self.export_files: dict[str, Any] = {}
        self.post_error: str | None = None
        self.corners: dict[int, list[tuple[float, float, float]]] = {}
        self.view_version = 0                 # bumped whenever what the 3-D view shows may change
        self._generation: dict[str, int] = {}  # per result kind, for the layers' keys
        self._surface = None
        self._raycaster = None
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ settings
    @property
    def probe(self) -> ProbeSpec:
        """The probe in use: the cell's, with the w / b overrides of ``options``."""
        return self.cell.probe_spec()

    @property
    def busy(self) -> bool:
        return self._lock.locked()

    def set_options(self, **changes) -> None:
        """Change plan options (fields of :class:`PlanOptions`); a probe change drops the
        plan (it was made for another probe). Raises NdiError on bad values."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(PlanOptions)}
        if unknown:
            raise NdiError(f"unknown option(s) {sorted(unknown)}")
        new = dataclasses.replace(self.options, **changes)
        if new.method not in planners():
            raise NdiError(f"unknown planning method {new.method!r}", f"use one of {', '.join(planners())}")
        cell = effective_cell(self.base_cell, new)
        if new.spacing is not None and not (0 < new.spacing <= cell.probe.breadth):
            raise NdiError(f"spacing {new.spacing} must be in (0, breadth = {cell.probe.breadth:g}] mm",
                           "pass points no further apart than the probe breadth")
        probe_changed = cell.probe_spec() != self.probe or new.spacing != self.options.spacing
        self.options, self.cell = new, cell
        if probe_changed and self.plan is not None:
            self._drop_from("plan")
            self.note("plan", "info", "probe or spacing changed: plan again")

    def set_cell(self, path: str | Path | None) -> None:
        """Load another cell file (None: the built-in cell); later results are dropped."""
        cell = load_cell(path)
        self.base_cell = cell
        self.cell = effective_cell(cell, self.options)
        self._drop_from("segment")

    # ------------------------------------------------------------------ running
    def run(self, step: str, **kwargs) -> StepResult:
        """Run one step (a name of :data:`STEPS`) with its keyword arguments; an
        NdiError comes back as ``ok=False`` with the message; the session stays usable."""
        if step not in STEPS:
            res = StepResult(step, False, error=f"unknown step {step!r}; steps: {', '.join(STEPS)}")
            self._finish(res)
            return res
        if not self._lock.acquire(blocking=False):
            return StepResult(step, False, error="another step is still running; wait for it to finish")
        cap = _Capture()
        root = logging.getLogger("ndi_studio")
        root.addHandler(cap)
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:
                    summary = getattr(self, f"_step_{step}")(**kwargs) or ""
                    res = StepResult(step, True, summary)
                except NdiError as e:
                    res = StepResult(step, False, error=str(e))
            for w in caught:
                msg = str(w.message)
                if not issubclass(w.category, UserWarning):
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
                elif msg not in cap.messages:
                    cap.messages.append(msg)
        finally:
            root.removeHandler(cap)
            self._lock.release()
        res.notes = cap.messages
        res.seconds = time.perf_counter() - t0
        if step != "export":
            self.view_version += 1
        if step == "export" and self.post_error is not None and res.ok:
            res.ok = False
            res.error = (f"the plan was written ({self.export_files.get('plan')}) but no RAPID: "
                         f"{self.post_error}")
        self._finish(res)
        return res

    def _finish(self, res: StepResult) -> None:
        for n in res.notes:
            self.note(res.step, "warning", n)
        if res.ok:
            self.note(res.step, "info", f"{res.summary} ({res.seconds:.1f} s)")
        else:
            self.note(res.step, "error", res.error or "failed")
        self.results.append(res)

    def note(self, step: str, level: str, text: str) -> None:
        """Add a line to the session log (level "info" | "warning" | "error")."""
        self.log.append(LogEntry(level, step, text))

    def _drop_from(self, step: str) -> None:
        """Forget the results of ``step`` and every later step."""
        k = STEPS.index(step)
        if k <= STEPS.index("mesh"):
            self.pipeline, self._surface = None, None
            self._bump("mesh")
        if k <= STEPS.index("segment"):
            self.segments, self.segment_report, self._raycaster = [], None, None
            self.corners = {}
            self._bump("segment", "corners")
        if k <= STEPS.index("plan"):
            self.planned_plan = None
        if k <= STEPS.index("refine"):
            self._bump("plan")
            self.plan, self.refine_report, self.refined = self.planned_plan, None, False
            self.coverage = self.figures = None
            if self.plan is not None:
                self._judge()
        self.export_files, self.post_error = {}, None

    def _bump(self, *what: str) -> None:
        """Mark results as new (a layer's key changes, so the view uploads it again)."""
        for w in what:
            self._generation[w] = self._generation.get(w, 0) + 1

    def _key(self, what: str) -> str:
        return f"{what}:{self._generation.get(what, 0)}"

    # ------------------------------------------------------------------ the steps
    def _step_calibrate(self, captures: str | Path, out: str | Path | None = None, mode: str | None = None,
                        method: str = "park", min_corners: int = 8) -> str:
        """Hand-eye calibration from a ChArUco capture folder, written like
        ``ndi-studio calibrate`` does; an eye-to-hand result is used for the next scans."""
        from ..calibration.hand_eye import HandEyeParams, calibrate_folder, load_captures
        from ..scan.handeye_frame import DEFAULT_PATH, hand_eye_to_dict

        doc, _, _ = load_captures(captures)
        params = HandEyeParams(mode=mode or doc.get("mode", "eye_to_hand"), method=method, min_corners=int(min_corners))
        res = calibrate_folder(captures, params)
        path = Path(out) if out else DEFAULT_PATH
        if res.mode == "eye_to_hand":
            text = hand_eye_to_dict(res.transform, "mm", method=res.method, quality=res.to_dict(),
                                    captures=str(Path(captures)))
        else:
            text = {"schema": "ndi-studio/hand_eye_flange@1", "T_flange_camera": res.transform.tolist(),
                    "units": "mm", "quality": res.to_dict()}
        write_text(path, json.dumps(text, indent=1) + "\n")
        self.calibration, self.calibration_path = res, path
        if res.mode == "eye_to_hand":
            self.options = dataclasses.replace(self.options, hand_eye=str(path))
        else:
            self.note("calibrate", "warning", "eye-in-hand calibration written; scans still need T_base_camera")
        return (f"{res.views_used} views, residual {res.residual_mm:.2f} mm / {res.residual_deg:.3f}°, "
                f"reprojection {res.reprojection_px:.2f} px -> {path}")

    def _step_scan(self, path: str | Path | None = None, units: str | None = None,
                   hand_eye: str | Path | None = None) -> str:
        """Import a scan (cloud or mesh) into mm, base frame; drops every later result.

        ``units``: "mm" | "m" | "" (guess) | None (keep the option); ``hand_eye``: a
        hand_eye.json path | a 4 x 4 T_base_camera (mm) | "" (calibration/hand_eye.json
        if present, else identity) | None (keep)."""
        from ..scan.importer import load_scan

        if units is not None:
            if units not in ("", "mm", "m"):
                raise NdiError(f"unknown units {units!r}", "use mm, m, or leave empty to guess")
            self.options = dataclasses.replace(self.options, units=units or None)
        if hand_eye is not None:
            he = (str(hand_eye) or None) if isinstance(hand_eye, (str, Path)) else np.asarray(hand_eye, dtype=float)
            self.options = dataclasses.replace(self.options, hand_eye=he)
        p = Path(path) if path else self.scan_path
        if p is None:
            raise NdiError("no scan file given", "choose a scan (PLY, PCD, XYZ, PTS cloud or PLY, STL, OBJ mesh)")
        scan = load_scan(p, units=self.options.units, hand_eye=self.options.hand_eye)
        for n in scan.notes:
            self.note("scan", "info", n)
        self.scan_path, self.scan = p, scan
        self._bump("scan")
        self._drop_from("mesh")
        lo, hi = scan.bounds()
        kind = f"mesh of {len(scan.triangles)} faces" if scan.is_mesh else f"{scan.n_points} points"
        return f"{p.name}: {kind}, {np.round(hi - lo).astype(int).tolist()} mm, frame: {scan.frame_source}"

    def _step_mesh(self, roi: Any = None) -> str:
        """Clean (ROI, outliers, table) and mesh the scan (ball pivoting). ``roi``:
        "xmin,ymin,zmin,xmax,ymax,zmax" mm or a 6-sequence | "" (the cell's) | None (keep)."""
        from ..scan.clean import CleanParams, parse_roi
        from ..scan.meshing import MeshParams
        from ..segment.decomposition import scan_to_mesh

        if roi is not None:
            self.options = dataclasses.replace(self.options, roi=parse_roi(roi) if len(roi) else None)
        if self.scan is None:
            if self.scan_path is None:
                raise NdiError("load a scan first (Scan step)")
            self._step_scan()
        box = self.options.roi if self.options.roi is not None else tuple(self.cell.roi.box)
        res = scan_to_mesh(self.scan, roi=box, clean=CleanParams(), mesh=MeshParams())
        self._drop_from("segment")
        self.pipeline = res
        self._bump("mesh")
        m = res.mesh
        text = f"{len(m.vertices)} vertices, {len(m.triangles)} triangles, {m.get_surface_area():.0f} mm²"
        for r in res.clean.remnant_reasons:  # loud: the kept part may not be the part
            log.warning("REMNANT: %s", r)
            text += f"; WARNING: {r}"
        return text

    def _step_segment(self, min_cell_area: float | None = None) -> str:
        """Morse-style decomposition of the part mesh; failed segments keep their reason."""
        from ..segment.decomposition import SegmentParams, decompose

        if self.pipeline is None:
            raise NdiError("mesh the scan first (Mesh step)")
        if min_cell_area is not None and min_cell_area < 0:
            raise NdiError(f"minimum cell area {min_cell_area} must be 0 or more")
        params = SegmentParams(probe_width=self.probe.scan_width, min_cell_area=min_cell_area)
        segs, rep = decompose(self.pipeline.mesh, params)
        self._drop_from("plan")
        self.segments, self.segment_report, self.segment_params = segs, rep, params
        self._bump("segment")
        self.pipeline.segments, self.pipeline.segment_report = segs, rep
        ok = sum(s.ok for s in segs)
        return f"{len(segs)} segment(s), {ok} ok" + ("" if ok == len(segs) else f", {len(segs) - ok} failed")

    def ok_segments(self) -> list:
        return [s for s in self.segments if s.ok]

    def _step_plan(self, segment_id: int | None = None) -> str:
        """Plan every ok segment (``segment_id`` None) or re-plan one; then judge."""
        from ..edgefit.planner import EdgeFitParams, plan_segments

        ok = self.ok_segments()
        if not self.segments:
            raise NdiError("segment the mesh first (Segment step)")
        if not ok:
            raise NdiError("no segment passes the planner's preconditions", "see the segment list for the reasons")
        if segment_id is not None:
            chosen = [s for s in self.segments if s.id == int(segment_id)]
            if not chosen:
                raise NdiError(f"there is no segment {segment_id}")
            if not chosen[0].ok:
                raise NdiError(f"segment {segment_id} cannot be planned: {chosen[0].reason}")
            todo = chosen
        else:
            todo = ok
        method, probe, spacing = self.options.method, self.probe, self.options.spacing
        picked = {k: self.corners[s.id] for k, s in enumerate(todo) if self.corners.get(s.id)}
        if picked and method == "edgefit":
            new = plan_segments([s.mesh for s in todo], probe, EdgeFitParams(spacing=spacing), corner_overrides=picked)
        else:
            if picked:
                self.note("plan", "warning", f"picked corners are used by edgefit only, not {method}")
            new = planners()[method]([s.mesh for s in todo], probe, spacing)
        for seg in new.segments:  # planner ids are list positions -> segment ids
            seg.id = int(todo[seg.id].id)
        if segment_id is None or self.planned_plan is None:
            plan = new
        else:  # replace (or add) that segment's plan, keep the others and their order
            segs = list(self.planned_plan.segments)
            ids = [int(s.id) for s in segs]
            if int(segment_id) in ids:
                segs[ids.index(int(segment_id))] = new.segments[0]
            else:
                segs.append(new.segments[0])
            plan = Plan(probe, segs, dict(self.planned_plan.extras))
        self._drop_from("plan")
        self.planned_plan = plan
        self._drop_from("refine")
        n = sum(len(s.passes) for s in plan.segments)
        return f"{method}: {len(plan.segments)} segment(s), {n} passes; {self._figure_line()}"

    def _step_refine(self) -> str:
        """Refinement, redundancy elimination and coverage fill (each switchable) on the
        planned plan; then judge. Says "refinement not available" without the module."""
        if self.planned_plan is None:
            raise NdiError("plan first (Plan step)")
        refine_plan, RefineParams = _refine_api()
        o = self.options
        if not (o.refine or o.redundancy or o.fill):
            raise NdiError("all three refinement switches are off", "switch on refine, redundancy or fill")
        meshes = {int(s.id): s.mesh for s in self.segments}
        unmeasured = self.pipeline.mesh_report.repair.unmeasured_centroids if self.pipeline is not None else None
        plan, report = refine_plan(self.planned_plan, meshes, self.probe,
                                   RefineParams(refine=o.refine, redundancy=o.redundancy, fill=o.fill), unmeasured)
        self.export_files, self.post_error = {}, None
        self.plan, self.refine_report, self.refined = plan, report, True
        self._bump("plan")
        self._judge()
        tot = report.totals() if hasattr(report, "totals") else {}
        bits = [f"{tot[k]} {k.replace('_', ' ')}" for k in ("moved_points", "skip_points", "supplementary_passes")
                if k in tot]
        return f"{', '.join(bits) or 'done'}; {self._figure_line()}"

    def _step_export(self, out_dir: str | Path | None = None, name: str | None = None,
                     rapid: bool | None = None, picture: bool | None = None) -> str:
        """Write plan.json (+ mesh, segments, optional scan map) and post-process to RAPID.
        An unsafe plan keeps plan.json; the post-processor's message is returned as the
        step's error (see :meth:`run`)."""
        from ..meshio import write_triangle_mesh
        from ..segment.files import write_segments
        from ..planio import write_plan

        if self.plan is None:
            raise NdiError("plan first (Plan step)")
        out = Path(out_dir) if out_dir else self.out_dir
        if out.exists() and not out.is_dir():
            raise NdiError(f"{out} exists and is not a folder", "give a folder for the results")
        rapid = self.options.rapid if rapid is None else bool(rapid)
        picture = self.options.picture if picture is None else bool(picture)
        name = name or self.options.name or (self.scan_path.stem if self.scan_path else "NdiScan")
        self.out_dir = out
        verifier, fit_note = None, ""
        if rapid:  # the plan job's robot fit: failing passes run reversed, tilted or split
            from ..postproc.post import Verifier
            from ..postproc.robot_fit import fit_plan

            try:
                verifier = Verifier(self.cell)
            except NdiError:
                verifier = None  # the post-processor says why below
            if verifier is not None:
                fitted, fit = fit_plan(self.plan, verifier)
                if fit.changes:
                    self.plan = fitted
                    self._judge()
                    fit_note = f"; robot fit changed {len(fit.changes)} pass(es): " + "; ".join(
                        f"segment {c['segment']} pass {c['pass']}: {c['fix']}" for c in fit.changes)
        plan = self.plan
        src = self.scan_path.name if self.scan_path else "(in memory)"
        plan.extras["metrics"] = {"judged_on": "scanned mesh", **(self.figures or {})}
        plan.extras["provenance"] = {
            "tool": f"ndi-studio {__version__} (gui)",
            "input": src,
            "method": self.options.method,
            "options": {k: (list(v) if isinstance(v, tuple) else v)
                        for k, v in dataclasses.asdict(self.options).items() if k not in ("hand_eye", "name")},
            "probe": self.probe.to_dict(),
            "refined": bool(self.refined),
            "corner_overrides": {str(k): [list(p) for p in v] for k, v in sorted(self.corners.items()) if v},
        }
        # one transaction, as the commands: ``out`` holds the previous complete export
        # or this one; a refused program keeps the previous one and leaves this
        # export (plan, report of the refusal) in OUT.failed/
        from ..transaction import failed_folder, final_path, output_folder

        self.export_files, self.post_error = {}, None
        staged: dict[str, Any] = {}
        refused: list[_Refused] = []
        try:
            with output_folder(out, "gui export") as stage:
                try:
                    wrote = self._write_export(stage, plan, src, name, rapid, picture, verifier, staged)
                except _Refused as r:
                    refused.append(r)
                    raise
        except NdiError:
            if not refused:
                raise
            fold = failed_folder(out)
            self.export_files = {k: ([final_path(x, stage, fold) for x in v] if isinstance(v, list)
                                     else final_path(v, stage, fold)) for k, v in staged.items()}
            return f"plan.json written to {fold} (the previous export in {out} is kept); RAPID refused{fit_note}"
        self.export_files = {k: ([final_path(x, stage, out) for x in v] if isinstance(v, list)
                                 else final_path(v, stage, out)) for k, v in staged.items()}
        return f"{wrote} written to {out}{fit_note}"

    def _write_export(self, out: Path, plan, src: str, name: str, rapid: bool, picture: bool, verifier,
                      files: dict[str, Any]) -> str:
        """Write the export into the staging folder ``out``; raise :class:`_Refused`
        when the program is refused (``self.post_error`` says why)."""
        from ..meshio import write_triangle_mesh
        from ..segment.files import write_segments
        from ..planio import write_plan

        files["mesh"] = str(write_triangle_mesh(self.pipeline.mesh, out / "mesh.ply"))
        files["segments"] = str(write_segments(out / "segments", self.segments, self.segment_report, src,
                                               self.segment_params))
        files["plan"] = str(write_plan(plan, out / "plan.json"))
        if picture:
            from ..scanmap_render import render_scan_map

            render_scan_map(self.surface(), self.coverage, plan, out / "scanmap.png",
                            title=f"{src}: {self.options.method}")
            files["scanmap"] = str(out / "scanmap.png")
        clean = getattr(self.pipeline, "clean", None)
        if rapid and clean is not None and clean.remnant and not self.options.accept_remnant:
            self.post_error = ("cleaning kept what looks like a remnant of the part, or the scan holds a "
                               "second part: " + "; ".join(clean.remnant_reasons)
                               + " (check the scan and the ROI, or accept the remnant)")
            raise _Refused(out, self.post_error)
        if not rapid:
            return "plan.json"
        from ..postproc.post import post_process

        try:
            pr = post_process(plan, self.cell, out, name, source="plan.json")
        except NdiError as e:
            self.post_error = str(e)
            if verifier is not None:
                from ..postproc.placement import search_placement

                found = search_placement(plan, verifier)
                if found is not None:
                    self.post_error += f"\nsuggested placement: {found.sentence()}"
            raise _Refused(out, self.post_error) from None
        files["rapid"] = [str(m) for m in pr.modules]
        files["trajectory"] = str(pr.trajectory)
        files["post_report"] = str(pr.report)
        return f"plan.json and RAPID ({len(pr.modules)} module(s), {pr.n_targets} targets)"

    # ------------------------------------------------------------------ judge
    def surface(self):
        """The coverage model's surface of the meshed scan (built once per mesh)."""
        from ..coverage import SurfaceModel

        if self._surface is None:
            if self.pipeline is None:
                raise NdiError("mesh the scan first (Mesh step)")
            self._surface = SurfaceModel.from_mesh(self.pipeline.mesh)
        return self._surface

    def _judge(self) -> None:
        from ..coverage import judge

        self.coverage = judge(self.surface(), self.plan, self.cell.speeds)
        self.figures = self.coverage.to_dict()

    def _figure_line(self) -> str:
        f = self.figures or {}
        if not f:
            return "not judged"
        edge = "n/a" if f.get("edge_coverage") is None else f"{100 * f['edge_coverage']:.1f} %"
        return f"coverage {100 * f['coverage']:.1f} %, edge {edge}, {f['inspection_time_s']:.0f} s"

    # ------------------------------------------------------------------ picking corners
    def pick(self, origin, direction) -> tuple[int, np.ndarray] | None:
        """Cast one ray (base frame, mm) at the segments; (segment id, hit point) or None."""
        if not self.segments:
            return None
        if self._raycaster is None:
            scene = o3d.t.geometry.RaycastingScene()
            ids = {}
            for s in self.segments:
                gid = scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(s.mesh))
                ids[int(gid)] = int(s.id)
            self._raycaster = (scene, ids)
        scene, ids = self._raycaster
        d = np.asarray(direction, dtype=float).reshape(3)
        d = d / (np.linalg.norm(d) or 1.0)
        ray = np.concatenate([np.asarray(origin, dtype=float).reshape(3), d])[None].astype(np.float32)
        hit = scene.cast_rays(o3d.core.Tensor(ray))
        t = float(hit["t_hit"].numpy()[0])
        if not np.isfinite(t):
            return None
        return ids[int(hit["geometry_ids"].numpy()[0])], ray[0, :3].astype(float) + t * d

    def add_corner(self, segment_id: int, point) -> None:
        """Add an operator corner (base-frame point near the segment's outline) for the
        next planning of that segment; the planner snaps it to the boundary."""
        if int(segment_id) not in {int(s.id) for s in self.segments}:
            raise NdiError(f"there is no segment {segment_id}")
        p = tuple(float(x) for x in np.asarray(point, dtype=float).reshape(3))
        self.corners.setdefault(int(segment_id), []).append(p)
        self.view_version += 1
        self._bump("corners")
        self.note("plan", "info", f"corner {len(self.corners[int(segment_id)])} for segment {segment_id} at "
                   f"({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) mm; plan the segment to use it")

    def clear_corners(self, segment_id: int | None = None) -> None:
        self.view_version += 1
        self._bump("corners")
        if segment_id is None:
            self.corners = {}
        else:
            self.corners.pop(int(segment_id), None)

    # ------------------------------------------------------------------ text for the panels
    def segment_rows(self) -> list[str]:
        """One line per segment: id, ok / FAILED with the reason, area, extent."""
        rows = []
        for s in self.segments:
            planned = self.plan is not None and any(p.id == s.id for p in self.plan.segments)
            state = ("planned" if planned else "ok") if s.ok else f"FAILED: {s.reason}"
            c = len(self.corners.get(int(s.id), []))
            rows.append(f"#{s.id}  {s.area:.0f} mm²  {s.extent[0]:.0f}×{s.extent[1]:.0f} mm  {state}"
                        + (f"  ({c} corners)" if c else ""))
        return rows

    def figure_rows(self) -> list[tuple[str, str]]:
        """(label, value) for the figures panel; '-' before judging."""
        f = self.figures or {}
        rows = []
        for key, label, unit in FIGURE_ROWS:
            v = f.get(key)
            if v is None:
                text = "-" if not f else "n/a"
            elif unit == "pct":
                text = f"{100 * v:.1f} %"
            elif unit == "int":
                text = f"{int(v)}"
            elif unit == "s":
                text = f"{v:.1f} s"
            else:
                text = f"{v:.0f} mm"
            rows.append((label, text))
        return rows

    def status(self) -> str:
        """The last step's outcome, for the status line."""
        if not self.results:
            return "ready"
        r = self.results[-1]
        if r.ok:
            return f"{r.step}: {r.summary}"
        return f"{r.step} failed: {(r.error or '').splitlines()[0]}"

    # ------------------------------------------------------------------ geometry for the 3-D view
    def layers(self) -> list[Layer]:
        """The 3-D view's content for the current state (plain Open3D geometry)."""
        out: list[Layer] = []
        if self.scan is not None and self.pipeline is None:
            if self.scan.is_mesh:
                out.append(Layer("scan", _painted(self.scan.to_mesh(), SCAN_COLOR), "mesh", "scan",
                                 key=self._key("scan")))
            else:
                step = max(1, int(np.ceil(self.scan.n_points / VIEW_POINTS)))   # display only
                pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(self.scan.points[::step]))
                pc.paint_uniform_color(SCAN_COLOR)
                out.append(Layer("scan", pc, "points", "scan", 2.0, self._key("scan")))
        if self.pipeline is not None and not self.segments:
            out.append(Layer("mesh", _painted(self.pipeline.mesh, MESH_COLOR), "mesh", "mesh", key=self._key("mesh")))
        if self.segments:
            for s in self.segments:
                color = SEGMENT_COLORS[int(s.id) % len(SEGMENT_COLORS)] if s.ok else FAILED_COLOR
                out.append(Layer(f"segment_{s.id}", _painted(s.mesh, color), "mesh", "segments",
                                 key=self._key("segment")))
        if self.coverage is not None and self.pipeline is not None:
            for name, m in scanmap_meshes(self.pipeline.mesh, self.coverage.tri_pass_count):
                out.append(Layer(f"scanmap_{name}", m, "mesh", "scanmap", key=self._key("plan")))
        if self.plan is not None:
            scan, transit, points, skips = pass_geometry(self.plan, lift=0.6)
            k = self._key("plan")
            out += [Layer("passes_scan", scan, "lines", "passes", 2.0, k),
                    Layer("passes_transit", transit, "lines", "passes", 1.0, k),
                    Layer("pass_points", points, "points", "passes", 3.0, k),
                    Layer("skip_points", skips, "points", "passes", 7.0, k)]
        pts = [p for v in self.corners.values() for p in v]
        if pts:
            pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(pts, dtype=float)))
            pc.paint_uniform_color(CORNER_POINT)
            out.append(Layer("corners", pc, "points", "passes", 10.0, self._key("corners")))
        return out

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(min, max) of what is shown, mm; None when nothing is loaded."""
        if self.pipeline is not None:
            v = np.asarray(self.pipeline.mesh.vertices)
        elif self.scan is not None:
            v = self.scan.points
        else:
            return None
        return v.min(axis=0), v.max(axis=0)


def _refine_api() -> tuple[Callable, type]:
    """(refine_plan, RefineParams) of ndi_studio.refine.chain, or NdiError saying
    refinement is not available (module not there yet)."""
    try:
        from ..refine.chain import RefineParams, refine_plan
    except ModuleNotFoundError as e:
        raise NdiError(f"{REFINE_UNAVAILABLE}: this build has no {e.name} module",
                       "export the plan as planned, or update NDI Studio") from None
    except ImportError as e:
        raise NdiError(f"{REFINE_UNAVAILABLE}: {e}", "export the plan as planned") from None
    return refine_plan, RefineParams


def refine_available() -> bool:
    """True when the refinement module can be imported."""
    try:
        _refine_api()
        return True
    except NdiError:
        return False


VIEW_TRIANGLES = 25000     # triangles drawn per mesh at most (see for_view)
VIEW_POINTS = 30000        # scan points drawn at most
LIGHT = np.array([0.3, 0.4, 1.0]) / np.linalg.norm([0.3, 0.4, 1.0])


def shade(mesh: o3d.geometry.TriangleMesh, color) -> o3d.geometry.TriangleMesh:
    """Paint ``mesh`` ``color`` (RGB 0..1) with simple diffuse lighting baked into the
    vertex colours (60 % ambient + 40 % |n · light|, light from above and in front),
    so the view can draw it with an unlit shader — cheap on a software renderer — and
    still show the shape. A surface facing straight up keeps 96 % of its colour."""
    if not mesh.has_vertex_normals():
        mesh.compute_vertex_normals()
    n = np.asarray(mesh.vertex_normals)
    k = 0.6 + 0.4 * np.abs(n @ LIGHT)
    mesh.vertex_colors = o3d.utility.Vector3dVector(np.clip(k[:, None] * np.asarray(color, dtype=float)[None], 0, 1))
    return mesh


def for_view(mesh: o3d.geometry.TriangleMesh, max_triangles: int = VIEW_TRIANGLES) -> o3d.geometry.TriangleMesh:
    """A copy of ``mesh`` for drawing: as is up to ``max_triangles``, else simplified by
    vertex clustering (voxel from the area per allowed triangle) — the software renderer
    stalls on large buffers. Display only: every figure is computed on the full mesh."""
    m = o3d.geometry.TriangleMesh(mesh.vertices, mesh.triangles)
    n = len(m.triangles)
    if n > max_triangles:
        voxel = float(np.sqrt(2.0 * m.get_surface_area() / max_triangles))
        m = m.simplify_vertex_clustering(voxel, o3d.geometry.SimplificationContraction.Average)
        m.remove_degenerate_triangles()
        m.remove_unreferenced_vertices()
    return m


def _painted(mesh: o3d.geometry.TriangleMesh, color) -> o3d.geometry.TriangleMesh:
    m = for_view(mesh)
    m.compute_vertex_normals()
    return shade(m, color)


SCANMAP_CLASSES = (("uninspected", 0, 0), ("once", 1, 1), ("several", 2, None))


def scanmap_meshes(mesh: o3d.geometry.TriangleMesh, pass_count: np.ndarray
                   ) -> list[tuple[str, o3d.geometry.TriangleMesh]]:
    """The scan map as one mesh per class of :func:`ndi_studio.scanmap_render.triangle_colors`
    — never inspected (red), by one pass (green), by several (blue) — each painted its
    colour (lighting baked in, :func:`shade`); together they hold every triangle once. (Three compact meshes, not one with
    unshared vertices: a software renderer takes minutes to present the latter.)"""
    from ..scanmap_render import triangle_colors

    v = np.asarray(mesh.vertices, dtype=float)
    t = np.asarray(mesh.triangles, dtype=np.int64)
    count = np.asarray(pass_count)
    if len(count) != len(t):
        raise ValueError(f"{len(count)} pass counts for {len(t)} triangles")
    out = []
    for name, lo, hi in SCANMAP_CLASSES:
        sel = (count >= lo) if hi is None else ((count >= lo) & (count <= hi))
        if not sel.any():
            continue
        used, inv = np.unique(t[sel].ravel(), return_inverse=True)
        m = for_view(o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v[used]),
                                               o3d.utility.Vector3iVector(inv.reshape(-1, 3).astype(np.int32))),
                     max(1000, int(VIEW_TRIANGLES * sel.mean())))
        m.compute_vertex_normals()
        out.append((name, shade(m, triangle_colors(np.array([lo]))[0])))
    return out


def pass_geometry(plan: Plan, lift: float = 0.5):
    """(inspecting moves LineSet, other moves LineSet, pass points, skip-ahead points):
    the plan's poses lifted ``lift`` mm along each pose's z (off the surface). A move
    inspects when both its ends have ``scan`` true; moves between passes never do."""
    pts, scan_flags, pass_start = [], [], []
    n = 0
    for p in plan.passes():
        if not len(p):
            continue
        pts.append(p.points + lift * p.rotations()[:, :, 2])
        scan_flags.append(p.scan)
        pass_start.append(n)
        n += len(p)
    P = np.concatenate(pts) if pts else np.zeros((0, 3))
    S = np.concatenate(scan_flags) if scan_flags else np.zeros(0, bool)
    if n > 1:
        a = np.arange(n - 1)
        same_pass = ~np.isin(a + 1, np.asarray(pass_start))
        inspecting = same_pass & S[:-1] & S[1:]
        lines = np.stack([a, a + 1], axis=1)
    else:
        lines, inspecting = np.zeros((0, 2), np.int64), np.zeros(0, bool)

    def lineset(mask, color):
        ls = o3d.geometry.LineSet(o3d.utility.Vector3dVector(P), o3d.utility.Vector2iVector(lines[mask].astype(np.int32)))
        ls.paint_uniform_color(color)
        return ls

    def cloud(mask, color):
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P[mask]))
        pc.paint_uniform_color(color)
        return pc

    return (lineset(inspecting, SCAN_LINE), lineset(~inspecting, TRANSIT_LINE), cloud(S, PASS_POINT),
            cloud(~S, SKIP_POINT))
