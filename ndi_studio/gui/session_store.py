"""Save and open a technician's session: one folder with the inputs, the parameters,
the operator's decisions and the results.

Layout of a saved session (schema :data:`SCHEMA`)::

    <folder>/
      session.json              what follows, and the sha256 of every input copy
      inputs/<scan file>        a copy of the scan (its own name: the RAPID program
                                name comes from it)
      inputs/hand_eye.json      the hand-eye calibration the scan was brought into the
                                robot base frame with, when it was a file
      inputs/cell.toml          the cell file, when the session's cell came from one
      results/plan_planned.json the plan as planned (well-posed segments + fallback)
      results/plan.json         the plan to judge and export (the refined one when refined)
      results/figures.json      the coverage figures of results/plan.json
      results/refine_report.json  what the refinement did (when refined)
      results/robot_preview.json  the robot check of results/plan.json (when the Robot
                                step ran): every target's joints, confdata, verdict
                                and reason, and the target the robot was drawn at

``session.json`` holds the schema, the NDI Studio version, the scan's name and
sha256, the plan options as plain data (a hand-eye matrix as a list, a hand-eye file
as the relative name of its copy), the cell (its copied file, the built-in cell, or
its values), the arguments of each step's last successful run, which steps have
results, the operator's decisions and the refined flag. It holds no date and no
absolute input paths, so saving the same session twice gives byte-identical files.

:func:`save_session` writes the folder as one transaction
(:func:`ndi_studio.transaction.output_folder`): the folder holds the previous save or
the new one, never a mix, and a failed save leaves nothing behind.

:func:`open_session` checks the folder (NdiError saying what is wrong and what to
do), re-runs the deterministic steps (scan with the copied scan and hand-eye, mesh,
segment) through :meth:`Session.run` with the saved arguments, checks that the
segmentation came out as saved, then restores the decisions and the saved plans
instead of planning again, and judges the plan, so the figures come back as saved.

Units and frames: mm, mm²; every point (plans, corners, the ROI) in the robot base
frame, as in ``shared/coverage-model.md``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..atomic import write_text
from ..config import CellConfig, cell_to_dict, default_cell, load_cell, merge_cell
from ..errors import NdiError
from ..job import steps
from ..job.options import PlanOptions
from ..planio import dumps_plan, plan_from_dict, read_plan, write_plan
from ..transaction import failed_folder, output_folder
from ..types import Plan
from .decisions import Decisions
from .session import Session
from .session_layout import (AREA_RTOL, CELL_NAME, HAND_EYE_NAME, INPUTS, OPEN_HINT, RERUN_STEPS, RESULT_FILES,
                             RESULT_STEPS, RESULTS, SCHEMA, SCHEMA_PREFIX, SESSION_FILE, corrupt, inside)
from .steplog import StepResult

# ------------------------------------------------------------------------------ save
def save_session(session: Session, folder: str | Path) -> Path:
    """Write ``session`` to ``folder`` (module docstring) as one transaction; returns
    the folder. NdiError when a step is running, the folder cannot be used (a file,
    under a file, an export or other files, read-only, full) or a result does not
    validate; the previous save in ``folder`` is then kept and nothing else is left."""
    folder = Path(folder)
    _check_target(folder)
    with session.hold():
        texts = _result_texts(session)                 # validated before the disk is touched
        inputs = _Inputs()
        doc = _session_doc(session, inputs)
        try:
            with output_folder(folder, "gui save session") as stage:
                for src, rel in inputs.copies:
                    (stage / rel).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(src, stage / rel)
                for rel, content in texts.items():
                    if isinstance(content, Plan):
                        write_plan(content, stage / rel)
                    else:
                        write_text(stage / rel, content)
                doc["inputs"] = [{"file": rel, "role": role, "sha256": _sha256(stage / rel)}
                                 for (_, rel), role in zip(inputs.copies, inputs.roles)]
                write_text(stage / SESSION_FILE, _dumps(doc))
        except OSError as e:
            _rm_failed(folder)
            raise NdiError(f"cannot save the session to {folder}: {e.strerror or e}",
                           "free disk space or choose another folder; the previous save is kept") from None
        except BaseException:
            _rm_failed(folder)
            raise
    return folder


def _check_target(folder: Path) -> None:
    """A new or empty folder, or an earlier saved session (never an export folder or
    someone's documents: the save replaces the whole folder)."""
    if folder.exists() and not folder.is_dir():
        raise NdiError(f"cannot save the session to {folder}: it is a file, not a folder",
                       "choose a new folder (or an earlier saved session) to save to")
    if folder.is_dir() and any(folder.iterdir()) and not (folder / SESSION_FILE).is_file():
        raise NdiError(f"cannot save the session to {folder}: it holds files but no saved session, and saving "
                       "replaces the whole folder", "choose a new folder (or an earlier saved session) to save to")
    blocker = next((a for a in folder.absolute().parents if a.exists()), None)
    if blocker is not None and not blocker.is_dir():
        raise NdiError(f"cannot save the session to {folder}: {blocker} is a file, not a folder",
                       "choose a folder for the session")


def _rm_failed(folder: Path) -> None:
    """Remove what output_folder keeps of a failed run: a failed save leaves nothing."""
    shutil.rmtree(failed_folder(folder), ignore_errors=True)


class _Inputs:
    """The input files to copy: source path -> relative name, in the order added."""

    def __init__(self) -> None:
        self.copies: list[tuple[Path, str]] = []
        self.roles: list[str] = []
        self._by_source: dict[Path, str] = {}

    def add(self, src: str | Path, name: str, role: str) -> str:
        key = Path(src).resolve()
        if key in self._by_source:
            return self._by_source[key]
        taken = {rel for _, rel in self.copies}
        rel, stem, k = f"{INPUTS}/{name}", Path(name).stem, 2
        while rel in taken:
            rel, k = f"{INPUTS}/{stem}_{k}{Path(name).suffix}", k + 1
        self.copies.append((Path(src), rel))
        self.roles.append(role)
        self._by_source[key] = rel
        return rel

    def name_of(self, value: Any) -> str | None:
        """The relative name of ``value`` when it is the path of an input copied."""
        if not isinstance(value, (str, Path)) or not str(value):
            return None
        with contextlib.suppress(OSError, RuntimeError):
            return self._by_source.get(Path(value).resolve())
        return None


def _session_doc(session: Session, inputs: _Inputs) -> dict[str, Any]:
    """session.json (without the input list, added once the copies are written)."""
    scan = _scan_doc(session, inputs)
    cell = _cell_doc(session, inputs)
    options = _options_doc(session.options, inputs)
    done = {"scan": session.scan is not None, "mesh": session.part is not None,
            "segment": bool(session.segments), "plan": session.planned_plan is not None,
            "refine": bool(session.refined and session.plan is not None),
            "robot": session.preview is not None and session.plan is not None}
    files = {k: rel for k, rel in RESULT_FILES.items() if _has_result(session, k)}
    return {"schema": SCHEMA, "ndi_studio": __version__, "units": "mm", "frame": "robot_base",
            "scan": scan, "cell": cell, "options": options,
            "step_args": {step: _plain(kw, inputs) for step, kw in session.step_args.items()},
            "results": done, "refined": bool(session.refined), "files": files,
            "segments": [_segment_row(s) for s in session.segments],
            "decisions": session.decisions.to_dict(), "out_dir": str(session.out_dir)}


def _scan_doc(session: Session, inputs: _Inputs) -> dict[str, Any] | None:
    """The scan's copy, name and how it was imported: units (None: guessed) and the
    hand-eye T_base_camera (mm) it was brought into the robot base frame with."""
    scan = session.scan
    if scan is None or session.scan_path is None:
        return None
    src = Path(session.scan_path)
    if not src.is_file():
        raise NdiError(f"the scan {src} is no longer there: it cannot be saved with the session",
                       "put the scan file back, or open it anew")
    rel = inputs.add(src, src.name, "scan")
    fs = str(scan.frame_source)
    if fs != "given" and not fs.startswith("identity") and Path(fs).is_file():
        frame: dict[str, Any] = {"file": inputs.add(fs, f"{HAND_EYE_NAME}.json", "hand_eye")}
    else:
        frame = {"matrix": _plain(np.asarray(scan.T_base_camera, dtype=float), inputs)}
    return {"file": rel, "name": src.name, "units": None if scan.units_assumed else scan.units_read,
            "frame": frame}


def _cell_doc(session: Session, inputs: _Inputs) -> dict[str, Any]:
    """The cell: a copy of its file when the session's cell still is what the file
    says, else its values (a cell given in memory, or a file edited since)."""
    values = cell_to_dict(session.base_cell)
    path = session.cell_path
    if path is not None and Path(path).is_file():
        with contextlib.suppress(NdiError):
            if load_cell(path) == session.base_cell:
                return {"source": "file", "file": inputs.add(path, CELL_NAME, "cell"), "values": values}
    if session.base_cell == default_cell():
        return {"source": "builtin", "values": values}
    return {"source": "values", "values": values}


def _options_doc(options: PlanOptions, inputs: _Inputs) -> dict[str, Any]:
    """The plan options as plain data; hand_eye as None, {"matrix": 4 x 4 mm},
    {"file": the relative name of its copy} or {"path": a file no longer there}."""
    doc = {}
    for f in dataclasses.fields(PlanOptions):
        v = getattr(options, f.name)
        if f.name == "hand_eye" and v is not None:
            if isinstance(v, (str, Path)):
                rel = inputs.name_of(v)
                if rel is None and Path(v).is_file():
                    rel = inputs.add(v, f"{HAND_EYE_NAME}.json", "hand_eye")
                v = {"file": rel} if rel else {"path": str(v)}
            else:
                v = {"matrix": _plain(np.asarray(v, dtype=float), inputs)}
        doc[f.name] = _plain(v, inputs)
    return doc


def _segment_row(seg) -> dict[str, Any]:
    return {"id": int(seg.id), "ok": bool(seg.ok), "fallback": bool(seg.fallback),
            "area_mm2": round(float(seg.area), 1)}


def _has_result(session: Session, kind: str) -> bool:
    return {"plan_planned": session.planned_plan, "plan": session.plan, "figures": session.figures,
            "refine_report": session.refine_report if session.refined else None,
            "robot_preview": session.preview if session.plan is not None else None}[kind] is not None


def _result_texts(session: Session) -> dict[str, str | Plan]:
    """What to write under results/: a plan (for write_plan) or a text. A plan is
    written as it reads back (:func:`_stable_plan`), so the opened session's plan writes
    the same bytes."""
    out: dict[str, str | Plan] = {}
    if session.planned_plan is not None:
        out[RESULT_FILES["plan_planned"]] = _stable_plan(session.planned_plan)
    if session.plan is not None:
        out[RESULT_FILES["plan"]] = _stable_plan(session.plan)
    if session.figures is not None:
        out[RESULT_FILES["figures"]] = _dumps(_plain(session.figures))
    if _has_result(session, "refine_report"):
        out[RESULT_FILES["refine_report"]] = _dumps(_plain(session.refine_report))
    if _has_result(session, "robot_preview"):
        out[RESULT_FILES["robot_preview"]] = _dumps({"robot_index": int(session.robot_index),
                                                     "preview": session.preview.to_dict()})
    return out


def _stable_plan(plan: Plan) -> Plan:
    """The plan as plan.json reads back (validated, rounded once: write → read → write
    gives the same bytes, so a reopened session saves what was saved)."""
    return plan_from_dict(json.loads(dumps_plan(plan)))


def _plain(v: Any, inputs: _Inputs | None = None) -> Any:
    """JSON-plain data: paths as text (a copied input as its relative name), arrays
    and tuples as lists, numpy scalars as numbers, a non-finite number as None."""
    if isinstance(v, dict):
        return {str(k): _plain(x, inputs) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_plain(x, inputs) for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, (str, Path)):
        rel = inputs.name_of(v) if inputs is not None else None
        return rel if rel is not None else str(v)
    return v if v is None else repr(v)


def _dumps(doc: Any) -> str:
    return json.dumps(doc, indent=1, ensure_ascii=False, allow_nan=False) + "\n"


def _sha256(path: Path) -> str:
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


# ------------------------------------------------------------------------------ open
def read_session_file(folder: str | Path) -> dict[str, Any]:
    """The checked ``session.json`` of a saved session (schema, inputs present with
    their saved sha256); NdiError saying what is wrong and what to do."""
    folder = Path(folder)
    if not folder.exists():
        raise NdiError(f"there is no saved session at {folder}", "choose the folder a session was saved to")
    if not folder.is_dir():
        raise NdiError(f"{folder} is a file, not a saved session folder", "choose the folder the session was saved to")
    path = folder / SESSION_FILE
    if not path.is_file():
        raise NdiError(f"{folder} holds no {SESSION_FILE}: it is not a saved session",
                       "choose the folder the session was saved to")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise NdiError(f"{path} is corrupt and cannot be read ({type(e).__name__}: {e})",
                       "the save was damaged: open an earlier copy, or open the scan anew") from None
    if not isinstance(doc, dict):
        raise corrupt(folder, "not a JSON object")
    schema = doc.get("schema")
    if schema != SCHEMA:
        newer = isinstance(schema, str) and schema.startswith(SCHEMA_PREFIX)
        raise NdiError(f"{path}: unknown session schema {schema!r} (this NDI Studio {__version__} reads {SCHEMA!r})",
                       f"open it with the NDI Studio that saved it ({doc.get('ndi_studio', '?')})" if newer
                       else "choose a folder saved by NDI Studio's Save session")
    for key, typ in (("options", dict), ("cell", dict), ("step_args", dict), ("results", dict), ("files", dict),
                     ("inputs", list), ("segments", list), ("decisions", dict)):
        if not isinstance(doc.get(key), typ):
            raise corrupt(folder, f"{key!r} is missing or not a {typ.__name__}")
    _check_inputs(folder, doc)
    return doc


def _check_inputs(folder: Path, doc: dict[str, Any]) -> None:
    for item in doc["inputs"]:
        if not isinstance(item, dict):
            raise corrupt(folder, "an input entry is not an object")
        role = str(item.get("role", "input"))
        path = inside(folder, item.get("file"), f"the {role} file")
        if not path.is_file():
            raise NdiError(f"the saved session's {role} file {path} is missing",
                           f"copy the whole session folder, with its {INPUTS}/ folder, or open the scan anew")
        if _sha256(path) != item.get("sha256"):
            raise NdiError(f"the {role} file {path} was changed since the session was saved (its sha256 differs "
                           "from the saved one): the saved results are not of this file",
                           "put the saved file back, or open the scan anew and plan again")


def open_session(folder: str | Path, out_dir: str | Path | None = None) -> Session:
    """A new :class:`Session` with the state saved in ``folder``: scan, mesh and segment
    re-run with the saved arguments, the decisions and the saved plans (mm, robot base
    frame) restored, the plan judged. ``out_dir``: where export writes (None: the
    saved one). NdiError for a missing or damaged folder, an unknown schema, a changed
    or missing input, a step that fails or a result that no longer fits (naming it)."""
    folder = Path(folder)
    doc = read_session_file(folder)
    cell, cell_path = _restore_cell(folder, doc["cell"])
    options = _restore_options(folder, doc["options"])
    try:
        session = Session(cell, cell_path=cell_path, options=options,
                          out_dir=out_dir if out_dir is not None else doc.get("out_dir") or "out/gui")
    except NdiError as e:
        raise NdiError(f"{folder}: the saved options do not fit the saved cell: {e.message}", e.hint) from None
    done = {s: bool(doc["results"].get(s)) for s in RESULT_STEPS}
    if done["scan"]:
        _rerun(session, folder, doc, done)
    session.options = options                      # as saved (the scan step set its own)
    _check_segments(session, folder, doc)
    _restore_decisions(session, folder, doc)
    if done["plan"]:
        _restore_plans(session, folder, doc, done["refine"])
        if done["robot"]:
            _restore_robot(session, folder, doc)
    session.note("session", "info", f"session opened from {folder}")
    return session


def _restore_cell(folder: Path, doc: dict[str, Any]) -> tuple[CellConfig, Path | None]:
    source = doc.get("source")
    if source == "file":
        path = inside(folder, doc.get("file"), "the cell file")
        return load_cell(path), path
    if source == "builtin":
        return default_cell(), None
    if source == "values" and isinstance(doc.get("values"), dict):
        return merge_cell(CellConfig(), doc["values"], f"{folder / SESSION_FILE} cell"), None
    raise corrupt(folder, f"the cell is {source!r}, not a file, the built-in cell or values")


def _restore_options(folder: Path, doc: dict[str, Any]) -> PlanOptions:
    names = {f.name for f in dataclasses.fields(PlanOptions)}
    unknown = sorted(set(doc) - names)
    if unknown:
        raise NdiError(f"{folder / SESSION_FILE}: unknown plan option(s) {unknown}",
                       "open it with the NDI Studio that saved it")
    vals = dict(doc)
    vals["hand_eye"] = _restore_hand_eye(folder, vals.get("hand_eye"))
    try:
        for key in ("roi", "part_at"):
            if vals.get(key) is not None:
                vals[key] = tuple(float(x) for x in vals[key])
        return PlanOptions(**vals)
    except (TypeError, ValueError) as e:
        raise corrupt(folder, f"the plan options cannot be read: {e}") from None


def _restore_hand_eye(folder: Path, v: Any) -> Any:
    """None, a 4 x 4 T_base_camera (mm) or the path of a hand-eye file."""
    if v is None:
        return None
    with contextlib.suppress(TypeError, ValueError, AttributeError):
        if "matrix" in v:
            return np.asarray(v["matrix"], dtype=float)
        if v.get("file"):
            return str(inside(folder, v["file"], "the hand-eye file"))
        if v.get("path"):
            return str(v["path"])
    raise corrupt(folder, f"hand_eye {v!r}")


def _rerun(session: Session, folder: Path, doc: dict[str, Any], done: dict[str, bool]) -> None:
    """Scan (the copied scan, imported with the saved units and hand-eye), mesh and
    segment through :meth:`Session.run` with the saved arguments."""
    scan = doc.get("scan")
    if not isinstance(scan, dict):
        raise corrupt(folder, "the scan step has results but no scan entry")
    session.options = dataclasses.replace(session.options, units=scan.get("units"),
                                          hand_eye=_restore_hand_eye(folder, scan.get("frame")))
    for step in RERUN_STEPS:
        if not done[step]:
            break
        kwargs = doc["step_args"].get(step) or {}
        if not isinstance(kwargs, dict):
            raise corrupt(folder, f"the {step} step's arguments are not an object")
        if step == "scan":
            kwargs = _scan_kwargs(folder, scan, kwargs)
        try:
            res = session.run(step, **kwargs)
        except TypeError as e:   # an argument the step does not take
            raise NdiError(f"{folder}: reopening the session failed at the {step} step: {e}",
                           f"the session was saved by another NDI Studio ({doc.get('ndi_studio', '?')}); "
                           f"{OPEN_HINT}") from None
        if not res.ok:
            raise NdiError(f"{folder}: reopening the session failed at the {step} step: {res.error}",
                           f"the saved inputs no longer give the saved {step} result with NDI Studio "
                           f"{__version__} (saved with {doc.get('ndi_studio', '?')}); {OPEN_HINT}")


def _scan_kwargs(folder: Path, scan: dict[str, Any], saved: dict[str, Any]) -> dict[str, Any]:
    """The scan step's saved arguments, pointed at the copies; an argument that named
    a default (a hand-eye of "" looks in the working folder) is left to the options,
    set to what the scan was imported with."""
    kwargs: dict[str, Any] = {"path": inside(folder, scan.get("file"), "the scan file")}
    if saved.get("units") is not None:
        kwargs["units"] = saved["units"]
    he = saved.get("hand_eye")
    if isinstance(he, list):
        kwargs["hand_eye"] = he
    elif isinstance(he, str) and he.startswith(f"{INPUTS}/"):
        kwargs["hand_eye"] = str(inside(folder, he, "the hand-eye file"))
    return kwargs


def _check_segments(session: Session, folder: Path, doc: dict[str, Any]) -> None:
    """The re-made segmentation is the saved one: same ids, same ok / fallback, areas
    within :data:`AREA_RTOL`."""
    saved = doc["segments"]
    now = [_segment_row(s) for s in session.segments]
    same = len(saved) == len(now) and all(_same_segment(a, b) for a, b in zip(saved, now))
    if not same:
        raise NdiError(f"{folder}: reopening the session failed at the segment step: the segmentation came out "
                       f"as {len(now)} segment(s) ({_rows(now)}), the saved one has {len(saved)} ({_rows(saved)})",
                       f"the scan, the options or NDI Studio (saved with {doc.get('ndi_studio', '?')}, this is "
                       f"{__version__}) changed; {OPEN_HINT}")


def _same_segment(saved: Any, now: dict[str, Any]) -> bool:
    if not isinstance(saved, dict) or any(saved.get(k) != now[k] for k in ("id", "ok", "fallback")):
        return False
    area = saved.get("area_mm2")
    return (isinstance(area, (int, float)) and not isinstance(area, bool)
            and abs(area - now["area_mm2"]) <= AREA_RTOL * max(now["area_mm2"], 1.0))


def _rows(rows: list) -> str:
    return ", ".join(f"{r.get('id')}: {r.get('area_mm2')} mm²" for r in rows if isinstance(r, dict))


def _restore_decisions(session: Session, folder: Path, doc: dict[str, Any]) -> None:
    decisions = Decisions.from_dict(doc["decisions"])
    ids = {int(s.id) for s in session.segments}
    stray = sorted((set(decisions.corners) | set(decisions.directions)) - ids)
    if stray:
        raise NdiError(f"{folder}: the saved operator decisions name segment(s) {stray}, which the re-made "
                       f"segmentation does not have (segments {sorted(ids)})", OPEN_HINT)
    session.decisions = decisions
    session.mark_changed("corners")


def _restore_plans(session: Session, folder: Path, doc: dict[str, Any], refined: bool) -> None:
    """The saved plans in place of planning (as Session's plan and refine steps leave
    the job), then the judge."""
    job, files = session.job, doc["files"]
    ok_ids = {int(s.id) for s in session.segments if s.ok}
    fb_ids = {int(s.id) for s in session.segments if not s.ok and s.fallback}
    planned = _read_saved_plan(session, folder, files.get("plan_planned"), ok_ids | fb_ids, "plan")
    main = [s for s in planned.segments if int(s.id) not in fb_ids]
    fb = [s for s in planned.segments if int(s.id) in fb_ids]
    job.planned = Plan(planned.probe, main, planned.extras) if main else None
    job.planned_fewer, job.fewer_widest = None, {}       # a saved plan: its pass counts stand
    job.fallback = Plan(planned.probe, fb, {} if main else planned.extras) if fb else None
    job.plan = session.planned_plan
    job.refine_report = job.fit_report = job.verifier = job.fit = job.collider = None
    session.refined = False
    if refined:
        job.plan = _read_saved_plan(session, folder, files.get("plan"), ok_ids | fb_ids, "refine")
        job.refine_report = _read_json(folder, files.get("refine_report"), "the refine report")
        session.refined = True
    job.coverage = job.figures = None
    session.export_files, session.post_error = {}, None
    steps.judge(job)
    session.mark_changed("plan")
    for step in ("plan", "refine") if refined else ("plan",):
        if isinstance(doc["step_args"].get(step), dict):
            session.step_args[step] = dict(doc["step_args"][step])
        summary = f"restored from {folder / RESULT_FILES['plan' if step == 'refine' else 'plan_planned']}"
        session.results.append(StepResult(step, True, summary))
        session.note(step, "info", summary)
    _compare_figures(session, folder, files.get("figures"))


def _restore_robot(session: Session, folder: Path, doc: dict[str, Any]) -> None:
    """The saved robot check of the restored plan, and the target the robot was drawn
    at; refused when it does not belong to that plan (its targets are not the plan's)."""
    from .robot_view import ProgramPreview

    saved = _read_json(folder, doc["files"].get("robot_preview"), "the robot check")
    try:
        pv = ProgramPreview.from_dict(saved["preview"])
        index = int(saved.get("robot_index", 0))
    except (KeyError, TypeError, ValueError) as e:
        raise corrupt(folder, f"the robot check cannot be read: {e}") from None
    passes = [p for seg in session.plan.segments for p in seg.passes]
    # every pass's rows: its approach (-1), its points 0 … n-1 and its retract (n)
    rows = np.concatenate([np.arange(-1, len(p) + 1) for p in passes]) if passes else np.zeros(0, int)
    if len(pv) != len(rows) or not np.array_equal(pv.index, rows):
        raise NdiError(f"{folder}: the saved robot check has {len(pv)} targets that are not those of the restored "
                       f"plan ({len(rows)})", "check the plan on the robot again (Robot step)")
    session.restore_preview(pv, index)
    session.step_args.setdefault("robot", {})
    session.results.append(StepResult("robot", True, f"restored from {folder / RESULT_FILES['robot_preview']}"))
    session.note("robot", "info", f"robot check restored from {folder / RESULT_FILES['robot_preview']}")


def _read_json(folder: Path, rel: Any, what: str) -> Any:
    if not rel:
        return None
    path = inside(folder, rel, what)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as e:
        raise NdiError(f"{what} {path} cannot be read ({e})",
                       f"copy the whole session folder, or {OPEN_HINT}") from None


def _read_saved_plan(session: Session, folder: Path, rel: Any, ids: set[int], step: str) -> Plan:
    path = inside(folder, rel, f"the {step} step's plan")
    if not path.is_file():
        raise NdiError(f"the saved session's plan {path} is missing",
                       f"copy the whole session folder, with its {RESULTS}/ folder, or {OPEN_HINT}")
    plan = read_plan(path)
    stray = sorted({int(s.id) for s in plan.segments} - ids)
    if stray:
        raise NdiError(f"{folder}: reopening the session failed at the {step} step: the saved plan {path.name} has "
                       f"segment(s) {stray}, which the re-made segmentation cannot plan (plannable: {sorted(ids)})",
                       OPEN_HINT)
    p, q = plan.probe, session.probe
    if any(not math.isclose(getattr(p, k), getattr(q, k), rel_tol=1e-9) for k in ("scan_width", "breadth",
                                                                                  "standoff")):
        raise NdiError(f"{folder}: the saved plan {path.name} was made for the probe {p.to_dict()} mm, the session's "
                       f"cell and options give {q.to_dict()} mm", OPEN_HINT)
    return plan


def _compare_figures(session: Session, folder: Path, rel: Any) -> None:
    """A warning in the log when the judged figures are not the saved ones."""
    with contextlib.suppress(NdiError):
        saved, now = _read_json(folder, rel, "the figures file"), session.figures or {}
        if isinstance(saved, dict) and saved != now:
            diff = sorted(k for k in set(saved) | set(now) if saved.get(k) != now.get(k))
            session.note("session", "warning", f"the reopened plan's figures differ from the saved ones in {diff}")
