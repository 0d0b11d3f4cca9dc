"""Path refinement with a coverage guarantee: the tool-path modifier after a planner.

Units and frames: mm, mm², robot base frame; plans as in ``shared/coverage-model.md``.

:func:`refine_plan` takes a plan (from any planner: edge-fit, raster, propagate) and
the segment meshes it was planned on, and applies three steps that can each be
switched off (``RefineParams.refine / redundancy / fill``, the CLI's ``--no-refine``,
``--no-redundancy``, ``--no-fill``):

1. **refine** — the modified potential field (paper Sec. IV, eq. 6;
   :mod:`.potential_field`) on each segment's per-vertex scan map (:mod:`.scan_map`):
   pass points slide up to 3 mm towards unscanned vertices; the two edge passes are
   held; the coverage judge keeps a pass's moves only if they pay.
2. **redundancy** — redundant points become skip-ahead (``scan`` false) in
   binary-decomposition pass order (:mod:`.redundancy`), then the coverage judge
   (exact, per move: :mod:`.pass_atlas`) restores any move whose loss would cost
   coverage, so coverage and edge coverage never drop.
3. **fill** — the guarantee beyond the paper (:mod:`.fill`): the judge finds
   what is still red; supplementary passes are added where a footprint can hold its
   water column over it, and whatever remains is listed with its area, location and
   reason.
4. **prune** (part of the redundancy step, after a fill) — the supplementary passes
   and the planned ones must not both scan the same strip: every point whose moves
   inspect only what another pass also inspects becomes skip-ahead (exact, on the
   judge's atlases; :func:`.redundancy.prune_overlap`), so coverage does not change
   and the area inspected twice only shrinks.

The judge runs on all segment meshes together (seam vertices merged), so a footprint
over a seam between two segments stands on the neighbour, as it does on the part;
each red patch is filled by, and listed under, the segment it lies in.

The result is a new :class:`~ndi_studio.types.Plan`: passes in run order (each
segment's supplementary passes after its own, nearest end first, joined by
skip-ahead where the way between them stays on the part), points in travel order,
unit quaternions. Each segment's diagnostics get ``uncovered`` (the list) and
``refinement`` (what each step did); ``plan.extras["refinement"]`` holds the
parameters, totals and the judge's figures on the segment meshes after each step.
Timings are kept out of the plan (``RefineReport.seconds``), so the same input gives
byte-identical plan.json.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..coverage import ModelConstants, SurfaceModel
from ..coverage.surface_cache import SurfaceCache
from ..surface.directions import ScanAxes, scan_axes
from ..surface.poses import SurfaceQuery
from ..errors import NdiError
from ..surface.topology import mesh_arrays, union_arrays
from ..types import Pass, Plan, ProbeSpec, SegmentPlan
from .fill import FillParams, fill_segment, join_passes, order_supplementary
from .pass_atlas import PassAtlas, figures
from .patches import FillContext, red_patches, uncovered_entry
from .potential_field import FieldParams, apply_potential_field, verify_with_judge
from .redundancy import (RedundancyParams, decomposition_order, densify_ends, drop_inserted_skips, drop_isolated,
                         mark_redundant, prune_overlap, restore_lost)
from .reports import FieldStepReport, RedundancyReport, SegmentRefinement
from .scan_map import ScanMap


@dataclass(frozen=True)
class RefineParams:
    """Which steps run, and their parameters (lengths mm, areas mm²).

    refine / redundancy / fill: the three steps (module docstring).
    normal_radius_mm: smoothing radius of the surface normal at moved and new points
    (the planner's default); up: the side the probe comes from (segments face up);
    edge_band_mm: passes whose mean position across the part is within this of the
    outermost pass's are edge passes (held by the potential field; None: w/4).
    """

    refine: bool = True
    redundancy: bool = True
    fill: bool = True
    field_params: FieldParams = field(default_factory=FieldParams)
    redundancy_params: RedundancyParams = field(default_factory=RedundancyParams)
    fill_params: FillParams = field(default_factory=FillParams)
    normal_radius_mm: float = 2.5
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    edge_band_mm: float | None = None

    def steps(self) -> dict[str, bool]:
        return {"refine": bool(self.refine), "redundancy": bool(self.redundancy), "fill": bool(self.fill)}

    def to_dict(self) -> dict[str, Any]:
        return {**self.steps(), "field": self.field_params.to_dict(), "redundancy_params": self.redundancy_params.to_dict(),
                "fill_params": self.fill_params.to_dict(), "normal_radius_mm": self.normal_radius_mm,
                "up": list(self.up), "edge_band_mm": self.edge_band_mm}


@dataclass
class RefineReport:
    """Per segment (run order): what each step did, the figures on the segment mesh and
    the uncovered list; ``seconds`` per step (not written into the plan)."""

    params: dict[str, Any]
    segments: list[dict[str, Any]] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)

    @property
    def uncovered(self) -> list[dict[str, Any]]:
        return [dict(u, segment=s["id"]) for s in self.segments for u in s.get("uncovered", [])]

    def totals(self) -> dict[str, Any]:
        return {
            "segments": len(self.segments),
            "supplementary_passes": int(sum(s.get("fill", {}).get("supplementary_passes", 0) for s in self.segments)),
            "skip_points": int(sum(s.get("redundancy", {}).get("skip_points", 0) for s in self.segments)),
            "moved_points": int(sum(s.get("field", {}).get("moved_points", 0) for s in self.segments)),
            "uncovered_area_mm2": round(float(sum(u["area_mm2"] for u in self.uncovered)), 3),
        }

    def to_dict(self, timings: bool = False) -> dict[str, Any]:
        d = {"params": self.params, "totals": self.totals(), "figures_on_segments": self.figures,
             "segments": self.segments}
        if timings:
            d["seconds"] = {k: round(v, 3) for k, v in self.seconds.items()}
        return d


class _Clock:
    def __init__(self, sink: dict[str, float]):
        self.sink = sink
        self.t = time.perf_counter()

    def lap(self, name: str) -> None:
        t = time.perf_counter()
        self.sink[name] = self.sink.get(name, 0.0) + (t - self.t)
        self.t = t


def _mesh_for(segment_meshes, sid: int):
    if isinstance(segment_meshes, Mapping):
        if sid not in segment_meshes:
            raise NdiError(f"no mesh for segment {sid}", "pass the meshes the plan was made on, keyed by segment id")
        return segment_meshes[sid]
    if not 0 <= sid < len(segment_meshes):
        raise NdiError(f"no mesh for segment {sid}: {len(segment_meshes)} meshes given",
                       "pass the meshes in the planner's order (segment id = position) or a dict id → mesh")
    return segment_meshes[sid]


def edge_passes(passes: list[Pass], v2: np.ndarray, origin: np.ndarray, band_mm: float) -> list[bool]:
    """Passes whose mean position along v2 is within ``band_mm`` of the lowest or the
    highest: the passes that follow the two primary edges."""
    if len(passes) < 2:
        return [False] * len(passes)
    key = np.array([float(np.mean((p.points - origin) @ v2)) if len(p) else np.nan for p in passes])
    lo, hi = np.nanmin(key), np.nanmax(key)
    return [bool(np.isfinite(k) and (k <= lo + band_mm or k >= hi - band_mm)) for k in key]


@dataclass
class _Seg:
    """Working state of one segment: its mesh data, ray-casting query, scan map and
    passes, and which union triangles are its own."""

    index: int
    seg: SegmentPlan
    query: SurfaceQuery
    axes: Any
    own: np.ndarray
    passes: list[Pass]
    report: SegmentRefinement
    smap: ScanMap | None = None
    atlases: list[PassAtlas] | None = None
    order: list[int] | None = None
    added: list[Pass] = field(default_factory=list)
    added_masks: list[np.ndarray] = field(default_factory=list)
    inserted: list[np.ndarray] = field(default_factory=list)        # per pass: points split in for the prune
    added_inserted: list[np.ndarray] = field(default_factory=list)
    uncovered: list[dict[str, Any]] = field(default_factory=list)


def measured_surface(mesh, unmeasured: np.ndarray | None = None, cache: SurfaceCache | None = None) -> SurfaceModel:
    """The judge's surface of one mesh whose ``unmeasured`` triangles (centroids (K, 3)
    mm, see :func:`union_surface`) do not support the water column."""
    model, _ = union_surface([mesh], unmeasured, cache)
    return model


def union_surface(meshes: list, unmeasured: np.ndarray | None = None,
                  cache: SurfaceCache | None = None) -> tuple[SurfaceModel, np.ndarray]:
    """The judge's surface of all segments together (so that a footprint over a seam
    finds the neighbouring segment) and the segment index of every triangle.

    ``unmeasured`` (K, 3) mm: centroids of the triangles that fill data gaps
    (:attr:`~ndi_studio.scan.repair.RepairStats.unmeasured_centroids`). The triangles whose centroid
    is one of them stay area to inspect, but the water column is not counted on them
    (``SurfaceModel.support``): the gap may be a hole in the part, and then a
    footprint over it loses its water. Where the gap was only a dropout in the scan,
    the plan is a little more careful than it had to be. ``cache``: the job's surfaces,
    to build a model of the same content once (:mod:`~ndi_studio.coverage.surface_cache`)."""
    v, t, owner = union_arrays(meshes)
    support = None
    if unmeasured is not None and len(unmeasured) and len(t):
        from scipy.spatial import cKDTree

        d, _ = cKDTree(np.asarray(unmeasured, dtype=float).reshape(-1, 3)).query(v[t].mean(axis=1))
        support = d > 1e-6
        if not support.any():
            support = None
    if cache is not None:
        return cache.model(v, t, support), owner
    return SurfaceModel(v, t, support=support), owner


def _all_figures(model: SurfaceModel, segs: list[_Seg], probe: ProbeSpec, with_added: bool) -> dict[str, Any]:
    atl = [a for g in segs for a in g.atlases]
    scans = [p.scan for g in segs for p in g.passes]
    masks = [mk for g in segs for mk in g.added_masks] if with_added else []
    extra = float(sum(_scan_len(p) for g in segs for p in g.added)) if with_added else 0.0
    return figures(model, atl, scans, probe, masks, extra)


def _scan_len(p: Pass) -> float:
    if len(p) < 2:
        return 0.0
    L = np.linalg.norm(np.diff(p.points, axis=0), axis=1)
    return float(L[p.scan[:-1] & p.scan[1:]].sum())


def _ends_meet(atlas: PassAtlas, p: Pass, mask: np.ndarray, reach_mm: float) -> bool:
    """Whether a move of ``p`` within ``reach_mm`` of an end of a scanning run inspects
    a triangle in ``mask``."""
    insp = np.flatnonzero(PassAtlas.inspecting(p.scan))
    if len(insp) == 0:
        return False
    L = np.linalg.norm(np.diff(p.points, axis=0), axis=1)
    c = np.cumsum(L)
    start = c - L
    # distance of each inspecting move from the nearest end of the pass's scanning span
    near = (start[insp] - start[insp[0]] < reach_mm) | (c[insp[-1]] - c[insp] < reach_mm)
    near |= ~np.r_[True, np.diff(insp) == 1] | ~np.r_[np.diff(insp) == 1, True]
    return any(mask[atlas.move_tris[int(j)]].any() for j in insp[near])


def _own_coverage(model: SurfaceModel, inspected: np.ndarray, own: np.ndarray) -> float:
    a = model.areas[own]
    return round(float(a[inspected[own]].sum() / a.sum()), 6) if a.sum() > 0 else 0.0


def refine_plan(plan: Plan, segment_meshes: Sequence | Mapping, probe: ProbeSpec | None = None,
                params: RefineParams | None = None, unmeasured: np.ndarray | None = None,
                surfaces: SurfaceCache | None = None) -> tuple[Plan, RefineReport]:
    """Refine every segment of ``plan`` (module docstring).

    ``segment_meshes``: the meshes the plan was made on — a sequence indexed by segment
    id (as :func:`~ndi_studio.edgefit.planner.plan_segments` numbers them) or a mapping id → mesh.
    ``probe``: must be the plan's (None: the plan's). ``unmeasured``: centroids (K, 3) of
    the triangles no scan point measured (see :func:`union_surface`), which the judge
    does not stand on. ``surfaces``: the job's surface cache (the judge's surface of
    the segments built once across calls). Returns the new plan and the report.

    The coverage judge runs on all segment meshes together (a footprint over a seam
    between two segments stands on the neighbour), each segment's passes are moved and
    thinned on its own mesh, and each red patch is filled by, and listed under, the
    segment it lies in.
    """
    prm = params or RefineParams()
    prm.field_params.check()
    prm.redundancy_params.check()
    prm.fill_params.check()
    probe = probe or plan.probe
    if probe != plan.probe:
        raise NdiError(f"the probe {probe.to_dict()} differs from the plan's {plan.probe.to_dict()}",
                       "refine with the probe the plan was made for")
    rep = RefineReport(prm.to_dict())
    steps = prm.steps()
    if not plan.segments or not any(steps.values()) or not plan.passes():
        return _unrefined(plan, probe, steps, rep)
    run = prepare_run(plan, segment_meshes, probe, prm, unmeasured, rep, surfaces)
    figs: dict[str, Any] = {}
    _field_step(run, figs)                  # 1. scan map and potential field
    if prm.redundancy:
        _redundancy_step(run, figs)         # 2. redundant points, the judge restoring what is lost
    inspected = _fill_step(run)             # 3. the guarantee: fill what the judge finds red
    if prm.redundancy and prm.fill and any(g.added for g in run.segs):
        _prune_step(run)                    # 4. planned and supplementary passes never both scan a strip
    if prm.fill:
        figs["final"] = _all_figures(run.model, run.segs, probe, True)
    for g in run.segs:
        g.report.coverage = _own_coverage(run.model, inspected, g.own)
        g.report.uncovered_area_mm2 = round(float(sum(u["area_mm2"] for u in g.uncovered)), 3)
    return _refined(plan, run, figs, rep)


@dataclass
class _Run:
    """What every refinement step works on: the judge's surface of all segments, the
    probe, the model's constants, the parameters, the clock and the segments' states."""

    model: SurfaceModel
    probe: ProbeSpec
    constants: ModelConstants
    prm: RefineParams
    clock: _Clock
    segs: list[_Seg]


def _unrefined(plan: Plan, probe: ProbeSpec, steps: dict[str, bool], rep: RefineReport) -> tuple[Plan, RefineReport]:
    out = []
    for seg in plan.segments:
        diag = dict(seg.diagnostics, refinement={"steps": steps})
        diag.setdefault("uncovered", [])
        out.append(SegmentPlan(seg.id, [p.copy() for p in seg.passes], diag))
        rep.segments.append({"id": int(seg.id), "steps": steps, "uncovered": diag["uncovered"]})
    extras = dict(plan.extras, refinement={"params": rep.params, "totals": rep.totals()})
    return Plan(probe, out, extras), rep


def refine_plan_task(plan: Plan, segment_arrays: Mapping[int, tuple[np.ndarray, np.ndarray]],
                     probe: ProbeSpec | None, params: RefineParams | None,
                     unmeasured: np.ndarray | None) -> tuple[Plan, RefineReport]:
    """:func:`refine_plan` with the segment meshes given as (vertices, triangles) arrays
    by segment id: what a worker process (:mod:`ndi_studio.workers`) runs, the same result."""
    import open3d as o3d

    meshes = {int(k): o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(v, dtype=float)),
                                                o3d.utility.Vector3iVector(np.asarray(t, dtype=np.int32)))
              for k, (v, t) in segment_arrays.items()}
    return refine_plan(plan, meshes, probe, params, unmeasured)


def prepare_run(plan: Plan, segment_meshes, probe: ProbeSpec, prm: RefineParams, unmeasured, rep: RefineReport,
                surfaces: SurfaceCache | None = None) -> _Run:
    """The refinement's working state for ``plan``: the coverage model of the segments'
    union (filled data gaps in ``unmeasured`` not stood on), each segment's surface
    query and scan frame (the planner's ``diagnostics.axes``, else the frame its passes
    run in) and a copy of its passes; mm, robot base frame. Times itself into ``rep``."""
    clock = _Clock(rep.seconds)
    steps = prm.steps()
    meshes = [_mesh_for(segment_meshes, int(seg.id)) for seg in plan.segments]
    model, tri_seg = union_surface(meshes, unmeasured, surfaces)
    segs: list[_Seg] = []
    for k, (seg, mesh) in enumerate(zip(plan.segments, meshes)):
        v, t = mesh_arrays(mesh)
        # the planner's scan frame (v2 across the passes, also where it turned the
        # direction); a plan from elsewhere: the frame its passes run in
        axes = ScanAxes.from_dict(seg.diagnostics.get("axes") or {}) or \
            _frame_of_passes(seg.passes, scan_axes(v, t, up=prm.up))
        query = SurfaceQuery(v, t, axes.v3, prm.normal_radius_mm)
        segs.append(_Seg(k, seg, query, axes, tri_seg == k, [p.copy() for p in seg.passes],
                         SegmentRefinement(steps)))
    clock.lap("setup")
    return _Run(model, probe, ModelConstants(), prm, clock, segs)


def _frame_of_passes(passes: list[Pass], pca: ScanAxes) -> ScanAxes:
    """The segment's frame with v1 along its passes (their mean direction, each pass's
    chord signed to agree with the first) and v3 the PCA normal; the PCA frame where the
    passes have no direction (fewer than two points each)."""
    chords = [p.points[-1] - p.points[0] for p in passes if len(p) > 1]
    chords = [c - (c @ pca.v3) * pca.v3 for c in chords]
    chords = [c / np.linalg.norm(c) for c in chords if np.linalg.norm(c) > 1e-9]
    if not chords:
        return pca
    v1 = np.sum([c if c @ chords[0] >= 0 else -c for c in chords], axis=0)
    if np.linalg.norm(v1) < 1e-9:
        return pca
    v1 = v1 / np.linalg.norm(v1)
    return ScanAxes(pca.origin, v1, np.cross(pca.v3, v1), pca.v3, pca.eigenvalues, pca.in_plane_ambiguous)


def _field_step(run: _Run, figs: dict[str, Any]) -> None:
    """Per segment: its scan map and the potential field (on the union's judge surface)."""
    model, probe, constants, prm, clock = run.model, run.probe, run.constants, run.prm, run.clock
    for g in run.segs:
        if not g.passes:
            g.atlases = []
            continue
        if prm.refine or prm.redundancy:
            g.smap = ScanMap(g.query, probe, model, constants)
            g.smap.set_passes(g.passes)
            g.report.scan_map_input = g.smap.summary()
        clock.lap("scan_map")
        if prm.refine:
            band = prm.edge_band_mm if prm.edge_band_mm is not None else 0.25 * probe.scan_width
            held = edge_passes(g.passes, g.axes.v2, g.axes.origin, band)
            moved, frep = apply_potential_field(g.smap, g.query, held, prm.field_params)
            clock.lap("field")
            # the scan map is an approximation: the judge has the last word on each move
            g.passes, g.atlases, reverted = verify_with_judge(model, g.passes, moved, probe, constants,
                                                              prm.field_params.min_gain_mm2)
            for k in reverted:
                g.smap.update_pass(k, g.passes[k])
            g.report.field = FieldStepReport(frep, [i for i, h in enumerate(held) if h], list(reverted))
            g.report.scan_map_refined = g.smap.summary()
        else:
            g.atlases = [PassAtlas(model, p, probe, constants) for p in g.passes]
        clock.lap("judge")
    figs["after_field" if prm.refine else "input"] = _all_figures(model, run.segs, probe, False)


def _redundancy_step(run: _Run, figs: dict[str, Any]) -> None:
    """Mark redundant points on each segment's scan map; the judge restores what is lost."""
    segs = run.segs
    before = [[p.scan.copy() for p in g.passes] for g in segs]
    marked = []
    for g in segs:
        g.order = decomposition_order(g.passes, g.axes.v2, g.axes.origin) if g.passes else []
        marked.append(mark_redundant(g.smap, g.order, run.prm.redundancy_params) if g.passes else [])
    flat_atl = [a for g in segs for a in g.atlases]
    offs = np.cumsum([0] + [len(g.passes) for g in segs])
    flat_order = [int(offs[i] + k) for i, g in enumerate(segs) for k in g.order]
    restored, n_restored, lost = restore_lost(flat_atl, [s for b in before for s in b],
                                              [s for mk in marked for s in mk], run.model.areas, flat_order)
    for i, g in enumerate(segs):
        scans = [drop_isolated(s) for s in restored[offs[i]:offs[i + 1]]]
        n_marked = int(sum(int((b & ~m).sum()) for b, m in zip(before[i], marked[i])))
        g.passes = [p.like(p.points, p.quats, s) for p, s in zip(g.passes, scans)]
        g.report.redundancy = RedundancyReport(g.order, n_marked, int(sum(int((~s).sum()) for s in scans)))
        if g.smap is not None:
            g.report.scan_map_final = g.smap.summary()
    figs["after_redundancy"] = _all_figures(run.model, segs, run.probe, False)
    figs["after_redundancy"]["restored_moves"] = n_restored
    figs["after_redundancy"]["lost_area_before_restore_mm2"] = round(lost, 3)
    run.clock.lap("redundancy")


def _fill_step(run: _Run) -> np.ndarray:
    """Fill what the judge finds red, segment by segment (or, without the fill, list it);
    returns the union's inspected triangles."""
    model, probe, prm = run.model, run.probe, run.prm
    inspected = np.zeros(model.n_triangles, dtype=bool)
    for g in run.segs:
        for a, p in zip(g.atlases, g.passes):
            inspected[a.inspected_ids(p.scan)] = True
    for g in run.segs:
        ctx = FillContext(model, g.query, probe, run.constants, pattern=g.passes)
        g.report.coverage_before_fill = _own_coverage(model, inspected, g.own)
        if prm.fill:
            added, masks, inspected, frep = fill_segment(ctx, inspected, prm.fill_params, region=g.own)
            last = g.passes[-1].points[-1] if g.passes and len(g.passes[-1]) else None
            ordered = order_supplementary(last, added)
            d = float(prm.fill_params.spacing_mm or probe.breadth)
            g.added = join_passes(ordered, g.query, min(d, probe.breadth), prm.fill_params.join_max_mm)
            g.added_masks = masks
            frep.supplementary_passes = len(g.added)
            g.report.fill = frep
            g.uncovered = frep.uncovered
        else:
            red = ~inspected & (model.areas > 0) & g.own
            g.uncovered = [uncovered_entry(ctx, pt, "not_filled", "the coverage fill was switched off (--no-fill)")
                           for pt in red_patches(ctx, red, prm.fill_params.link_mm)
                           if pt.area >= prm.fill_params.report_min_mm2]
        run.clock.lap("fill" if prm.fill else "uncovered")
    return inspected


def _densify_meeting_ends(run: _Run, reach: float, parts: int) -> None:
    """Split into finer moves the end moves that meet a supplementary pass, so that the
    prune can shorten an end by part of a move (the judge samples the split moves at
    other 1 mm positions, so a few triangles may change; the prune and the figures use
    the split passes)."""
    model, probe, constants = run.model, run.probe, run.constants
    sup = np.zeros(model.n_triangles, dtype=bool)   # what the supplementary passes inspect
    for g in run.segs:
        for m in g.added_masks:
            sup |= m
    for g in run.segs:
        g.added_inserted = [np.zeros(len(p), dtype=bool) for p in g.added]
    for g in (run.segs if parts > 1 else []):
        # only the passes whose end moves meet a supplementary pass can give way
        dense = [densify_ends(p, reach, parts) if _ends_meet(a, p, sup, reach) else (p, np.zeros(len(p), bool))
                 for p, a in zip(g.passes, g.atlases)]
        g.inserted = [m for _, m in dense]
        g.atlases = [a if not m.any() else PassAtlas(model, p, probe, constants)
                     for a, (p, m) in zip(g.atlases, dense)]
        g.passes = [p for p, _ in dense]
        dense = [densify_ends(p, reach, parts) for p in g.added]
        g.added = [p for p, _ in dense]
        g.added_inserted = [m for _, m in dense]


def _prune_step(run: _Run) -> None:
    """The planned passes and the supplementary ones must not both scan a strip: skip,
    exactly, every point whose moves only inspect what another pass inspects."""
    model, probe, constants, segs = run.model, run.probe, run.constants, run.segs
    reach, parts = probe.scan_width + probe.breadth, run.prm.redundancy_params.prune_parts
    _densify_meeting_ends(run, reach, parts)
    added_atl = [[PassAtlas(model, p, probe, constants) for p in g.added] for g in segs]
    flat_atl, flat_scan, order, where = [], [], [], []
    for i, g in enumerate(segs):
        base = len(flat_atl)
        flat_atl += g.atlases + added_atl[i]
        flat_scan += [p.scan for p in g.passes] + [p.scan for p in g.added]
        order += [base + k for k in reversed(g.order or range(len(g.passes)))]
        order += [base + len(g.passes) + k for k in range(len(g.added))]
        where.append(base)
    # a point on a split move may only shorten a run, not split it
    ends_only = [m | np.r_[False, m[:-1]] | np.r_[m[1:], False]
                 for g in segs for m in g.inserted + g.added_inserted] if parts > 1 else None
    pruned, _ = prune_overlap(flat_atl, flat_scan, order, ends_only=ends_only)
    for i, g in enumerate(segs):
        b, n, m = where[i], len(g.passes), len(g.passes) + len(g.added)
        skipped = sum(int(x.sum()) for x in flat_scan[b:b + m]) - sum(int(x.sum()) for x in pruned[b:b + m])
        g.passes = [p.like(p.points, p.quats, s) for p, s in zip(g.passes, pruned[b:b + n])]
        # a supplementary pass left with nothing to scan is not run at all
        kept = [(p.like(p.points, p.quats, s), a, ins) for p, s, a, ins
                in zip(g.added, pruned[b + n:b + m], added_atl[i], g.added_inserted) if s.any()]
        g.added = [p for p, _, _ in kept]
        g.added_masks = [a.inspected(p.scan) for p, a, _ in kept]
        g.added_inserted = [ins for _, _, ins in kept]
        g.report.redundancy.pruned_after_fill_points = int(skipped)
        g.report.fill.supplementary_passes = len(g.added)
    run.clock.lap("prune")


def _refined(plan: Plan, run: _Run, figs: dict[str, Any], rep: RefineReport) -> tuple[Plan, RefineReport]:
    out = []
    for g in run.segs:
        diag = dict(g.seg.diagnostics)
        diag["uncovered"] = g.uncovered
        diag["refinement"] = g.report.to_dict()
        passes = [drop_inserted_skips(p, m) for p, m in zip(g.passes + g.added, g.inserted + g.added_inserted)] \
            if g.inserted else g.passes + g.added
        out.append(SegmentPlan(g.seg.id, passes, diag))
        rep.segments.append({"id": int(g.seg.id), **diag["refinement"], "uncovered": g.uncovered})
    extras = dict(plan.extras)
    extras["refinement"] = {"params": rep.params, "totals": rep.totals(), "figures_on_segments": figs}
    rep.figures = figs
    return Plan(run.probe, out, extras), rep
