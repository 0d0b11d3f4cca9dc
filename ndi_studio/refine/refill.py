"""The fill again, for what the robot and the cell took away (beyond the paper).

When the robot fit (:mod:`ndi_studio.postproc.robot_fit`) had to cut stretches of
passes — a fixture in the way, a pose the arm cannot take — the area those stretches
would have inspected is red again. :func:`refill_plan` runs the coverage fill
(:mod:`.fill`) over exactly that area, with every candidate screened by the robot and
the cell (``runnable``: reach, joint limits, wrist, the collision of probe, water
column and arm with the part, the table and the fixtures), so the supplementary passes
it adds are ones the robot runs: a short pass alongside a locating post, one across
a clamp's shadow the other way, a tilted one that clears a bar under the edge.

What stays red is listed in each segment's ``uncovered`` with the reason of the
stretch that lost it (``blocked by fixture_N``, ``blocked by the table``,
``unreachable where the part lies``), the obstacle and the signed distance that
stopped it, so that a technician sees what the program leaves out and why.

Units and frames: mm, mm², robot base frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ..coverage.judge import pass_inspected
from ..types import Pass, Plan, ProbeSpec, SegmentPlan
from .chain import RefineParams, RefineReport, prepare_run
from .fill import FillParams, fill_segment, order_supplementary
from .patches import FillContext, red_patches, uncovered_entry


#: candidate searches per segment in the refill (each screens up to 6 candidates with the cell)
MAX_ATTEMPTS = 40


@dataclass
class RefillReport:
    """What the refill did: red area before and after (mm², on the segments' union
    surface) and the passes added per segment (what stays red is in each segment's
    ``uncovered``)."""

    lost_mm2: float = 0.0
    left_mm2: float = 0.0
    added: dict[int, int] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"lost_mm2": round(self.lost_mm2, 1), "recovered_mm2": round(self.lost_mm2 - self.left_mm2, 1),
                "left_mm2": round(self.left_mm2, 1), "passes_added": {str(k): v for k, v in sorted(self.added.items())}}


def stopped_by(e: dict[str, Any]) -> str:
    """What stopped a cut stretch (a robot fit ``trimmed`` entry), in words."""
    if e.get("obstacle"):
        shape = (e.get("problems") or ["the probe hits"])[0].split(" hits ")[0]
        return (f"the {shape} would meet {e['obstacle']} (signed distance {e['clearance_mm']:.1f} mm of the grown "
                "shapes); no pass the robot runs there clears it")
    return ("no inspection pose the robot reaches there where the part lies ("
            + (", ".join(e.get("problems") or []) or "robot checks") + ")")


def clearance_loops(vertices: np.ndarray, axes, clearance_mm: float, step_mm: float,
                    end_mm: float | None = None) -> list[np.ndarray]:
    """Loops around an obstacle (vertices (V, 3) mm) in the segment's scan plane
    (``axes``: origin, v1, v2, v3): the outline of its convex hull seen along v3,
    offset by ``clearance_mm`` and by that plus 8 mm, each resampled every
    ``step_mm`` ((K, 2) in v1/v2 coordinates, mm).

    ``end_mm``: the offset the pass's two ends keep (its approach and retract sit above
    them, and keep more from a fixture than the scan does); a loop closer than that
    leaves and comes back on a spiral arc from that offset, both ends at one point
    outside, so the ring between them is scanned at its own offset all round."""
    from scipy.spatial import ConvexHull, QhullError

    xy = (np.asarray(vertices, dtype=float) - axes.origin) @ np.column_stack([axes.v1, axes.v2])
    try:
        hull = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):
        hull = xy
    theta = np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False)
    n = np.column_stack([np.cos(theta), np.sin(theta)])
    support = hull[np.argmax(n @ hull.T, axis=1)]
    loops = []
    for c in (clearance_mm, clearance_mm + 8.0):
        off = np.full(len(theta), c)
        if end_mm is not None and end_mm > c:
            # spiral arcs of ~4× the rise at each end: the offset climbs to end_mm there
            mean_r = float(np.mean(np.linalg.norm(support - support.mean(axis=0), axis=1))) + c
            arc = np.clip(4.0 * (end_mm - c) / max(mean_r, 1e-6), 0.2, 1.2)
            u = np.minimum(theta, 2.0 * np.pi - theta) / arc
            off = c + (end_mm - c) * np.clip(1.0 - u, 0.0, 1.0)
        ring = support + off[:, None] * n
        closed = np.vstack([ring, ring[:1]])
        seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        m = max(8, int(np.ceil(s[-1] / step_mm)))
        t = np.linspace(0.0, s[-1], m, endpoint=False)
        loops.append(np.column_stack([np.interp(t, s, closed[:, 0]), np.interp(t, s, closed[:, 1])]))
    return loops


def _around_passes(run, g, sid: int, loops: list[np.ndarray], lost: np.ndarray, inspected: np.ndarray,
                   shape: Callable[[int, Pass], list[Pass]], min_gain_mm2: float) -> list[Pass]:
    """Passes along the clearance loops of an obstacle, on the whole part (the union
    surface, so a loop may cross into a neighbouring segment), each cut to what the
    robot runs (``shape``) and kept when it inspects at least ``min_gain_mm2`` of the
    lost area not yet inspected (``inspected`` is updated)."""
    from ..surface.poses import SurfaceQuery, travel_directions
    from ..geometry import frames_from_x_z, matrix_to_quat, true_runs

    model, probe = run.model, run.probe
    mine = lost & g.own
    if not mine.any():
        return []
    ax = g.axes
    query = SurfaceQuery(model.vertices, model.triangles, ax.v3, run.prm.normal_radius_mm)
    h = float(np.median((model.centroids[mine] - ax.origin) @ ax.v3))
    out = []
    for loop in loops:
        closed = np.vstack([loop, loop[:1]])
        base = ax.origin + closed[:, :1] * ax.v1 + closed[:, 1:2] * ax.v2 + h * ax.v3
        hp, nrm, hit = query.project(base)
        for a, b in true_runs(hit, 3):
            pts, nn = hp[a:b], nrm[a:b]
            rot = frames_from_x_z(travel_directions(pts), nn)
            for piece in shape(sid, Pass(pts, matrix_to_quat(rot), np.ones(len(pts), dtype=bool), "supplementary")):
                m = pass_inspected(model, piece, probe, run.constants)
                if float(model.areas[m & lost & ~inspected].sum()) >= min_gain_mm2:
                    out.append(piece)
                    inspected |= m
    return out


def refill_plan(plan: Plan, segment_meshes, probe: ProbeSpec, stretches: Sequence[tuple[int, dict, Pass]],
                runnable: Callable[[int, Pass], Pass | None], fill_params: FillParams | None = None,
                unmeasured: np.ndarray | None = None, reachable=None, obstacles: dict | None = None,
                clearance_mm: float = 0.0, shape: Callable[[int, Pass], list[Pass]] | None = None,
                end_clearance_mm: float | None = None) -> tuple[Plan, RefillReport]:
    """Fill, with passes the robot runs, the area the cut ``stretches`` (segment id,
    report entry, the stretch as a pass) leave red; list what stays red with their
    reasons. ``reachable``: None or a function (vertices, triangles) → (T,) bool of the
    triangles some inspection pose reaches (:meth:`~ndi_studio.postproc.reachability.
    Reachability.triangle_ok`): the fill does not try where none does. ``obstacles``:
    {name: vertices (V, 3) mm} of the cell's obstacles; around each one a stretch was
    cut for, passes that keep ``clearance_mm`` (the probe body's radius with its
    margin, plus a little) from its outline are tried first, cut by ``shape`` (segment
    id, pass) → the pieces the robot runs, then the fill with the same loops among its
    candidates; ``end_clearance_mm``: the offset from the outline the loops' ends keep
    (:func:`clearance_loops`). Returns the plan (each segment's new passes after its own) and the
    report."""
    rep = RefillReport()
    if not stretches or not plan.passes():
        return plan, rep
    prm = RefineParams(fill_params=fill_params or FillParams())
    run = prepare_run(plan, segment_meshes, probe, prm, unmeasured, RefineReport(prm.to_dict()))
    model = run.model
    inspected, lost, owner = _lost_area(run, plan, stretches)
    rep.lost_mm2 = float(model.areas[lost].sum())
    try_here = lost if reachable is None else lost & reachable(model.vertices, model.triangles)
    # the fill may take more candidates per attempt here: near an obstacle most fail the cell
    fp = prm.fill_params
    fp = FillParams(**{**fp.__dict__, "exact_candidates": max(fp.exact_candidates, 6),
                       "max_attempts": fp.max_attempts or MAX_ATTEMPTS})
    out = []
    for g, seg in zip(run.segs, plan.segments):
        region = try_here & g.own
        added: list[Pass] = []
        if region.any():
            names = sorted({e.get("obstacle") for sid, e, _ in stretches if sid == int(seg.id)} - {None})
            d = min(float(fp.spacing_mm or probe.breadth), probe.breadth)
            loops = [loop for name in names if obstacles and name in obstacles
                     for loop in clearance_loops(obstacles[name], g.axes, clearance_mm, d, end_clearance_mm)]
            if loops and shape is not None:
                added = _around_passes(run, g, int(seg.id), loops, lost, inspected, shape, 10.0 * fp.min_gain_mm2)
            around = [(g.axes.origin, g.axes.v1, g.axes.v2, g.axes.v3, loop) for loop in loops]
            ctx = FillContext(model, g.query, probe, run.constants,
                              runnable=lambda p, sid=int(seg.id): runnable(sid, p), around=around,
                              pattern=seg.passes)
            more, _, inspected, _ = fill_segment(ctx, inspected, fp, region=region)
            last = seg.passes[-1].points[-1] if seg.passes else None
            added = order_supplementary(last, added + more)
        rep.added[int(seg.id)] = len(added)
        diag = dict(seg.diagnostics)
        ref = dict(diag.get("refinement") or {})
        if added and "fill" in ref:
            ref["fill"] = dict(ref["fill"], supplementary_passes=int(ref["fill"].get("supplementary_passes", 0))
                               + len(added))
            diag["refinement"] = ref
        # what stays red of the lost area, with the reason of the stretch that lost it
        left = lost & ~inspected & g.own
        entries = _left_entries(FillContext(model, g.query, probe, run.constants), left, owner, stretches,
                                int(seg.id), prm.fill_params)
        if entries:
            diag["uncovered"] = list(diag.get("uncovered", [])) + entries
        out.append(SegmentPlan(seg.id, list(seg.passes) + added, diag))
    rep.left_mm2 = float(model.areas[lost & ~inspected].sum())
    return Plan(plan.probe, out, dict(plan.extras)), rep


def _lost_area(run, plan: Plan, stretches: Sequence[tuple[int, dict, Pass]]):
    """On the run's model (the segments' union): the triangles the plan inspects, those
    the cut ``stretches`` alone would have inspected (``lost``), and for each lost
    triangle the index of the first stretch that lost it (``owner``, -1 elsewhere)."""
    model, probe = run.model, run.probe
    inspected = np.zeros(model.n_triangles, dtype=bool)
    for p in plan.passes():
        inspected |= pass_inspected(model, p, probe, run.constants)
    lost = np.zeros(model.n_triangles, dtype=bool)
    owner = np.full(model.n_triangles, -1, dtype=int)
    for k, (_, _, st) in enumerate(stretches):
        m = pass_inspected(model, st, probe, run.constants) & ~inspected & (owner < 0)
        owner[m] = k
        lost |= m
    return inspected, lost, owner


def _left_entries(ctx: FillContext, left: np.ndarray, owner: np.ndarray, stretches, sid: int,
                  fp: FillParams) -> list[dict[str, Any]]:
    """The ``uncovered`` entries of segment ``sid``'s ``left`` triangles (lost and still
    red), each patch with the reason of the stretch that lost most of its area (mm²),
    and the obstacle and clearance (mm) that stopped it."""
    model, entries = ctx.model, []
    for patch in red_patches(ctx, left, fp.link_mm):
        if patch.area < fp.report_min_mm2:
            continue
        mine = owner[patch.tris] >= 0
        k = np.bincount(owner[patch.tris][mine], weights=model.areas[patch.tris][mine],
                        minlength=len(stretches)).argmax()
        e = stretches[int(k)][1]
        u = uncovered_entry(ctx, patch, e["reason"], f"segment {sid} pass {e['pass']}: " + stopped_by(e))
        if e.get("obstacle"):
            u["obstacle"], u["clearance_mm"] = e["obstacle"], e["clearance_mm"]
        entries.append(u)
    return entries
