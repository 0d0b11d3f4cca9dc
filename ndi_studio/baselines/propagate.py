"""Baseline [2] of the paper: passes propagated from one boundary edge at fixed
curvilinear intervals.

Units and frames: mm, robot base frame; poses as in ``shared/coverage-model.md``.

The method of the paper's reference [2]: choose a boundary edge of the segment and
offset it across the part over the surface, pass after pass, by the probe width w.
Here the chosen edge is the primary edge E1 (or E2) found as by the edge-fit planner
(:mod:`.boundary`, :mod:`.corners`, :mod:`.primary_edges`); it is resampled every
``station_mm``, lightly smoothed (a moving average over ``smooth_mm``, to take out
scan noise) and extended along its end tangents beyond the part so that the passes
span it. The first pass is the edge walked w/2 into the part over the surface,
perpendicular to it (:func:`~.passes.shift_over_surface`); each next pass is the
previous one walked w further (off the part the walk continues in the plane), with the
loops an offset curve forms at tight concave turns cut away (as any offsetting
CAM routine does). Passes
are sampled every d, dropped onto the surface along −v3 and clipped to the part;
propagation stops when a pass no longer meets the part, or when it folds back (its
points are, in the median, nearer the start edge than the previous pass). As for the raster baseline,
nothing is trimmed for the water column, nor is anything done where the part is not
parallel to the chosen edge — the far edge and tapers are where this baseline loses.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from ..surface.boundary import clean_topology, outer_loop
from ..surface.directions import scan_axes
from ..surface.ordering import boustrophedon, plan_each
from ..edgefit.passes import shift_over_surface
from ..edgefit.planner import EdgeFitParams, find_corners
from ..surface.poses import SurfaceQuery, travel_directions
from ..errors import NdiError
from ..geometry import normalize, resample
from ..surface.topology import mesh_arrays
from ..types import Pass, Plan, ProbeSpec, SegmentPlan
from .raster import pieces_from_samples


@dataclass(frozen=True)
class PropagateParams:
    """spacing: d along the passes (None: the breadth); start_edge: "E1" (−v2 side) or
    "E2"; station_mm: spacing of the propagated curve; smooth_mm: moving-average window
    on the start edge; step_mm: surface-walk step; max_passes: safety limit (None:
    ceil(extent across / w) + 4); min_points: shorter clipped pieces are dropped;
    normal_radius_mm, up: as the edge-fit planner."""

    spacing: float | None = None
    start_edge: str = "E1"
    station_mm: float = 2.0
    smooth_mm: float = 6.0
    step_mm: float = 0.5
    max_passes: int | None = None
    min_points: int = 2
    normal_radius_mm: float = 2.5
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def spacing_for(self, probe: ProbeSpec) -> float:
        return probe.point_spacing(self.spacing)

    def check(self) -> None:
        if self.start_edge not in ("E1", "E2"):
            raise NdiError(f"start_edge must be 'E1' or 'E2', got {self.start_edge!r}", "use E1 (default) or E2")
        for name in ("station_mm", "step_mm"):
            if not getattr(self, name) > 0:
                raise NdiError(f"propagate parameter {name} must be positive", "use the default")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["up"] = list(self.up)
        return d


def smooth(points: np.ndarray, window: int) -> np.ndarray:
    """Moving average over ``window`` points (odd), ends kept in place."""
    if window < 3 or len(points) < window:
        return points.copy()
    k = window // 2
    pad = np.concatenate([np.repeat(points[:1], k, axis=0), points, np.repeat(points[-1:], k, axis=0)])
    ker = np.ones(window) / window
    out = np.stack([np.convolve(pad[:, j], ker, mode="valid") for j in range(3)], axis=1)
    out[0], out[-1] = points[0], points[-1]
    return out


def _first_crossing(xy: np.ndarray) -> tuple[int, int, np.ndarray] | None:
    """First pair of non-adjacent crossing segments (i, j), i < j, of a 2-D polyline
    and the crossing point, or None."""
    a, b = xy[:-1], xy[1:]
    n = len(a)
    if n < 3:
        return None
    d = b - a
    # pairwise segment intersection, vectorised over j for each block of i
    for i0 in range(0, n, 256):
        ai, di = a[i0:i0 + 256, None, :], d[i0:i0 + 256, None, :]
        aj, dj = a[None, :, :], d[None, :, :]
        den = di[..., 0] * dj[..., 1] - di[..., 1] * dj[..., 0]
        ok = np.abs(den) > 1e-12
        den = np.where(ok, den, 1.0)
        r = aj - ai
        t = (r[..., 0] * dj[..., 1] - r[..., 1] * dj[..., 0]) / den
        u = (r[..., 0] * di[..., 1] - r[..., 1] * di[..., 0]) / den
        idx_i = np.arange(i0, min(i0 + 256, n))[:, None]
        idx_j = np.arange(n)[None, :]
        hit = ok & (t > 1e-9) & (t < 1 - 1e-9) & (u > 1e-9) & (u < 1 - 1e-9) & (idx_j > idx_i + 1)
        if hit.any():
            ii, jj = np.argwhere(hit)[0]
            i = int(ii + i0)
            return i, int(jj), a[i] + t[ii, jj] * d[i]
    return None


def remove_loops(curve: np.ndarray, project, max_loops: int = 200) -> np.ndarray:
    """Cut the loops an offset curve forms where it turns tighter than the offset (a
    swallowtail): wherever its projection on the (v1, v2) plane crosses itself, the
    stretch between the two crossing segments is removed (the crossing point is kept,
    at the mean height of the two segments)."""
    cur = np.asarray(curve, dtype=float)
    for _ in range(max_loops):
        xy = project(cur)
        hit = _first_crossing(xy)
        if hit is None:
            break
        i, j, _ = hit
        mid = 0.5 * (0.5 * (cur[i] + cur[i + 1]) + 0.5 * (cur[j] + cur[j + 1]))
        cur = np.concatenate([cur[:i + 1], mid[None], cur[j + 1:]])
    return cur


def plan_propagate_segment(mesh, probe: ProbeSpec, params: PropagateParams, segment_id: int = 0
                           ) -> tuple[SegmentPlan, list[list[Pass]]]:
    """One segment: the plan (boustrophedon from the start edge) and the per-pass
    pieces, all along +v1."""
    params.check()
    d = params.spacing_for(probe)
    v_in, t_in = mesh_arrays(mesh)
    cm = clean_topology(v_in, t_in)
    V, T = cm.vertices, cm.triangles
    axes = scan_axes(V, T, up=params.up)
    loop = outer_loop(V, T, axes.project)
    corners, edges, fallback = find_corners(loop, EdgeFitParams(up=params.up), (), cm.inverse)
    ids = edges.e1 if params.start_edge == "E1" else edges.e2
    side = 1.0 if params.start_edge == "E1" else -1.0
    edge = loop.points[ids]
    if axes.to_local(edge[-1:])[0, 0] < axes.to_local(edge[:1])[0, 0]:
        edge = edge[::-1]
    curve = resample(edge, params.station_mm)
    win = int(round(params.smooth_mm / params.station_mm)) | 1
    curve = smooth(curve, win)
    loc = axes.to_local(V)
    extent_v1 = float(np.ptp(loc[:, 0]))
    extent_v2 = float(np.ptp(loc[:, 1]))
    # extend along the end tangents so that the offsets span the part along v1
    t0 = normalize(curve[1] - curve[0])
    t1 = normalize(curve[-1] - curve[-2])
    ext = np.arange(1, int(math.ceil(0.5 * extent_v1 / params.station_mm)) + 1) * params.station_mm
    curve = np.concatenate([curve[0] - ext[::-1, None] * t0, curve, curve[-1] + ext[:, None] * t1])
    query = SurfaceQuery(V, T, axes.v3, params.normal_radius_mm)
    edge_tree = cKDTree(resample(edge, 0.5))
    w = probe.scan_width
    limit = params.max_passes or int(math.ceil(extent_v2 / w)) + 4
    pieces: list[list[Pass]] = []
    cur = curve
    for k in range(limit):
        dist = 0.5 * w if k == 0 else w
        tang = travel_directions(cur)
        shifted, _, _ = shift_over_surface(query, cur, tang, side, dist, params.step_mm)
        cur = resample(remove_loops(shifted, axes.project), params.station_mm)
        samples = resample(cur, d)
        pc = pieces_from_samples(samples, query, params.min_points)
        if not pc:
            break
        # the front must move away from the start edge: once the offsets have swept
        # over the part (narrower than the next offset), they fold back — stop there
        on = np.concatenate([p.points for p in pc])
        reach = float(np.median(edge_tree.query(on)[0]))
        if reach < (k + 0.5) * w - 0.5 * w:
            break
        pieces.append(pc)
    if params.start_edge == "E2":
        pieces = pieces[::-1]            # pass 1 next to E1, as boustrophedon expects
    passes = boustrophedon(pieces, from_e2=params.start_edge == "E2")
    diag = {
        "method": "propagate",
        "axes": axes.to_dict(),
        "start_edge": params.start_edge,
        "start_edge_points": int(len(ids)),
        "corner_fallback": bool(fallback),
        "n_passes": int(len(pieces)),
        "spacing_mm": d,
        "interval_mm": w,
        "pieces": int(sum(len(p) for p in pieces)),
        "warnings": [] if pieces else ["no pass meets the part"],
    }
    return SegmentPlan(int(segment_id), passes, diag), pieces


def plan_propagate(meshes: Sequence, probe: ProbeSpec | None = None, params: PropagateParams | None = None,
                   timings: dict[str, float] | None = None) -> Plan:
    """Plan every segment (ids = positions in ``meshes``) with the propagation baseline
    and order them to shorten the transit (as :func:`~ndi_studio.edgefit.planner.plan_segments`)."""
    return plan_each(meshes, plan_propagate_segment, probe or ProbeSpec(), params or PropagateParams(), "propagate", timings)
