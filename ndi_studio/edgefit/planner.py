"""The edge-fit planner: one segment mesh in, its passes out (paper Sec. III-B … III-E).

Units and frames: the segment is an Open3D ``TriangleMesh`` in mm in the robot base
frame, facing up (towards the probe), with one outer boundary loop and a one-to-one
projection on its PCA plane. Poses follow ``shared/coverage-model.md``: origin on the
surface, x along the pass, z the surface normal towards the probe, y = z × x.

Steps, one module each: :mod:`.directions` (PCA, eq. 1–2) → :mod:`.scan_direction`
(v1, or v2 where it needs fewer passes; beyond the paper) → :mod:`.boundary`
(boundary loop from the topology) → :mod:`.corners` (eq. 3, turning angle over a
window in mm; operator override; split at the v1 extremes when there are no clear
corners) → :mod:`.primary_edges` (E1, E2) → :mod:`.bezier` (eq. 4–5 fit, order by
residual) → :mod:`.pass_count` (curvilinear width, N) → :mod:`.passes` (Algorithm 1,
shift over the surface, sampling, end trimming) → :mod:`.poses` (ray casts along
−v3, frames) → :mod:`.ordering` (boustrophedon, segment order).

Every pass runs forward along +v1 (before the boustrophedon reverses every other
one): the edge fits and all pass curves are constrained never to run back over
themselves (:mod:`.bezier`, ``forward``), a pass follows only the stretch of its
shifted edge that runs along v1 and turns no tighter than a pass may, and beyond it
continues straight — or, for the edge passes at a rounded corner, bends in along an
arc no tighter than w (:mod:`.passes`).

:func:`plan_segment` returns a :class:`SegmentPlan` whose ``diagnostics`` (JSON-ready)
record axes, corners, the edge fits, N, widths, the spacing and any fallback or
warning; :func:`plan_segments` plans several segments and orders them.
"""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np
import open3d as o3d

from ..coverage.surface_cache import content_key
from ..errors import NdiError
from ..surface.topology import mesh_arrays, union_arrays
from ..types import Pass, Plan, ProbeSpec, SegmentPlan
from . import bezier as bz
from ..surface.boundary import BoundaryLoop, clean_topology, outer_loop
from .corners import Corners, corners_from_overrides, detect_corners, extreme_split, loop_arclength, turning_angles
from .diagnostics import CornerDiagnostics, EdgeFitDiagnostics
from ..surface.directions import ScanAxes, scan_axes
from .headlands import HeadlandParams, StripCover, boundary_points, end_edges, headland_pass, off_seams, trim_to_cover
from ..surface.ordering import boustrophedon, ordered_plan, with_headlands
from .meetings import split_where_they_meet
from .params import EdgeFitParams, Override
from .pass_count import pass_count, slice_widths
from .pass_sampling import ColumnTest, sample_passes
from .passes import edge_range, pass_curves
from ..surface.poses import SurfaceQuery
from .primary_edges import PrimaryEdges, loop_edges, primary_edges
from .scan_direction import choose_direction

if TYPE_CHECKING:
    from ..workers import WorkerPool

log = logging.getLogger(__name__)

# --------------------------------------------------------------------------- helpers


def find_corners(loop: BoundaryLoop, params: EdgeFitParams, overrides: Sequence[Override],
                  cleaned_ids: np.ndarray) -> tuple[Corners, PrimaryEdges, bool]:
    """Corners and E1/E2 with the documented fallbacks; returns (corners, edges, fallback)."""
    w = params.corners.window_mm
    if overrides:
        conv: list[Override] = []
        for o in overrides:
            if isinstance(o, (int, np.integer)):
                if not 0 <= int(o) < len(cleaned_ids):
                    raise NdiError(f"corner override vertex {int(o)} does not exist (the segment has "
                                   f"{len(cleaned_ids)} vertices)", "give vertex ids of this segment's mesh")
                conv.append(int(cleaned_ids[int(o)]))
            else:
                conv.append(o)
        corners = corners_from_overrides(conv, loop.ids, loop.points, loop.xy, w, params.corners.snap_mm)
        edges = primary_edges(loop.points, loop.xy, corners.index, params.corners.edge_max_angle_deg)
        if edges is None:
            raise NdiError("the corner overrides leave no edge running along the scan direction on each side",
                           "pick the corners at the ends of the two long edges")
        return corners, edges, False
    corners = detect_corners(loop.xy, w, params.corners.min_turn_deg)
    edges = primary_edges(loop.points, loop.xy, corners.index, params.corners.edge_max_angle_deg)
    if edges is not None:
        return corners, edges, False
    # no clear corners: split at the extremes along v1 (with any corners found)
    ext = extreme_split(loop.xy)
    s, per = loop_arclength(loop.xy)
    keep = [int(i) for i in corners.index]
    for e in ext:
        dd = np.abs(s[keep] - s[e]) if keep else np.zeros(0)
        dd = np.minimum(dd, per - dd)
        if not keep or np.all(dd >= w):
            keep.append(int(e))
    idx = np.array(sorted(set(keep)), dtype=np.int64)
    edges = primary_edges(loop.points, loop.xy, idx, params.corners.edge_max_angle_deg)
    src = "detected+extremes" if len(corners.index) else "extremes"
    if edges is None:
        # last resort: the two halves between the extremes
        idx = ext
        a, b = int(ext[0]), int(ext[-1])
        n = len(loop.ids)
        lower = np.arange(a, (b if b > a else b + n) + 1) % n
        upper = np.arange(b, (a if a > b else a + n) + 1) % n
        if loop.xy[lower, 1].mean() > loop.xy[upper, 1].mean():
            lower, upper = upper, lower
        edges = PrimaryEdges(lower, upper[::-1], loop_edges(loop.points, loop.xy, idx), idx)
        if loop.xy[edges.e1[0], 0] > loop.xy[edges.e1[-1], 0]:
            edges.e1 = edges.e1[::-1]
        if loop.xy[edges.e2[0], 0] > loop.xy[edges.e2[-1], 0]:
            edges.e2 = edges.e2[::-1]
        src = "extremes"
    turn = np.degrees(turning_angles(loop.xy, w))[idx]
    why = ("no clear corners on the outline" if not len(corners.index)
           else "the corners found do not delimit an edge along v1 on each side")
    corners = Corners(idx, turn, src, [f"{why}: split the outline at its extremes along v1 ({src})"],
                      smooth=np.array(sorted(set(int(e) for e in ext) & set(int(i) for i in idx)), dtype=np.int64))
    log.info("%s: split the outline at its extremes along v1 (%s)", why, src)
    return corners, edges, True


def _fit_dict(fit: bz.BezierFit, pts: np.ndarray, ids: np.ndarray) -> dict[str, Any]:
    return {
        "order": int(fit.order),
        "control_points": fit.ctrl.tolist(),
        "rms_mm": float(fit.rms_mm),
        "max_mm": float(fit.max_mm),
        "length_mm": float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))),
        "n_points": int(len(pts)),
        "from_vertex": int(ids[0]),
        "to_vertex": int(ids[-1]),
        "orders_tried": {str(k): {"rms_mm": float(v[0]), "max_mm": float(v[1])} for k, v in sorted(fit.tried.items())},
        "within_tolerance": fit.within_tolerance,
    }


# --------------------------------------------------------------------------- planner
def plan_segment(mesh, probe: ProbeSpec | None = None, params: EdgeFitParams | None = None,
                 segment_id: int = 0, timings: dict[str, float] | None = None) -> SegmentPlan:
    """Plan one segment with the edge-fit method; passes in boustrophedon order
    (first pass next to E1, along +v1). ``timings``, if given, receives seconds per step
    (kept out of the diagnostics so that plans stay byte-identical run to run)."""
    return _plan_segment(mesh, probe, params, segment_id, timings)[0]


def _plan_segment(mesh, probe: ProbeSpec | None, params: EdgeFitParams | None, segment_id: int,
                  timings: dict[str, float] | None, seams: np.ndarray | None = None,
                  column: ColumnTest | None = None, n_passes: int | None = None,
                  pool: "WorkerPool | None" = None) -> tuple[SegmentPlan, list, list]:
    """:func:`plan_segment`, also returning the per-pass pieces (all along +v1) and
    the headlands. ``seams``: boundary points of the neighbouring segments (mm); an
    end edge along them is a seam, not the part's edge, and gets no headland.
    ``column``: the water-column test (default: on this segment's mesh; :func:`plan_segments`
    gives one on all segments together, as the column holds across a seam).
    ``n_passes``: the pass count to use instead of ceil(widest station / w).
    ``pool``: an idle worker process, which fits the second primary edge meanwhile."""
    probe = probe or ProbeSpec()
    params = params or EdgeFitParams()
    params.check(probe)
    d = params.spacing_for(probe)
    tm: dict[str, float] = {} if timings is None else timings
    t0 = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal t0
        t = time.perf_counter()
        tm[name] = tm.get(name, 0.0) + (t - t0)
        t0 = t

    v_in, t_in = mesh_arrays(mesh)
    clean = clean_topology(v_in, t_in)
    V, T = clean.vertices, clean.triangles
    warnings: list[str] = []
    lap("clean")
    axes: ScanAxes = scan_axes(V, T, up=params.up, isotropy_tol=params.isotropy_tol)
    if axes.in_plane_ambiguous:
        warnings.append("λ1 ≈ λ2: the in-plane scan direction is ambiguous; v1 set along base +x")
    direction = choose_direction(V, T, axes, probe.scan_width, params.direction, params.width_station_mm)
    axes = direction.axes
    lap("directions")
    loop = outer_loop(V, T, axes.project)
    warnings += loop.warnings
    lap("boundary")
    corners, edges, fallback = find_corners(loop, params, params.corners.overrides, clean.inverse)
    warnings += corners.warnings
    lap("corners")
    e1_pts, e2_pts = loop.points[edges.e1], loop.points[edges.e2]
    lap("primary_edges")
    if pool is not None:            # the two fits are independent: the second in the worker
        second = pool.submit(_fit_edge, e2_pts, params, axes.v1)
        fits = [_fit_edge(e1_pts, params, axes.v1), second.result()]
    else:
        fits = [_fit_edge(p, params, axes.v1) for p in (e1_pts, e2_pts)]
    lap("bezier")
    prof = slice_widths(V, T, axes.origin, axes.v1, axes.v2, params.width_station_mm)
    n_pass = pass_count(prof.max_width, probe.scan_width) if n_passes is None else max(1, int(n_passes))
    lap("pass_count")
    surface = SurfaceQuery(V, T, axes.v3, params.normal_radius_mm)
    column = column if column is not None else ColumnTest(V, T, probe)
    lap("poses_setup")
    pp = params.pass_params(d)
    curves = _interpolate_passes(fits, edges, corners, n_pass, surface, probe, pp, axes, params.corners.trim_mm)
    lap("passes_interpolate")
    pieces, stats = sample_passes(curves.ctrl, surface, column, probe, pp, np.stack([axes.v1, axes.v2, axes.v3]))
    pieces, met = split_where_they_meet(pieces, axes.origin, axes.v1, axes.v2)
    lap("passes_sample_trim")
    pieces, heads = _headlands(params.headlands, loop, edges, seams, pieces, surface, column, probe, d)
    lap("headlands")
    passes = with_headlands(boustrophedon(pieces), heads)
    lap("ordering")
    warnings += _sampling_warnings(stats)
    for w_ in warnings:
        log.warning("segment %d: %s", segment_id, w_)
    diag = _diagnostics(axes, direction, loop, corners, clean, fits, edges, e1_pts, e2_pts, n_pass, prof, d, curves,
                        stats, heads, fallback, warnings, V, T)
    diag.met_pieces = int(met)
    return SegmentPlan(int(segment_id), passes, diag.to_dict()), pieces, heads


def _interpolate_passes(fits, edges: PrimaryEdges, corners: Corners, n_pass: int, surface: SurfaceQuery,
                        probe: ProbeSpec, pp, axes: ScanAxes, trim_mm: float):
    """The ``n_pass`` pass curves between the two edge fits (Algorithm 1,
    :func:`~.passes.pass_curves`), each edge used without the stretch within
    ``trim_mm`` (mm) of a corner (its direction turns there) — but to its end at the v1
    extremes of a fallback split, where the outline is smooth."""
    smooth = set(int(i) for i in corners.smooth)
    ranges = []
    for fit, pos in ((fits[0], edges.e1), (fits[1], edges.e2)):
        ends = [0.0 if int(pos[k]) in smooth else trim_mm for k in (0, -1)]
        ranges.append(edge_range(fit.ctrl, *ends))
    return pass_curves(fits[0].ctrl, fits[1].ctrl, n_pass, surface, probe, pp,
                       np.stack([axes.v1, axes.v2]), (ranges[0], ranges[1]))


def _sampling_warnings(stats) -> list[str]:
    """The operator's warnings from the pass sampling's statistics: passes dropped where
    the water column holds nowhere, samples inside passes that lose it."""
    out = []
    if stats.dropped_passes:
        out.append(f"passes {[i + 1 for i in stats.dropped_passes]} have no position where the water column "
                   "holds (the part is too narrow or too curved there) and were dropped")
    if stats.interior_invalid_points:
        out.append(f"{stats.interior_invalid_points} coarse pass samples inside passes lose the water column")
    return out


def _fit_edge(points: np.ndarray, params: EdgeFitParams, forward: np.ndarray):
    """The Bézier fit of one primary edge (order chosen by :func:`.bezier.fit_bezier_auto`)."""
    fit = params.fit
    return bz.fit_bezier_auto(points, fit.orders, rms_target_mm=fit.rms_target_mm, rel_tol=fit.rel_tol,
                              sample_mm=fit.sample_mm, forward=forward, min_forward=fit.min_forward,
                              tolerance_mm=fit.tolerance_mm, max_order=fit.max_order)


def _headlands(hp: HeadlandParams, loop, edges, seams, pieces, surface, column, probe: ProbeSpec, d: float):
    """(pieces, headlands): passes along the end edges (not along seams), trimmed to
    what the edge passes leave; the passes between then give way to both."""
    heads: list[Pass] = []
    if not hp.enabled:
        return pieces, heads
    ends = [part for e in end_edges(loop.points, edges.e1, edges.e2) for part in off_seams(e, seams)]
    heads = [h for h in (headland_pass(e, surface, column, probe, d, hp) for e in ends) if h is not None]
    if heads:
        # the headlands give way to the edge passes, the passes between to both
        rows = [k for k, row in enumerate(pieces) if row]
        edge_rows = {rows[0], rows[-1]} if len(rows) > 1 else set()
        edge_passes = [pc for k in sorted(edge_rows) for pc in pieces[k]]
        ov = hp.overlap_mm
        cover = StripCover(edge_passes, probe, ov)
        heads = [q for q in (trim_to_cover(h, cover, surface, column, probe) for h in heads) if q is not None]
        cover = StripCover(edge_passes + heads, probe, ov)
        pieces = [row if k in edge_rows else
                  [q for q in (trim_to_cover(pc, cover, surface, column, probe) for pc in row) if q is not None]
                  for k, row in enumerate(pieces)]
    return pieces, heads


def _diagnostics(axes, direction, loop, corners, clean, fits, edges, e1_pts, e2_pts, n_pass, prof, d, curves,
                 stats, heads, fallback, warnings, V, T) -> EdgeFitDiagnostics:
    """The segment's planner figures (written as plan.json ``diagnostics``)."""
    return EdgeFitDiagnostics(
        method="edgefit",
        axes=axes.to_dict(),
        direction=direction.to_dict(),
        boundary={"n_vertices": int(len(loop.ids)), "length_mm": loop.length_mm, "n_loops": int(loop.n_loops)},
        corners=CornerDiagnostics(
            source=corners.source,
            loop_positions=corners.index.tolist(),
            vertex_ids=[int(clean.first[loop.ids[i]]) for i in corners.index],
            points=loop.points[corners.index].tolist(),
            turn_deg=[float(x) for x in corners.turn_deg],
            extreme_positions=corners.smooth.tolist(),
        ),
        edges={
            "E1": _fit_dict(fits[0], e1_pts, clean.first[loop.ids[edges.e1]]),
            "E2": _fit_dict(fits[1], e2_pts, clean.first[loop.ids[edges.e2]]),
            "loop_edges": [e.to_dict() for e in edges.edges],
        },
        n_passes=int(n_pass),
        curvilinear_width_mm=prof.max_width,
        projected_width_mm=float(prof.projected[int(np.argmax(prof.width))]) if len(prof.width) else 0.0,
        max_projected_width_mm=float(prof.projected.max()) if len(prof.projected) else 0.0,
        width_station_v1_mm=prof.argmax_station,
        spacing_mm=d,
        shift_mm={"min": float(curves.shift_mm.min()), "max": float(curves.shift_mm.max())},
        shifted_fit_max_mm=curves.shifted_fit_max_mm.tolist(),
        edge_guide_mm=curves.guide_mm.tolist(),
        spacing_mode=curves.spacing_mode,
        end_turns=stats.end_turns,
        pieces=int(stats.pieces),
        dropped_passes=[int(i) for i in stats.dropped_passes],
        split_passes=[int(i) for i in stats.split_passes],
        end_shrinks=int(stats.end_shrinks),
        headlands=[{"points": int(len(h)),
                    "length_mm": round(float(np.linalg.norm(np.diff(h.points, axis=0), axis=1).sum()), 3)}
                   for h in heads],
        fallback=bool(fallback),
        warnings=warnings,
        mesh={"vertices": int(len(V)), "triangles": int(len(T)), "welded": int(clean.welded),
              "dropped_triangles": int(clean.dropped_triangles)},
    )


def plan_segments(meshes: Sequence, probe: ProbeSpec | None = None, params: EdgeFitParams | None = None,
                  corner_overrides: Mapping[int, Sequence[Override]] | None = None,
                  timings: dict[str, float] | None = None,
                  directions: Mapping[int, str] | None = None,
                  pass_counts: Mapping[int, int] | None = None, only: Sequence[int] | None = None,
                  pool: "WorkerPool | None" = None) -> Plan:
    """Plan every segment (ids are their positions in ``meshes``) and order them to
    shorten the transit. Corner overrides: per segment id in ``corner_overrides``; or
    base-frame points in ``params.corners.overrides``, each given to the segment whose
    boundary is nearest (vertex-id overrides there need a single segment).
    ``directions``: per segment id a scan-direction mode (``params.direction``'s
    values; "v1" / "v2": the operator's primary edges) in place of ``params.direction``.
    ``pass_counts``: per segment id the pass count to use (else ceil(widest / w));
    ``only``: plan just these segment ids (their seams and water column still see
    every segment). ``pool``: worker processes (:mod:`ndi_studio.workers`) that plan
    some of the segments meanwhile (the same plan: each segment's planning depends only
    on its mesh, its neighbours' rims and the water column on all of them)."""
    probe = probe or ProbeSpec()
    params = params or EdgeFitParams()
    if not len(meshes):
        raise NdiError("there are no segments to plan", "check the segmentation step")
    per_seg: dict[int, list] = {int(k): list(v) for k, v in (corner_overrides or {}).items()}
    if params.corners.overrides:
        if any(isinstance(o, (int, np.integer)) for o in params.corners.overrides) and len(meshes) > 1:
            raise NdiError("vertex-id corner overrides are ambiguous with several segments",
                           "give base-frame points (x, y, z), or overrides per segment id")
        if len(meshes) == 1:
            per_seg.setdefault(0, []).extend(params.corners.overrides)
        else:
            bounds = []
            for m in meshes:
                v, t = mesh_arrays(m)
                c = clean_topology(v, t)
                ax = scan_axes(c.vertices, c.triangles, up=params.up)
                bounds.append(outer_loop(c.vertices, c.triangles, ax.project).points)
            for o in params.corners.overrides:
                p = np.asarray(o, dtype=float)
                dist = [float(np.min(np.linalg.norm(b - p, axis=1))) for b in bounds]
                k = int(np.argmin(dist))
                if dist[k] > params.corners.snap_mm:
                    raise NdiError(f"corner override point {p.tolist()} is {dist[k]:.1f} mm from every segment boundary",
                                   "click closer to an edge, or check the frame")
                per_seg.setdefault(k, []).append(tuple(p))
    rims = [boundary_points(m) for m in meshes] if len(meshes) > 1 else [np.zeros((0, 3))]
    todo = [i for i in range(len(meshes)) if only is None or i in only]
    jobs = {}
    for i in todo:
        pi = params.with_segment(tuple(per_seg.get(i, ())), (directions or {}).get(i, params.direction))
        others = [r for k, r in enumerate(rims) if k != i]
        jobs[i] = (pi, np.concatenate(others) if others else None, (pass_counts or {}).get(i))
    # the water-column test runs on all segments together: it holds across a seam
    union = union_arrays(meshes)[:2] if len(meshes) > 1 else None
    sent = _send_to_workers(pool, meshes, todo, jobs, probe, union)
    column = ColumnTest(*union, probe) if union is not None and len(sent) < len(todo) else None
    done = {}
    for i in todo:
        if i not in sent:
            pi, seams, n = jobs[i]
            done[i] = _plan_segment(meshes[i], probe, pi, i, timings, seams, column, n, None if sent else pool)
    for i, task in sent.items():
        seg, pc, hd, tm = task.result()
        done[i] = (seg, pc, hd)
        if timings is not None:
            for k, v in tm.items():
                timings[k] = timings.get(k, 0.0) + v
    segs, pieces, heads = ([done[i][k] for i in todo] for k in range(3))
    return ordered_plan(segs, pieces, probe, "edgefit", params.to_dict(), heads)


def _send_to_workers(pool, meshes, todo: list[int], jobs: dict, probe: ProbeSpec, union) -> dict:
    """{segment id: its task} for the segments the pool's workers plan: the segments
    shared out by triangle count, largest first, each to the least loaded of this
    process and the workers (this process keeps the largest). {} without a pool or
    with one segment."""
    if pool is None or len(todo) < 2:
        return {}
    sizes = {i: len(mesh_arrays(meshes[i])[1]) for i in todo}
    load = [0] * (pool.processes + 1)                   # 0: this process
    mine: dict[int, int] = {}
    for i in sorted(todo, key=lambda i: (-sizes[i], i)):
        k = min(range(len(load)), key=lambda b: (load[b], b))
        load[k] += sizes[i]
        mine[i] = k
    key = content_key(*union) if union is not None else ""
    sent = {}
    for i in todo:
        if mine[i] == 0:
            continue
        v, t = mesh_arrays(meshes[i])
        pi, seams, n = jobs[i]
        sent[i] = pool.submit(_plan_segment_task, v, t, probe, pi, i, seams, union, key, n)
    return sent


def _plan_segment_task(v: np.ndarray, t: np.ndarray, probe: ProbeSpec, params: EdgeFitParams, segment_id: int,
                       seams, union, union_key: str, n_passes):
    """In a worker process: :func:`_plan_segment` of one segment given as arrays, its
    water column on ``union`` (built once per worker: :func:`ndi_studio.workers.memo`);
    returns (segment plan, pieces, headlands, timings)."""
    from ..workers import memo

    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(t.astype(np.int32)))
    column = memo("column:" + union_key, lambda: ColumnTest(*union, probe)) if union is not None else None
    tm: dict[str, float] = {}
    seg, pc, hd = _plan_segment(mesh, probe, params, segment_id, tm, seams, column, n_passes)
    return seg, pc, hd, tm

