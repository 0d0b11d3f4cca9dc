"""The export step: what a job writes into its output folder.

:func:`write_part` writes the part (``mesh.ply``, ``segments/``) as soon as it is
segmented, so a job that cannot plan still leaves what it found; :func:`export`
writes ``plan.json`` (the contract of shared/coverage-model.md plus ``metrics``,
``provenance`` and ``refinement``), ``scanmap.png``, the RAPID program with
``trajectory.csv`` and ``post_report.json`` (or, when it is refused, a suggested
placement or setups) and ``report.json``. The folder is the staging folder of the
caller's transaction (:mod:`ndi_studio.transaction`). Same job, same bytes.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..atomic import write_text
from ..errors import NdiError
from ..meshio import write_triangle_mesh
from ..planio import write_plan
from ..postproc.obstacles import ENV_FILE, write_environment
from ..segment.files import write_segments
from .report_html import write_report_html
from .plan_modifiers import cell_obstacles
from .steps import Job, given_up_entries, measure_reachability, program_name, surface

log = logging.getLogger(__name__)


def write_part(job: Job, out: str | Path) -> Job:
    """``mesh.ply`` and ``segments/`` (segment_NN.ply, segments.json) into ``out``."""
    if job.part is None:
        raise NdiError("mesh the scan first (Mesh step)")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise NdiError(f"--out {out} exists and is not a folder", "give a folder for the results")
    out.mkdir(parents=True, exist_ok=True)
    job.out_dir = out
    job.files["mesh"] = str(write_triangle_mesh(job.part.mesh, out / "mesh.ply"))
    if job.segment_report is not None:
        job.files["segments"] = str(write_segments(out / "segments", job.segments, job.segment_report,
                                                   Path(str(job.source)).name, job.segment_params))
    return job


def provenance(job: Job, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """plan.json ``provenance``: tool, input, method, options (without the hand-eye
    and the name), probe; ``extra`` (the window's picked corners) after them."""
    o = job.options
    doc = {
        "tool": f"ndi-studio {__version__}",
        "input": Path(str(job.source)).name,
        "method": o.method,
        "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(o).items()
                    if k not in ("hand_eye", "name")},
        "probe": job.probe.to_dict(),
    }
    doc.update(extra or {})
    return doc


def export(job: Job, out: str | Path, *, rapid: bool | None = None, picture: bool | None = None,
           extra_provenance: dict[str, Any] | None = None) -> Job:
    """Write the plan, its picture, the verified RAPID program and the report into
    ``out`` (after :func:`write_part`), for a judged plan (the pipeline's export stage,
    :mod:`.pipeline`, fits and judges one that was not). Raises NdiError after writing plan.json and
    report.json when no RAPID can be written (a remnant, unsafe targets): the report
    then holds the suggested placement or setups."""
    if job.plan is None:
        raise NdiError("plan first (Plan step)")
    out = Path(out)
    if job.out_dir != out or "mesh" not in job.files:
        write_part(job, out)
    o = job.options
    rapid = o.rapid if rapid is None else bool(rapid)
    picture = o.picture if picture is None else bool(picture)
    if job.figures is None:
        raise NdiError("judge the plan first (the pipeline's judge stage)")
    given_up_areas(job)
    plan = job.plan
    plan.extras["metrics"] = {"judged_on": "scanned mesh", **job.figures}
    plan.extras["provenance"] = provenance(job, extra_provenance)
    if job.refine_report is not None:
        plan.extras["refinement"] = job.refine_report
    job.files["plan"] = str(write_plan(plan, out / "plan.json"))
    if o.truth:
        judge_truth(job)
    measure_reachability(job)
    early = _plan_pictures_of(job, out, picture)
    pictures = _Pictures(job, out, exclude=early.keys if early else ()) if picture else None  # during the post
    pictures = _Both(early, pictures) if early is not None else pictures
    try:
        clean = job.part.clean
        if rapid and clean.remnant and not o.accept_remnant:
            job.post_error = ("cleaning kept what looks like a remnant of the part, or the scan holds a second "
                              "part: " + "; ".join(clean.remnant_reasons))
            _join(pictures, job)
            write_report(job)
            raise NdiError(f"the plan was written ({out / 'plan.json'}) but no RAPID: {job.post_error}",
                           "check the scan and the ROI (--roi, the cell's [roi] box); if the kept part is right, "
                           "pass --accept-remnant")
        if rapid:
            _post(job, out)
        _join(pictures, job)
    except KeyboardInterrupt:
        raise                      # the pictures' thread ends with the process (its render child with its input)
    except BaseException:
        if pictures is not None:
            pictures.wait()
        raise
    write_report(job)
    if job.post_error and not setups_complete(job):
        hint = ""
        if job.placement is not None:
            hint = f"suggested placement: {job.placement['instruction']} (report.json: suggested_placement)"
        elif job.setups:
            hint = (f"no single placement reaches the whole part: {len(job.setups)} setups proposed in report.json "
                    f"(setups), " + "; ".join(f"setup {k + 1}: {s['instruction']}" for k, s in enumerate(job.setups)))
        raise NdiError(f"the plan was written ({out / 'plan.json'}) but no RAPID: {job.post_error}", hint or None)
    return job


def given_up_areas(job: Job) -> Job:
    """The stretches the robot fit cut (:class:`~ndi_studio.postproc.robot_fit.FitReport`)
    as ``uncovered`` entries of their segments: the area each would have inspected that
    no kept pass does (mm², on the scanned mesh), with its reason (``blocked by
    fixture_N``, ``unreachable where the part lies``, ...) and what stopped it. Run once
    per fit, after the plan is judged."""
    from ..coverage.judge import pass_inspected
    from ..refine.refill import stopped_by

    fr = job.fit
    if fr is None or not fr.trimmed or job.coverage is None or fr.areas_done:
        return job
    sm = surface(job)
    taken = job.coverage.tri_inspected.copy()
    segs = {int(s.id): s for s in job.plan.segments}
    lost_of = []
    for sid, k, piece in fr.removed:
        lost = pass_inspected(sm, piece, job.plan.probe) & ~taken
        taken |= lost
        lost_of.append(lost)
    edge = sm.boundary_distance_within(10.0 * job.plan.probe.scan_width, which=taken & ~job.coverage.tri_inspected)
    for (sid, k, piece), lost in zip(fr.removed, lost_of):
        e = fr.trimmed[k]
        area = float(sm.areas[lost].sum())
        e["area_mm2"] = round(area, 1)
        seg = segs.get(sid)
        if seg is None or area <= 0.0:
            continue
        pts = sm.vertices[sm.triangles[lost]].reshape(-1, 3)
        w = sm.areas[lost]
        d_edge = edge[lost]
        entry = {
            "area_mm2": round(area, 3),
            "centroid": [round(float(x), 3) for x in (sm.centroids[lost] * w[:, None]).sum(axis=0) / w.sum()],
            "bbox": [[round(float(x), 3) for x in pts.min(axis=0)], [round(float(x), 3) for x in pts.max(axis=0)]],
            "distance_to_edge_mm": round(float(d_edge.min()), 3) if np.isfinite(d_edge).any() else None,
            "reason": e["reason"],
            "detail": f"pass {e['pass']} cut over {e['points']} point(s), {e['scan_mm']:.0f} mm of scan: "
                      + stopped_by(e),
        }
        if e.get("obstacle"):
            entry["obstacle"] = e["obstacle"]
            entry["clearance_mm"] = e["clearance_mm"]
        diag = dict(seg.diagnostics)
        diag["uncovered"] = list(diag.get("uncovered", [])) + [entry]
        seg.diagnostics = diag
    fr.areas_done = True
    by_reason: dict[str, float] = {}
    for seg in job.plan.segments:
        for u in seg.diagnostics.get("uncovered", []):
            if u["reason"].startswith(("blocked by", "unreachable")):
                by_reason[u["reason"]] = by_reason.get(u["reason"], 0.0) + float(u["area_mm2"])
    total = sum(by_reason.values())
    job.fit_report = fr.to_dict()
    if total <= 0.0:
        return job
    job.note(f"the program leaves out {total:.0f} mm² ({100 * total / max(sm.total_area, 1e-9):.1f} % of the part) "
             "that the robot cannot inspect safely where the part lies: "
             + "; ".join(f"{a:.0f} mm² {r}" for r, a in sorted(by_reason.items(), key=lambda kv: -kv[1]))
             + " (report.json: uncovered; the figures are the program's)", loud=True)
    return job


def judge_truth(job: Job) -> Job:
    """Judge the plan on the true surface ``options.truth`` as well (the figures the
    scanned mesh can only estimate: its edges lie a fraction of a point spacing inside)."""
    from ..coverage import SurfaceModel, judge as judge_plan
    from ..meshio import read_triangle_mesh

    t = time.perf_counter()
    if job.truth_model is None:
        job.truth_model = SurfaceModel.from_mesh(read_triangle_mesh(job.options.truth))
    job.truth_coverage = judge_plan(job.truth_model, job.plan, job.cell.speeds)
    job.seconds["judge_truth_s"] = time.perf_counter() - t
    return job


class _Pictures:
    """:func:`draw_pictures` (of the pictures not in ``exclude``) in a thread: the
    pictures' scenes are built, rendered by the render child and written while the main
    thread judges or post-processes (the render child, Open3D's ray casting and numpy
    work outside the interpreter lock). Only reads the job; its files are added by
    :func:`_join` in the order a serial run writes them (the pictures before the program)."""

    def __init__(self, job: Job, out: Path, keys: tuple[str, ...] | None = None, exclude: tuple[str, ...] = ()):
        self.files_before = list(job.files)
        self.plan, self.out = job.plan, Path(out)
        self.keys = tuple(k for k in (keys or PICTURES) if k not in exclude)
        self.result: dict[str, Any] = {}
        if keys is None:
            job.seconds["picture_s"] = 0.0             # its place in report.json: seconds
        self.thread = threading.Thread(target=self._run, args=(job, out), name="pictures", daemon=True)
        self.thread.start()

    def _run(self, job: Job, out: Path) -> None:
        t = time.perf_counter()
        try:
            self.result["files"] = draw_pictures(job, out, record=False, keys=self.keys)
        except BaseException as e:  # re-raised in the main thread by _join
            self.result["error"] = e
        self.result["seconds"] = time.perf_counter() - t

    def wait(self) -> None:
        self.thread.join()


class _Both:
    """The plan's pictures started before the judge and the rest: joined as one."""

    def __init__(self, early: _Pictures, late: _Pictures | None):
        self.parts = [early] + ([late] if late is not None else [])
        self.files_before = (late or early).files_before

    def wait(self) -> None:
        for p in self.parts:
            p.wait()


def _join(pictures: _Pictures | _Both | None, job: Job) -> None:
    """Wait for the pictures; their files go into ``job.files`` before what was added
    meanwhile, in :data:`PICTURES` order (as a serial run orders them); their error,
    if any, is raised here."""
    if pictures is None:
        return
    pictures.wait()
    parts = pictures.parts if isinstance(pictures, _Both) else [pictures]
    files: dict[str, str] = {}
    for p in parts:
        if "error" in p.result:
            raise p.result["error"]
        files.update(p.result["files"])
    job.seconds["picture_s"] = sum(p.result["seconds"] for p in parts)
    later = {k: job.files.pop(k) for k in list(job.files) if k not in pictures.files_before}
    job.files.update({k: files[k] for k in PICTURES if k in files})
    job.files.update(later)


#: the pictures' files keys, in the order they are listed (report.json: files)
PICTURES = ("scanmap", "segments_png", "passes_png", "reachability_png", "given_up_png", "scanmap_truth")
#: the pictures drawn from the plan alone (no coverage): started once the plan is final,
#: while the job judges it (:func:`start_plan_pictures`)
PLAN_PICTURES = ("segments_png", "passes_png")


def start_plan_pictures(job: Job, out: Path) -> Job:
    """Start drawing :data:`PLAN_PICTURES` of the job's final plan into ``out`` in a
    thread (the job's render child renders them while the job judges); the export
    draws the rest and joins them. Nothing with pictures off."""
    if not job.options.picture or job.plan is None:
        return job
    surface(job)                        # built here, not raced for by the judge
    job.plan_pictures = _Pictures(job, Path(out), keys=PLAN_PICTURES)
    return job


def _plan_pictures_of(job: Job, out: Path, picture: bool) -> _Pictures | None:
    """The plan's pictures started earlier for this plan and folder (still being drawn:
    :func:`_join` waits for them, the render child's lock orders its batches), else None
    (any other is waited for and dropped: the export draws them all)."""
    early, job.plan_pictures = job.plan_pictures, None
    if early is None:
        return None
    if picture and early.plan is job.plan and early.out == Path(out):
        return early
    early.wait()
    return None


def wait_for_pictures(job: Job) -> None:
    """Wait for pictures still being drawn (a job that stops before its export)."""
    if job.plan_pictures is not None:
        job.plan_pictures.wait()


def draw_pictures(job: Job, out: Path, record: bool = True, keys: tuple[str, ...] | None = None) -> dict[str, str]:
    """The scan map (``scanmap.png``), the segments (``segments.png``), the passes in run
    order (``passes.png``), where the part is partly out of reach the reachability, where
    the program leaves areas out what and why and, with a true surface, its scan map
    (``scanmap_truth.png``): one offscreen render for all (``keys``: only those of
    :data:`PICTURES`). Returns {files key: path}; ``record`` also puts them in ``job.files``."""
    from ..report_pictures import pass_order_picture, segment_picture
    from ..scanmap_render import render_pictures, scan_map_picture

    want = set(PICTURES if keys is None else keys)
    name, plan, sm = Path(str(job.source)).name, job.plan, surface(job)
    pics = {}
    if "scanmap" in want:
        pics["scanmap"] = scan_map_picture(sm, job.coverage, plan, out / "scanmap.png",
                                           title=f"{name}: {job.options.method}, judged on the scanned mesh")
    if job.segments and "segments_png" in want:
        pics["segments_png"] = segment_picture([s.mesh for s in job.segments], [s.id for s in job.segments],
                                               [s.ok for s in job.segments], plan, sm, out / "segments.png",
                                               title=f"{name}: {len(job.segments)} segment{'s' if len(job.segments) != 1 else ''}")
    if "passes_png" in want:
        pics["passes_png"] = pass_order_picture(plan, sm, out / "passes.png",
                                                title=f"{name}: {len(plan.passes())} passes, numbered in run order")
    if "reachability_png" in want and job.reachability is not None and job.reachability.share < 1.0:
        from ..report_pictures import reachability_picture

        pics["reachability_png"] = reachability_picture(
            sm, job.reachability.triangle_ok(sm.vertices, sm.triangles), plan, out / "reachability.png",
            title=f"{name}: {100 * job.reachability.share:.1f} % reachable where the part lies")
    kind = given_up_kind(job, sm) if "given_up_png" in want else None
    if kind is not None:
        from ..report_pictures import given_up_picture

        pics["given_up_png"] = given_up_picture(sm, kind, plan, out / "given_up.png",
                                                title=f"{name}: what the program leaves out, and why")
    if job.truth_coverage is not None and "scanmap_truth" in want:
        pics["scanmap_truth"] = scan_map_picture(job.truth_model, job.truth_coverage, plan, out / "scanmap_truth.png",
                                                 title=f"{name}: judged on the true surface")
    if pics:
        render_pictures(list(pics.values()), child=job.render_child)
    files = {"scanmap": "scanmap.png", "segments_png": "segments.png", "passes_png": "passes.png",
             "scanmap_truth": "scanmap_truth.png", "reachability_png": "reachability.png",
             "given_up_png": "given_up.png"}
    written = {key: str(out / files[key]) for key in pics}
    if record:
        job.files.update(written)
    return written


#: the share of the part's area out of reach in place from which the job proposes a move (or
#: setups) for the rest: below it, the program and its list of what it leaves out are the answer
MOVE_FOR_SHARE = 0.005


def given_up_kind(job: Job, sm) -> np.ndarray | None:
    """(T,) per triangle of the scanned surface: 1 not inspected inside a blocked
    entry's box, 2 inside an unreachable one's, else 0; None when nothing was given up."""
    entries = given_up_entries(job)
    if not entries or job.coverage is None:
        return None
    kind = np.zeros(sm.n_triangles, dtype=int)
    red = ~job.coverage.tri_inspected
    for u in entries:
        lo, hi = np.asarray(u["bbox"][0]) - 0.5, np.asarray(u["bbox"][1]) + 0.5
        inside = red & np.all((sm.centroids >= lo) & (sm.centroids <= hi), axis=1)
        kind[inside] = np.maximum(kind[inside], 2 if u["reason"].startswith("unreachable") else 1)
    return kind


def _post(job: Job, out: Path) -> None:
    from ..postproc.post import post_process
    from .placement import place

    t = time.perf_counter()
    job.post_error, job.placement, job.setups, job.unplaced_passes, job.setups_union = None, None, [], [], None
    job.setup_plans, job.setups_left_points = [], 0
    reuse = job.collider is not None and job.obstacles is not None
    obstacles = job.obstacles if reuse else cell_obstacles(job)
    write_environment(out, obstacles)
    job.files["environment"] = str(out / ENV_FILE)
    try:
        pr = post_process(job.plan, job.cell, out, program_name(job), source="plan.json", obstacles=obstacles,
                          collision_model=job.collider.model if reuse else None)
        job.files["rapid"] = [str(m) for m in pr.modules]
        job.files["trajectory"] = str(pr.trajectory)
        job.files["post_report"] = str(pr.report)
        job.post = pr
        job.seconds.update({f"post_{k}": v for k, v in pr.timings.items()})
    except NdiError as e:
        job.post_error = str(e)
    job.seconds["post_s"] = time.perf_counter() - t
    # a move is proposed for what the program leaves out of reach when that is worth a re-fixture
    out_of_reach = sum(u["area_mm2"] for u in given_up_entries(job) if u["reason"].startswith("unreachable"))
    cut_for_reach = job.fit is not None and job.fit.whole is not None and \
        out_of_reach >= MOVE_FOR_SHARE * surface(job).total_area
    if job.post_error is None and cut_for_reach and job.verifier is not None:
        # the program covers what the robot reaches here; where to put the part for the rest
        t = time.perf_counter()
        place(job, out, obstacles, plan=job.fit.whole, why="to inspect all of the part")
        job.seconds["placement_s"] = time.perf_counter() - t
        if job.placement is not None:
            job.note(f"to inspect what the program leaves out: {job.placement['instruction']} "
                     "(report.json: suggested_placement)", loud=True)
        elif setups_complete(job):
            _note_setups(job, "to inspect what the program leaves out")
        return
    if job.post_error and job.verifier is not None and not _collided(out):
        t = time.perf_counter()
        place(job, out, obstacles, plan=job.fit.whole if job.fit is not None else None)
        job.seconds["placement_s"] = time.perf_counter() - t
        if setups_complete(job):       # every pass in a setup with its program: a result, not a refusal
            _note_setups(job, "no single placement reaches the whole part")


def _note_setups(job: Job, lead: str) -> None:
    """The loud line naming the setups, and their figures together."""
    job.note(f"{lead}: {len(job.setups)} setups, each with its verified, collision-checked RAPID in setups/NN/ — "
             + "; ".join(f"setup {k + 1}: {s['instruction']}" for k, s in enumerate(job.setups)), loud=True)
    job.setups_union = setups_union(job)


def setups_complete(job: Job) -> bool:
    """Whether the setups are the result: there are some, every pass is in one, and
    each has its program."""
    return bool(job.setups) and not job.unplaced_passes and all(s.get("rapid") for s in job.setups)


def setups_union(job: Job) -> dict[str, Any]:
    """The figures of every setup's program together, judged on the part where it lies
    (each setup's fitted plan moved back: the setups move the part rigidly)."""
    from ..coverage import judge as judge_plan
    from ..types import Plan

    segs = [g for p in job.setup_plans for g in p.segments]
    sub = Plan(job.plan.probe, segs, {})
    d = judge_plan(surface(job), sub, job.cell.speeds).to_dict()
    return {k: d[k] for k in ("coverage", "edge_coverage", "redundant", "passes")} | {
        "setups": len(job.setups), "points_in_no_setup": job.setups_left_points}


def _setups_plan(job: Job) -> dict[str, Any] | None:
    """Which plan the setups' pass numbers refer to: the program's (plan.json), or the
    whole plan before the robot fit cut what it cannot reach where the part lies."""
    if not job.setups:
        return None
    whole = job.fit is not None and job.fit.whole is not None
    plan = job.fit.whole if whole else job.plan
    return {"plan": "the whole plan, before the robot fit cut it" if whole else "plan.json",
            "passes_per_segment": {str(int(s.id)): len(s.passes) for s in plan.segments}}


def _collided(out: Path) -> bool:
    """Whether the refused program was refused for a collision (moving the part for
    reach would not help: the placement search is skipped)."""
    try:
        doc = json.loads((out / "post_report.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return bool((doc.get("collision") or {}).get("collisions"))


def _relative(files: dict, base: Path) -> dict:
    def rel(v):
        if isinstance(v, list):
            return [rel(x) for x in v]
        try:
            return str(Path(v).relative_to(base))
        except ValueError:
            return str(v)
    return {k: rel(v) for k, v in files.items()}


def pattern_of(job: Job) -> dict[str, Any] | None:
    """``report.json: pattern`` (:mod:`ndi_studio.coverage.pattern`): crossings of
    inspecting moves per segment, the redundancy the part's shape forces and the excess
    over it, scan length over its bound per segment, transit over scan length."""
    from ..coverage.pattern import pattern_figures
    from ..surface.topology import mesh_arrays

    if job.plan is None or job.part is None:
        return None
    meshes = {int(s.id): mesh_arrays(s.mesh) for s in job.segments if s.mesh is not None}
    f = job.figures or {}
    return pattern_figures(job.plan, meshes).to_dict(f.get("redundant"), f.get("transit_length_mm"),
                                                     f.get("scan_length_mm"))


def write_report(job: Job) -> None:
    """``report.json`` (schema ``ndi-studio/plan-report@1``; docs/formats.md: the keys)."""
    out = job.out_dir
    job.files["report"] = str(out / "report.json")
    files = _relative(job.files, out)
    res = job.part
    doc = {
        "schema": "ndi-studio/plan-report@1",
        "figures_on_scanned_mesh": job.figures,
        "figures_on_true_surface": job.truth_coverage.to_dict() if job.truth_coverage is not None else None,
        "reachability": job.reachability.to_dict() if job.reachability is not None else None,
        "warnings": job.warnings,
        "warnings_more": job.all_warnings[len(job.warnings) - 1:] if job.all_warnings != job.warnings else [],
        "segments": [s.to_dict() for s in res.segments],
        "filled_gaps": res.mesh_report.filled_gaps,
        "dropped_clusters": res.clean.dropped_clusters,
        "dropped_segments": res.segment_report.dropped if res.segment_report is not None else [],
        "pipeline": {k: v for k, v in res.to_dict().items() if k not in ("segments",)},
        "refinement": job.refine_report,
        "uncovered": [u for s in job.plan.segments for u in s.diagnostics.get("uncovered", [])],
        "pattern": pattern_of(job),
        "rapid": None if not files.get("rapid") else {"modules": files["rapid"],
                                                      "trajectory": files.get("trajectory")},
        "post_error": job.post_error,
        "collision": job.post.summary.get("collision") if job.post is not None else None,
        "robot_fit": job.fit_report,
        "suggested_placement": job.placement,
        "setups": job.setups,
        "setups_union": job.setups_union,
        "setups_plan": _setups_plan(job),
        "unplaced_passes": job.unplaced_passes,
        "seconds": {k: round(v, 3) for k, v in job.seconds.items()},
        "files": files,
    }
    if job.parts:
        doc["parts"] = job.parts
    write_text(out / "report.json", json.dumps(doc, indent=1, default=str) + "\n")
    write_report_html(job, out)
