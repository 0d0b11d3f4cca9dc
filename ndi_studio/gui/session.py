"""The GUI's state and steps: one technician's session, without any window code.

A :class:`Session` holds what the technician has done so far — calibration, scan,
part mesh, segments, plan (as planned and as refined), the coverage judge's result
and the export — and runs each step by calling the same pipeline functions the CLI
calls (``ndi-studio calibrate`` / ``plan``): :func:`~ndi_studio.calibration.calibrate.calibrate`,
:func:`~ndi_studio.scan.importer.load_scan`,
:func:`~ndi_studio.job.chain.mesh_scan` and
:func:`~ndi_studio.segment.decomposition.decompose`,
:mod:`~ndi_studio.job.planners` (with the operator's picked corners and primary
edges for a method that takes them, :attr:`~ndi_studio.job.planners.Planner.decides`),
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

import contextlib
import dataclasses
import logging
import threading
import time
import warnings
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..config import CellConfig, load_cell
from ..errors import NdiError
from ..job import steps
from ..job.pipeline import Pipeline
from ..job.options import PlanOptions, effective_cell, parse_roi
from ..job.planners import METHODS, planner_named, planners_offering
from ..job.steps import Job
from ..types import ProbeSpec
from .steplog import LogEntry, StepCapture, StepResult
from .state import JobState
from .texts import PanelText
from .decisions import Decisions
from .layers import session_layers
from .picking import OperatorPicks
from .view import Layer
from .worker import Cancelled, StageLog, StepControl, restore, snapshot

log = logging.getLogger(__name__)

STEPS = ("calibrate", "scan", "mesh", "segment", "plan", "refine", "robot", "export")
REFINE_UNAVAILABLE = "refinement not available"
#: what a cancelled step puts back as it was
UNDONE_BY_CANCEL = ("job", "decisions", "refined", "export_files", "post_error", "_generation", "_raycaster",
                    "calibration", "calibration_path", "scan_path", "_options", "cell", "step_args", "view_version")


class Session(JobState, PanelText, OperatorPicks):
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
        self.calibration: Any = None          # calibration.calibrate.Calibration
        self.calibration_path: Path | None = None
        self.scan_path: Path | None = None
        self.job: Job = Job("(no scan)", self.cell, self.options)   # the one job (ndi_studio.job)
        self.refined = False
        self.export_files: dict[str, Any] = {}
        self.post_error: str | None = None
        self.decisions = Decisions()          # the operator's corners and primary edges
        self.step_args: dict[str, dict[str, Any]] = {}   # the last successful run's arguments, per step
        self.cell_path: Path | None = Path(cell_path) if cell_path else None
        self.selected_segment: int | None = None   # outlined in the view
        self.preview = None                   # robot check of the plan (gui.robot_view.ProgramPreview)
        self.robot_index = 0                  # the program target the robot is drawn at
        self.robot_model = None                    # (RobotModel, link shapes, cell) for the robot view
        self.view_version = 0                 # bumped whenever what the 3-D view shows may change
        self._generation: dict[str, int] = {}  # per result kind, for the layers' keys
        self._raycaster = None
        self._lock = threading.Lock()
        self.control = StepControl()          # cancel and progress of the running step

    # ------------------------------------------------------------------ the job's state
    @property
    def options(self) -> PlanOptions:
        """The plan options (the job's): set them through :meth:`set_options` to check them."""
        return self._options

    @options.setter
    def options(self, value: PlanOptions) -> None:
        self._options = value
        if getattr(self, "job", None) is not None:
            self.job.options = value

    @property
    def pipeline(self) -> Pipeline:
        """The job's stages for the current options (the same pipeline ``ndi-studio
        plan`` builds)."""
        return Pipeline.for_options(self.options)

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
        if new.method not in METHODS:
            raise NdiError(f"unknown planning method {new.method!r}", f"use one of {', '.join(METHODS)}")
        cell = effective_cell(self.base_cell, new)
        if new.spacing is not None and not (0 < new.spacing <= cell.probe.breadth):
            raise NdiError(f"spacing {new.spacing} must be in (0, breadth = {cell.probe.breadth:g}] mm",
                           "pass points no further apart than the probe breadth")
        probe_changed = cell.probe_spec() != self.probe or new.spacing != self.options.spacing
        self.options, self.cell = new, cell
        self.job.cell = cell
        if probe_changed and self.plan is not None:
            self._drop_from("plan")
            self.note("plan", "info", "probe or spacing changed: plan again")

    def set_cell(self, path: str | Path | None) -> None:
        """Load another cell file (None: the built-in cell); later results are dropped."""
        cell = load_cell(path)
        self.base_cell, self.cell_path = cell, (Path(path) if path else None)
        self.cell = self.job.cell = effective_cell(cell, self.options)
        self._drop_from("mesh")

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
        cap, stage = StepCapture(), StageLog(self.control)
        root = logging.getLogger("ndi_studio")
        root.addHandler(cap)
        root.addHandler(stage)
        t0 = time.perf_counter()
        saved = snapshot(self, UNDONE_BY_CANCEL)
        self.control.begin(step, self._size(), cancellable=step != "export")
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:
                    summary = getattr(self, f"_step_{step}")(**kwargs) or ""
                    self.control.end(time.perf_counter() - t0)     # no cancel lands after this
                    res = StepResult(step, True, summary)
                    self.step_args[step] = dict(kwargs)
                except NdiError as e:
                    self.control.end(None)
                    res = StepResult(step, False, error=str(e))
            for w in caught:
                msg = str(w.message)
                if not issubclass(w.category, UserWarning):
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
                elif msg not in cap.messages:
                    cap.messages.append(msg)
        except Cancelled:
            self.control.end(None)
            restore(self, saved)
            res = StepResult(step, False, error=f"{step} cancelled: the session is as it was before it",
                             cancelled=True)
        finally:
            self.control.end(None)
            root.removeHandler(cap)
            root.removeHandler(stage)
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

    def cancel(self) -> bool:
        """Ask the running step to stop (from any thread); False when nothing runs or
        the step cannot be cancelled now (it is writing files)."""
        return self.control.cancel()

    def progress(self):
        """The running step's :class:`~.worker.Progress` (an estimate), or None."""
        return self.control.progress()

    def _size(self) -> int:
        """Points (or vertices) of the scan, for the progress estimate."""
        if self.scan is not None:
            return int(self.scan.n_points)
        return 200_000 if self.scan_path is not None else 20_000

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
        """Forget the results of ``step`` and every later step: the job's through the
        pipeline (:meth:`~ndi_studio.job.pipeline.Pipeline.clear_after`, the one
        invalidation), the window's own (picked corners, the robot check, the view)
        here."""
        k, job = STEPS.index(step), self.job
        self.view_version += 1
        if k <= STEPS.index("refine"):
            stage = step if step in ("mesh", "segment", "plan", "refine") else "mesh"
            self.pipeline.clear_after(job, stage, inclusive=True)
        if k <= STEPS.index("mesh"):
            self._bump("mesh")
        if k <= STEPS.index("segment"):
            self._raycaster = None
            self.decisions.forget()
            self.selected_segment = None
            self._bump("segment", "corners")
        if k <= STEPS.index("refine"):
            self._bump("plan")
            self.refined, self.preview = False, None
            if job.plan is not None:
                self._judge()
        self.export_files, self.post_error = {}, None

    @contextlib.contextmanager
    def hold(self):
        """Keep steps from starting while the caller reads or replaces the session's
        state (a save, a restore); NdiError when a step is running."""
        if not self._lock.acquire(blocking=False):
            raise NdiError("a step is still running", "wait for it to finish")
        try:
            yield self
        finally:
            self._lock.release()

    def mark_changed(self, *what: str) -> None:
        """Results of the kinds ``what`` ("scan", "mesh", "segment", "plan", "corners")
        were replaced from outside the steps (a restored session): the view redraws them."""
        self._bump(*what)
        self.preview = None if "plan" in what else self.preview
        self.view_version += 1

    def _bump(self, *what: str) -> None:
        """Mark results as new (a layer's key changes, so the view uploads it again)."""
        for w in what:
            self._generation[w] = self._generation.get(w, 0) + 1

    def _key(self, what: str) -> str:
        return f"{what}:{self._generation.get(what, 0)}"

    # ------------------------------------------------------------------ the steps
    def _step_calibrate(self, captures: str | Path, out: str | Path | None = None, mode: str | None = None,
                        method: str | None = None, min_corners: int = 8) -> str:
        """Hand-eye calibration from a ChArUco capture folder, written like
        ``ndi-studio calibrate`` does; an eye-to-hand result is used for the next scans."""
        from ..job.calibration import calibrate_captures

        res, path, _ = calibrate_captures(captures, out, mode=mode, method=method, min_corners=int(min_corners),
                                          before_write=lambda _: self.control.set_cancellable(False))
        self.calibration, self.calibration_path = res, path
        if res.mode == "eye_to_hand":
            self.options = dataclasses.replace(self.options, hand_eye=str(path))
        else:
            self.note("calibrate", "warning", "eye-in-hand calibration written; scans still need T_base_camera")
        return (f"{res.verdict.quality}: {res.views_used} views, reprojection {res.reprojection_px:.2f} px, "
                f"± {res.uncertainty.part_mm:.2f} mm at the part ({res.uncertainty.distance_mm:.0f} mm away), "
                f"chain {res.residual_mm:.2f} mm / {res.residual_deg:.3f}° -> {path}")

    def _step_scan(self, path: str | Path | None = None, units: str | None = None,
                   hand_eye: str | Path | None = None) -> str:
        """Import a scan (cloud or mesh) into mm, base frame (:func:`ndi_studio.job.steps.load`);
        drops every later result.

        ``units``: "mm" | "m" | "" (guess) | None (keep the option); ``hand_eye``: a
        hand_eye.json path | a 4 x 4 T_base_camera (mm) | "" (calibration/hand_eye.json
        if present, else identity) | None (keep)."""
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
        job = steps.new_job(p, self.base_cell, self.options)
        self.pipeline.run_stage(job, "load")
        self.job, self.scan_path = job, p
        for n in job.notes:
            self.note("scan", "info", n)
        self._bump("scan")
        self._drop_from("mesh")
        scan = job.scan
        lo, hi = scan.bounds()
        kind = f"mesh of {len(scan.triangles)} faces" if scan.is_mesh else f"{scan.n_points} points"
        return f"{p.name}: {kind}, {np.round(hi - lo).astype(int).tolist()} mm, frame: {scan.frame_source}"

    def _step_mesh(self, roi: Any = None) -> str:
        """Clean (ROI, outliers, table) and mesh the scan as ``ndi-studio plan`` does
        (:func:`ndi_studio.job.steps.mesh`). ``roi``: "xmin,ymin,zmin,xmax,ymax,zmax" mm
        or a 6-sequence | "" (the cell's) | None (keep)."""
        if roi is not None:
            self.options = dataclasses.replace(self.options, roi=parse_roi(roi) if len(roi) else None)
        if self.scan is None:
            if self.scan_path is None:
                raise NdiError("load a scan first (Scan step)")
            self._step_scan()
        self._drop_from("segment")
        self.pipeline.run_stage(self.job, "mesh")
        self._bump("mesh")
        m = self.job.part.mesh
        text = f"{len(m.vertices)} vertices, {len(m.triangles)} triangles, {m.get_surface_area():.0f} mm²"
        for r in self.job.part.clean.remnant_reasons:  # loud: the kept part may not be the part
            text += f"; WARNING: {r}"
        return text

    def _step_segment(self, min_cell_area: float | None = None) -> str:
        """Morse-style decomposition of the part mesh (:func:`ndi_studio.job.steps.segment`);
        failed segments keep their reason."""
        if self.part is None:
            raise NdiError("mesh the scan first (Mesh step)")
        self._drop_from("plan")
        self.pipeline.run_stage(self.job, "segment", min_cell_area=min_cell_area)
        self._bump("segment")
        segs = self.segments
        ok = sum(s.ok for s in segs)
        return f"{len(segs)} segment(s), {ok} ok" + ("" if ok == len(segs) else f", {len(segs) - ok} failed")

    def ok_segments(self) -> list:
        return [s for s in self.segments if s.ok]

    def _step_plan(self, segment_id: int | None = None) -> str:
        """Plan every segment (``segment_id`` None) or re-plan one, with the picked
        corners (:func:`ndi_studio.job.steps.plan`); then judge."""
        if not self.segments:
            raise NdiError("segment the mesh first (Segment step)")
        if not self.ok_segments() and segment_id is None and not any(s.fallback for s in self.segments):
            raise NdiError("no segment passes the planner's preconditions", "see the segment list for the reasons")
        if self.corners and not planner_named(self.options.method).decides:
            self.note("plan", "warning", f"picked corners are used by {' and '.join(planners_offering('decides'))} "
                      f"only, not {self.options.method}")
        self.pipeline.run_stage(self.job, "plan", segment_id=segment_id, corners=self.corners,
                                directions=self.decisions.directions)
        self._drop_from("refine")
        p = self.plan
        n = sum(len(s.passes) for s in p.segments)
        return f"{self.options.method}: {len(p.segments)} segment(s), {n} passes; {self._figure_line()}"

    def _step_refine(self) -> str:
        """Refinement, redundancy elimination and coverage fill (each switchable) on the
        planned plan (:func:`ndi_studio.job.plan_modifiers.refine`); then judge. Says
        "refinement not available" without the module."""
        if self.planned_plan is None:
            raise NdiError("plan first (Plan step)")
        _refine_api()
        o = self.options
        if not (o.refine or o.redundancy or o.fill):
            raise NdiError("all three refinement switches are off", "switch on refine, redundancy or fill")
        self.preview = None
        self.pipeline.run_stage(self.job, "refine")
        self.export_files, self.post_error = {}, None
        self.refined = True
        self._bump("plan")
        self._judge()
        tot = (self.refine_report or {}).get("totals", {})
        # the skip-ahead points of the plan as drawn (after the fill and its prune), not
        # only those the redundancy step marked
        skips = sum(int((~p.scan).sum()) for p in self.job.plan.passes())
        bits = [f"{tot['moved_points']} moved points"] if "moved_points" in tot else []
        bits.append(f"{skips} skip-ahead points")
        if "supplementary_passes" in tot:
            bits.append(f"{tot['supplementary_passes']} supplementary passes")
        return f"{', '.join(bits) or 'done'}; {self._figure_line()}"

    def _step_robot(self) -> str:
        """Check the plan on the cell's robot as the post-processor will (inverse
        kinematics, reach, joint limits, wrist, configuration; nothing written): the
        robot can then be drawn at any target and the failing ones are marked."""
        from .robot_view import preview_program

        if self.plan is None:
            raise NdiError("plan first (Plan step)")
        self._load_robot_model()
        from ..job.export import cell_obstacles

        obstacles = cell_obstacles(self.job) if self.job.part is not None else None
        self.preview = pv = preview_program(self.plan, self.cell, obstacles=obstacles)
        self.robot_index = 0
        self._bump("robot")
        if pv.collisions:
            return f"{len(pv.collisions)} motion(s) collide: {pv.collisions[0]}; export would refuse the program"
        if pv.n_failed:
            first = int(np.flatnonzero(~pv.ok)[0])
            self.robot_index = first
            return (f"{pv.n_failed} of {len(pv)} targets fail the robot checks (first: {pv.label[first]}: "
                    f"{pv.reason[first]}); export would refuse the program")
        return f"all {len(pv)} targets pass the robot checks" + ("" if obstacles is None else ", every motion clear")

    def _load_robot_model(self) -> None:
        """The cell's robot and its drawn shapes (loaded once per cell)."""
        from ..job.robot_check import robot_for_view

        if self.robot_model is None or self.robot_model[2] is not self.cell:
            self.robot_model = (*robot_for_view(self.cell), self.cell)

    def restore_preview(self, preview, index: int = 0) -> None:
        """Put back a saved robot check of the current plan (a restored session) and
        the target the robot was drawn at."""
        if self.plan is None:
            raise NdiError("a robot check needs the plan it checked", "restore the plan first")
        self._load_robot_model()
        self.preview = preview
        self.robot_index = int(np.clip(index, 0, max(len(preview) - 1, 0)))
        self._bump("robot")
        self.view_version += 1

    def robot_at(self, index: int) -> None:
        """Draw the robot at program target ``index`` (clipped to the program)."""
        if self.preview is not None and len(self.preview):
            self.robot_index = int(np.clip(index, 0, len(self.preview) - 1))
            self.view_version += 1

    def _step_export(self, out_dir: str | Path | None = None, name: str | None = None,
                     rapid: bool | None = None, picture: bool | None = None) -> str:
        """Write what ``ndi-studio plan`` writes (:func:`ndi_studio.job.export.export`),
        as one transaction on the folder: ``out`` holds the previous complete export or
        this one. A refused program keeps the previous export and leaves this one (the
        plan, the report with a suggested placement) in OUT.failed/; its reason is the
        step's error (see :meth:`run`)."""
        from ..transaction import failed_folder, output_folder

        if self.plan is None:
            raise NdiError("plan first (Plan step)")
        out = Path(out_dir) if out_dir else self.out_dir
        if out.exists() and not out.is_dir():
            raise NdiError(f"{out} exists and is not a folder", "give a folder for the results")
        self.out_dir = out
        job = self.job
        if name:
            job.options = dataclasses.replace(self.options, name=name)
        job.files, job.out_dir = {}, None        # a new folder: the export writes everything again
        extra = {"corner_overrides": {str(k): [list(p) for p in v] for k, v in sorted(self.corners.items()) if v}}
        self.export_files, self.post_error = {}, None
        stage = None
        self.control.set_cancellable(False)
        try:
            with output_folder(out, "gui export") as stage:
                self.pipeline.run_stage(job, "export", out_dir=stage, rapid=rapid, picture=picture,
                                        extra_provenance=extra if extra["corner_overrides"] else None)
        except NdiError as e:
            if job.post_error is None or stage is None:
                raise
            self.post_error = job.post_error
            if job.placement is not None:
                self.post_error += f"\nsuggested placement: {job.placement['instruction']}"
            fold = failed_folder(out)
            self.export_files = _final(job.files, stage, fold)
            log.debug("export refused: %s", e)
            return f"plan.json written to {fold} (the previous export in {out} is kept); RAPID refused"
        finally:
            if name:
                job.options = self.options
        self.export_files = _final(job.files, stage, out)
        self._bump("plan")
        if job.files.get("rapid"):
            return (f"plan.json and RAPID ({len(job.files['rapid'])} module(s), {job.post.n_targets} targets) "
                    f"written to {out}")
        if job.setups:
            return (f"plan.json and {len(job.setups)} setups, each with its RAPID (setups/NN/), written to {out}: "
                    "no single placement reaches the whole part")
        return f"plan.json written to {out}"

    # ------------------------------------------------------------------ judge
    def surface(self):
        """The coverage model's surface of what the scan measured (built once per mesh)."""
        return steps.surface(self.job)

    def _judge(self) -> None:
        self.pipeline.run_stage(self.job, "judge")

    # ------------------------------------------------------------------ geometry for the 3-D view
    def layers(self) -> list[Layer]:
        """The 3-D view's content for the current state (plain Open3D geometry)."""
        return session_layers(self, self.selected_segment)

    def key(self, what: str) -> str:
        """The layers' key of result kind ``what`` (changes when that result does)."""
        return self._key(what)

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(min, max) of what is shown, mm; None when nothing is loaded."""
        if self.part is not None:
            v = np.asarray(self.part.mesh.vertices)
        elif self.scan is not None:
            v = self.scan.points
        else:
            return None
        # (the robot is not framed: the view stays on the part, which is what is inspected)
        lo, hi = v.min(axis=0), v.max(axis=0)
        return lo, hi


def _final(files: dict[str, Any], stage: Path, folder: Path) -> dict[str, Any]:
    """The job's file paths, from the staging folder to where they ended up."""
    from ..transaction import final_path

    return {k: ([final_path(x, stage, folder) for x in v] if isinstance(v, list) else final_path(v, stage, folder))
            for k, v in files.items()}


def _refine_api() -> tuple[Callable, type]:
    """(refine_plan, RefineParams) of ndi_studio.refine.chain, or NdiError saying
    refinement is not available (module not there yet)."""
    try:
        from ..job.plan_modifiers import refine_api

        return refine_api()
    except ModuleNotFoundError as e:
        raise NdiError(f"{REFINE_UNAVAILABLE}: this build has no {e.name} module",
                       "export the plan as planned, or update NDI Studio") from None
    except ImportError as e:
        raise NdiError(f"{REFINE_UNAVAILABLE}: {e}", "export the plan as planned") from None


def refine_available() -> bool:
    """True when the refinement module can be imported."""
    try:
        _refine_api()
        return True
    except NdiError:
        return False


