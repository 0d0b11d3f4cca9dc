"""The one job: its typed state (:class:`Job`) and one function per step.

``load`` → ``mesh`` → ``segment`` → ``plan`` → ``refine`` (→ ``fit``) → ``judge`` →
``export`` (the plan modifiers ``refine`` and ``fit`` in :mod:`.plan_modifiers`, the
export in :mod:`.export`), composed once as the stages of :class:`~.pipeline.Pipeline`, which
``ndi-studio plan`` (:func:`.run.run_plan`), the standalone ``mesh`` and ``segment``
commands, the window's session and the benchmarks run; the window adds only viewing
and deciding (picked corners, one segment re-planned). Each step reads what the
earlier ones left in the job and writes its own fields; the pipeline says which, and
clears a later step's fields when an earlier one runs again. ``notes`` collect what
the user must read, in the order the steps ran. Units mm, robot base frame.
"""

from __future__ import annotations

import dataclasses
import logging
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config import CellConfig
from ..coverage.surface_cache import SurfaceCache
from ..errors import NdiError
from ..scan.importer import CalibrationWarning, Scan, load_scan
from ..scan.meshing import gaps_line
from ..segment.decomposition import FALLBACK_PLANNER, Segment, SegmentReport, decompose
from ..types import Plan, ProbeSpec
from .chain import PipelineResult, chain_params, mesh_scan
from .options import PlanOptions, effective_cell
from .planners import Decisions, planner_named, planners_offering, plan_with

log = logging.getLogger(__name__)


@dataclass
class Job:
    """One part's job, step by step.

    ``source``: the scan file (or a name, when ``scan`` was given in memory); ``cell``:
    the cell with the options' probe overrides applied; ``part``: the cleaned part mesh
    and the import, clean and mesh reports; ``planned``: the plan of the well-posed
    segments as the planner made it; ``fallback``: the fallback planner's plan of the segments
    that fail the preconditions; ``plan``: the plan to judge and export (after the
    tool-path modifiers and the robot fit); ``figures``: the coverage model's figures
    on the measured part; the rest is what the export wrote or refused.
    """

    source: str | Path
    cell: CellConfig
    options: PlanOptions = PlanOptions()
    scan: Scan | None = None
    part: PipelineResult | None = None
    segments: list[Segment] = field(default_factory=list)
    segment_report: SegmentReport | None = None
    planned: Plan | None = None
    #: the planned plan with the segments whose widest station is a little wider than a
    #: whole number of passes planned with one pass fewer (the refinement keeps the faster
    #: at equal coverage: refine.pass_choice), and each such segment's own count
    planned_fewer: Plan | None = None
    fewer_widest: dict[int, int] = field(default_factory=dict)
    fallback: Plan | None = None
    plan: Plan | None = None
    #: the plan after the tool-path modifiers (refine), before the robot fit
    refined: Plan | None = None
    refine_report: dict[str, Any] | None = None
    fit_report: dict[str, Any] | None = None
    #: the robot fit's own report (postproc.robot_fit.FitReport: the stretches it cut, the whole plan)
    fit: Any = None
    #: the cell's obstacles and their collision check as the robot fit used them (the export reuses them)
    obstacles: Any = None
    collider: Any = None
    verifier: Any = None
    coverage: Any = None
    figures: dict[str, Any] | None = None
    #: with options.truth: the coverage model's surface of the true part, the plan judged on it
    truth_model: Any = None
    truth_coverage: Any = None
    notes: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    out_dir: Path | None = None
    files: dict[str, Any] = field(default_factory=dict)
    post_error: str | None = None
    placement: dict[str, Any] | None = None
    setups: list[dict[str, Any]] = field(default_factory=list)
    reachability: Any = None   # postproc.reachability.Reachability at the scanned placement (None: not measured)
    reachability_of: Any = None   # (the mesh, the cell) it was measured for
    unplaced_passes: list[list[int]] = field(default_factory=list)
    #: the setups' fitted plans moved back onto the part where it lies (job.placement), and the
    #: points of the passes offered to every setup that none took
    setup_plans: list[Any] = field(default_factory=list)
    setups_left_points: int = 0
    setups_union: dict[str, Any] | None = None   # the setups' figures together (report.json: setups_union)
    post: Any = None
    segment_params: Any = None
    #: the coverage model's surface of the measured part (built once per mesh)
    model: Any = None
    #: the judge's surfaces by content, each built once (the part, the segments' union)
    surfaces: SurfaceCache = field(default_factory=SurfaceCache)
    #: with keep_all: one entry per further piece planned on its own (name, folder, at, result)
    parts: list[dict[str, Any]] = field(default_factory=list)
    #: a render child loading Open3D while the job works, for the pictures (render_child.RenderChild)
    render_child: Any = None
    #: the plan's pictures being drawn while the job judges (export.start_plan_pictures)
    plan_pictures: Any = None
    #: worker processes for the job's independent work (ndi_studio.workers.Workers), or None
    workers: Any = None

    @property
    def probe(self) -> ProbeSpec:
        return self.cell.probe_spec()

    @property
    def params(self):
        """(CleanParams, MeshParams, SegmentParams) of this job's chain."""
        o = self.options
        clean, mesh, seg = chain_params(self.cell.probe.scan_width, self.cell.probe.breadth,
                                        mesh_spacing=o.mesh_spacing, notch_cuts=o.notch_cuts)
        clean = dataclasses.replace(clean, part_at=o.part_at, separate_parts=o.keep_all or o.part_at is not None)
        return clean, mesh, seg

    @property
    def all_warnings(self) -> list[str]:
        """The notes, each once, in the order they were made."""
        return list(dict.fromkeys(self.notes))

    @property
    def warnings(self) -> list[str]:
        """What a person reads: the first :data:`MAX_WARNINGS` notes (each once), the
        last saying how many more there are (all of them: :attr:`all_warnings`)."""
        notes = self.all_warnings
        if len(notes) <= MAX_WARNINGS:
            return notes
        rest = len(notes) - (MAX_WARNINGS - 1)
        return notes[:MAX_WARNINGS - 1] + [f"… and {rest} more note(s): report.json warnings_more"]

    def note(self, text: str, loud: bool = False) -> None:
        self.notes.append(text)
        if loud:
            log.warning("%s", text)


PARTS_DIR = "parts"
#: a kind of note listed one by one up to this many; beyond, one line for all of them
LISTED_EACH = 3
#: report.json ``warnings`` holds at most this many lines (the rest: ``warnings_more``)
MAX_WARNINGS = 20


def part_folder(index: int) -> str:
    """Folder (relative to the output folder) of the ``index``-th further piece of a
    ``keep_all`` job (0-based): ``parts/part_02`` for the first, the kept part being 1."""
    return f"{PARTS_DIR}/part_{index + 2:02d}"


def program_name(job: Job) -> str:
    """The RAPID program name: the option, else the scan file's stem."""
    return job.options.name or Path(str(job.source)).stem or "NdiScan"


def new_job(source: str | Path, cell: CellConfig, options: PlanOptions = PlanOptions()) -> Job:
    """A job with its options checked at the door (NdiError naming the option)."""
    entry = planner_named(options.method)           # NdiError for a method there is not
    if not options.headlands and not entry.headlands:
        which = " or ".join(planners_offering("headlands"))
        raise NdiError(f"--no-headlands applies to the {which} method, not {options.method!r}",
                       f"drop --no-headlands, or plan with --method {which}")
    cell = effective_cell(cell, options)
    probe = cell.probe_spec()
    if options.spacing is not None and not (0 < options.spacing <= probe.breadth):
        raise NdiError(f"--spacing {options.spacing} must be in (0, breadth = {probe.breadth:g}] mm",
                       "pass points no further apart than the probe breadth")
    return Job(source, cell, options)


# ------------------------------------------------------------------------------ load
def load(job: Job, scan: Scan | None = None) -> Job:
    """Import the scan (units, hand-eye frame) — or take ``scan`` already imported."""
    t = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibrationWarning)
        job.scan = scan if scan is not None else load_scan(job.source, units=job.options.units,
                                                          hand_eye=job.options.hand_eye)
    for w in caught:
        if issubclass(w.category, CalibrationWarning):
            job.note(str(w.message), loud=True)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    job.seconds["import_s"] = time.perf_counter() - t
    job.notes.extend(job.scan.notes)
    return job


# ------------------------------------------------------------------------------ mesh
def mesh(job: Job, *, remove_table: bool = True, max_slope_deg: float | None = 80.0) -> Job:
    """Clean (ROI, outliers, table, fixtures, other pieces) and mesh the scan.
    ``remove_table``: look for the table plane; ``max_slope_deg``: drop what is steeper
    to the vertical view (None keeps all)."""
    if job.scan is None:
        raise NdiError("load a scan first (Scan step)")
    roi = job.options.roi if job.options.roi is not None else tuple(job.cell.roi.box)
    clean, mesh_params, _ = job.params
    clean = dataclasses.replace(clean, remove_table=remove_table, max_slope_deg=max_slope_deg)
    job.part = mesh_scan(job.scan, roi, clean, mesh_params, import_s=job.seconds.get("import_s", 0.0))
    job.seconds.update({f"{k}_s": v for k, v in job.part.seconds.items() if k != "import"})
    for k, c in enumerate(job.part.clean.dropped_clusters):  # nothing larger than a footprint dropped silently
        where = f"({c['centre'][0]:.0f}, {c['centre'][1]:.0f}, {c['centre'][2]:.0f}) mm"
        if job.options.part_at is not None:
            continue  # a piece of a --keep-all run: the others are parts of their own
        if job.options.keep_all:
            job.note(f"a separate {c['area_mm2']:.0f} mm² piece of the scan at {where} is planned as a part of "
                     f"its own in {part_folder(k)}/")
            continue
        job.note(f"a separate {c['area_mm2']:.0f} mm² piece of the scan at {where} was not planned: only one part "
                 "is planned per scan (report.json: pipeline.clean.dropped_clusters); crop it out with --roi, or "
                 "scan it on its own, or pass --keep-all to plan every piece")
    for r in job.part.clean.remnant_reasons:  # loud: the kept part may not be the part
        job.note(f"REMNANT: {r}", loud=True)
    return job


def take_mesh(job: Job) -> Job:
    """Take the imported scan, a mesh, as the part mesh as it is (``ndi-studio
    segment``: a mesh ``ndi-studio mesh`` wrote): no cleaning, no repair."""
    from ..scan.clean_params import CleanReport
    from ..scan.meshing import mesh_quality

    if job.scan is None or not job.scan.is_mesh:
        raise NdiError(f"{job.source} holds points but no faces", "mesh the scan first with `ndi-studio mesh`")
    m = job.scan.to_mesh()
    n = len(m.vertices)
    job.part = PipelineResult(m, [], job.scan.to_dict(), CleanReport(kind="mesh", input_points=n, kept_points=n),
                              mesh_quality(m))
    job.model, job.segments, job.segment_report = None, [], None
    return job


# ------------------------------------------------------------------------------ segment
def segment(job: Job, min_cell_area: float | None = None, station_step: float | None = None) -> Job:
    """The Morse-style decomposition; a failed segment keeps its reason (and is planned
    by the fallback planner where it can be). ``min_cell_area``: mm², None: 2 w²;
    ``station_step``: sweep stations, mm (None: the default 1 mm)."""
    if job.part is None:
        raise NdiError("mesh the scan first (Mesh step)")
    if min_cell_area is not None and not min_cell_area >= 0:
        raise NdiError(f"minimum cell area {min_cell_area} must be 0 or more")
    if station_step is not None and not station_step > 0:
        raise NdiError(f"--step {station_step} must be positive")
    params = job.params[2]
    if min_cell_area is not None:
        params = dataclasses.replace(params, min_cell_area=float(min_cell_area))
    if station_step is not None:
        params = dataclasses.replace(params, station_step=float(station_step))
    t = time.perf_counter()
    job.segments, job.segment_report = decompose(job.part.mesh, params)
    job.seconds["segment_s"] = job.part.seconds["segment"] = time.perf_counter() - t
    job.part.segments, job.part.segment_report = job.segments, job.segment_report
    job.segment_params = params
    for s in job.segments:
        if s.split:
            job.note(f"segment {s.id} ({s.area:.0f} mm²) comes from a re-split: {s.split}")
        if not s.ok and not s.fallback:
            job.note(f"segment {s.id} ({s.area:.0f} mm²) is not planned: {s.reason}")
    dropped = job.segment_report.dropped
    if len(dropped) <= LISTED_EACH:
        for d in dropped:
            job.note(f"a {d['area_mm2']:.0f} mm² sliver at {d['centroid']} is not planned: {d['reason']}")
    else:
        reasons = sorted({d["reason"] for d in dropped})
        job.note(f"{len(dropped)} slivers ({sum(d['area_mm2'] for d in dropped):.0f} mm² in all) are not planned: "
                 + "; ".join(reasons[:LISTED_EACH]) + (" …" if len(reasons) > LISTED_EACH else "")
                 + " (each in report.json: dropped_segments)")
    if job.part.mesh_report.filled_gaps:
        job.note(gaps_line(job.part.mesh_report.filled_gaps) + ": the surface there was not measured")
    return job


# ------------------------------------------------------------------------------ plan
def plan(job: Job, segment_id: int | None = None,
         corners: dict[int, list[tuple[float, float, float]]] | None = None,
         directions: dict[int, str] | None = None) -> Job:
    """Plan every well-posed segment with the job's method and the others with the
    fallback planner; or, with ``segment_id``, re-plan that one segment and keep the
    others. ``corners``: segment id → picked corners (mm); ``directions``: segment id →
    "v1" | "v2", the primary edges the operator chose (both for a method that takes
    them, ``Planner.decides``)."""
    if not job.segments:
        raise NdiError("segment the mesh first (Segment step)")
    ok = [s for s in job.segments if s.ok]
    fb = [s for s in job.segments if not s.ok and s.fallback]
    if not ok and not fb:
        where = f"see {job.out_dir / 'segments' / 'segments.json'}; " if job.out_dir is not None else ""
        raise NdiError(f"no segment of {job.source} passes the planner's preconditions or can be planned by the "
                       f"{FALLBACK_PLANNER} fallback", f"{where}check the scan, ROI and units")
    o, probe = job.options, job.probe
    t = time.perf_counter()
    if segment_id is not None:
        chosen = [s for s in job.segments if s.id == int(segment_id)]
        if not chosen:
            raise NdiError(f"there is no segment {segment_id}")
        if not chosen[0].ok:
            raise NdiError(f"segment {segment_id} cannot be planned: {chosen[0].reason}")
        new = _plan_segments(job, chosen, corners, directions)
        segs = list(job.planned.segments) if job.planned is not None else []
        ids = [int(s.id) for s in segs]
        if int(segment_id) in ids:
            segs[ids.index(int(segment_id))] = new.segments[0]
        else:
            segs.append(new.segments[0])
        job.planned = Plan(probe, segs, dict(job.planned.extras) if job.planned is not None else {})
        job.planned_fewer, job.fewer_widest = None, {}      # the segment as re-planned: no second count
    else:
        job.planned = _plan_segments(job, ok, corners, directions) if ok else None
        job.planned_fewer, job.fewer_widest = _fewer_passes(job, ok, corners, directions)
        job.fallback = None
        if fb:
            job.fallback = plan_with(FALLBACK_PLANNER, [s.mesh for s in fb], probe, o.spacing)
            for seg in job.fallback.segments:
                seg.id = int(fb[seg.id].id)
            for s in fb:
                job.note(f"segment {s.id} ({s.area:.0f} mm²) fails the preconditions ({s.fallback['reason']}): "
                         f"planned by the {FALLBACK_PLANNER} baseline, not refined")
    job.seconds["plan_s"] = time.perf_counter() - t
    job.plan = with_fallback(job.planned, job.fallback)
    return job


def _plan_segments(job: Job, todo: list[Segment], corners, directions=None,
                   pass_counts: dict[int, int] | None = None) -> Plan:
    """Plan ``todo`` with the job's method; with picked corners, chosen primary edges or
    ``pass_counts`` (position in ``todo`` → count; only those segments are planned)
    given to it as its decisions, if it takes them (``Planner.decides``)."""
    o = job.options
    picked = {k: corners[s.id] for k, s in enumerate(todo) if corners and corners.get(s.id)}
    chosen = {k: directions[s.id] for k, s in enumerate(todo) if directions and directions.get(s.id)}
    extra: dict[str, Any] = {} if o.headlands else {"headlands": False}
    decisions = None
    if picked or chosen or pass_counts:
        if planner_named(o.method).decides:
            decisions = Decisions(picked, chosen, pass_counts)
        else:
            log.warning("picked corners and primary edges are used by %s only, not %s",
                        " and ".join(planners_offering("decides")), o.method)
    return _renumber(plan_with(o.method, [s.mesh for s in todo], job.probe, o.spacing, pool=_pool_for(job, todo),
                               decisions=decisions, **extra), todo)


def _pool_for(job: Job, todo: list[Segment]):
    """The job's worker pool for planning ``todo``: started for two segments or more;
    for one, only if it is already running (it then fits one of its edges)."""
    if job.workers is None:
        return None
    return job.workers.pool() if len(todo) >= 2 else job.workers.started


def _fewer_passes(job: Job, todo: list[Segment], corners, directions) -> tuple[Plan | None, dict[int, int]]:
    """The plan with one pass fewer on each segment the method offers it for
    (``Planner.fewer_passes``: the paper's method offers it where the widest station
    is a little wider than a whole number of passes), the other segments as planned; and those segments' own
    counts (the one pass more). (None, {}) when no segment qualifies or the method
    offers no such alternative."""
    o = job.options
    fewer = planner_named(o.method).fewer_passes
    if job.planned is None or fewer is None or not (o.refine and o.fill):
        return None, {}
    w = job.probe.scan_width
    pos = {int(s.id): k for k, s in enumerate(todo)}
    counts, widest = {}, {}
    for seg in job.planned.segments:
        m = fewer(seg.diagnostics, w) if int(seg.id) in pos else None
        if m is not None:
            counts[pos[int(seg.id)]] = m
            widest[int(seg.id)] = m + 1
    if not counts:
        return None, {}
    alt = _plan_segments(job, todo, corners, directions, pass_counts=counts)
    by_id = {int(s.id): s for s in alt.segments}
    segs = [by_id.get(int(s.id), s) for s in job.planned.segments]
    return Plan(job.planned.probe, segs, dict(job.planned.extras)), widest


def _renumber(p: Plan, todo: list[Segment]) -> Plan:
    for seg in p.segments:  # planner ids are list positions -> the segment file ids
        seg.id = int(todo[seg.id].id)
    return p


def with_fallback(planned: Plan | None, fallback: Plan | None) -> Plan | None:
    if planned is None:
        return fallback
    if fallback is None:
        return planned
    return Plan(planned.probe, list(planned.segments) + list(fallback.segments), planned.extras)


# ------------------------------------------------------------------------------ judge
def surface(job: Job):
    """The coverage model's surface of what the scan measured (a filled data gap may
    be a hole: it is area to inspect, never ground for the water column)."""
    from ..refine.chain import measured_surface

    if job.part is None:
        raise NdiError("mesh the scan first (Mesh step)")
    if job.model is None:
        job.model = measured_surface(job.part.mesh, job.part.mesh_report.repair.unmeasured_centroids, job.surfaces)
    return job.model


def judge(job: Job, model=None) -> Job:
    """The coverage figures of ``job.plan`` on the measured part (or on ``model``)."""
    from ..coverage import judge as judge_plan

    if job.plan is None:
        raise NdiError("plan first (Plan step)")
    t = time.perf_counter()
    job.coverage = judge_plan(model if model is not None else surface(job), job.plan, job.cell.speeds)
    job.figures = job.coverage.to_dict()
    job.seconds["judge_s"] = time.perf_counter() - t
    return job


def measure_reachability(job: Job) -> Job:
    """``job.reachability``: the share of the part's area the cell's robot can inspect
    where the part lies (:mod:`ndi_studio.postproc.reachability`)."""
    from ..postproc.reachability import reachability
    from ..surface.topology import mesh_arrays

    t = time.perf_counter()
    of = job.reachability_of
    if job.reachability is not None and of is not None and of[0] is job.part.mesh and of[1] is job.cell:
        return job                                                         # measured for this mesh and cell
    robot = job.verifier.robot if job.verifier is not None else None      # the model is loaded once
    r = job.reachability = reachability(*mesh_arrays(job.part.mesh), job.cell, robot=robot)
    job.reachability_of = (job.part.mesh, job.cell)
    if r is not None and r.share < 1.0:
        why = ", ".join(f"{n} × {k}" for k, n in sorted(r.reasons.items(), key=lambda kv: -kv[1]))
        job.note(f"reachability {100 * r.share:.1f} %: {r.unreachable_mm2:.0f} mm² of the part has no inspection "
                 f"pose the robot reaches where the part lies ({why})")
    job.seconds["reachability_s"] = time.perf_counter() - t
    return job


def given_up_entries(job: Job) -> list[dict[str, Any]]:
    """The ``uncovered`` entries the robot or the cell account for (``blocked by …``,
    ``unreachable where the part lies``)."""
    return [u for s in job.plan.segments for u in s.diagnostics.get("uncovered", [])
            if u["reason"].startswith(("blocked by", "unreachable"))]
