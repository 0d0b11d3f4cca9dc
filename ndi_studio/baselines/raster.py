"""Baseline [1] of the paper: a plain raster overlaid on the segment.

Units and frames: mm, robot base frame; poses as in ``shared/coverage-model.md``
(origin on the surface, x along the travel, z the surface normal towards the probe).

The method the paper argues against (its reference [1], raster overlay on surfaces
assumed planar): straight passes in the segment's PCA v1–v2 plane (:mod:`.directions`),
along v1, N = ceil(H / w) of them spaced w across the bounding box (height H along
v2), the first w/2 inside its −v2 side (or, optionally, centred on it); each is
sampled every d (≤ b) over the box's length, dropped onto the surface along −v3
(:class:`~.poses.SurfaceQuery`) and clipped to the part (where the ray misses, the
pass stops — at the boundary, found by bisection; a gap splits it). Poses use the planner's rule (x from the neighbours,
z the smoothed surface normal). Nothing is trimmed for the water column: that is
what the baseline does not know about, and where it loses coverage (edges, rounded
ends, tapers). Passes run boustrophedon, segments ordered as by the edge-fit planner
(:mod:`.ordering`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

from ..surface.boundary import clean_topology
from ..surface.directions import scan_axes
from ..surface.ordering import boustrophedon, plan_each
from ..edgefit.pass_count import pass_count
from ..surface.poses import SurfaceQuery, pose_frames
from ..geometry import matrix_to_quat, true_runs
from ..surface.topology import mesh_arrays
from ..types import Pass, Plan, ProbeSpec, SegmentPlan


@dataclass(frozen=True)
class RasterParams:
    """spacing: d along the passes (None: the probe breadth; at most the breadth);
    centred: centre the N lines on the bounding box (default: the first w/2 inside
    its −v2 side, then every w — the textbook raster);
    min_points: shorter clipped pieces are dropped; normal_radius_mm: normal smoothing
    (as the edge-fit planner); up: the probe side."""

    spacing: float | None = None
    centred: bool = False
    min_points: int = 2
    normal_radius_mm: float = 2.5
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def spacing_for(self, probe: ProbeSpec) -> float:
        return probe.point_spacing(self.spacing)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["up"] = list(self.up)
        return d


def _clip_point(query: SurfaceQuery, inside: np.ndarray, outside: np.ndarray, iters: int = 30) -> np.ndarray:
    """The last point on the segment inside → outside (3,) whose ray still hits the
    part (bisection on the ray casts; to ~1e-8 of the segment length)."""
    a, b = np.asarray(inside, dtype=float), np.asarray(outside, dtype=float)
    for _ in range(iters):
        m = 0.5 * (a + b)
        if query.cast_down(m[None])[2][0]:
            a = m
        else:
            b = m
    return a


def pieces_from_samples(points: np.ndarray, query: SurfaceQuery, min_points: int) -> list[Pass]:
    """Sample points (M, 3) of one pass (in travel order) dropped onto the surface and
    clipped to the part: each run of hits is extended to where the line leaves the
    part (bisection between the last hit and the first miss), then its pieces become
    passes with poses."""
    points = np.asarray(points, dtype=float)
    _, _, hit = query.cast_down(points)
    out = []
    for a, b in true_runs(hit):
        line = [points[a:b]]
        if a > 0:
            line.insert(0, _clip_point(query, points[a], points[a - 1])[None])
        if b < len(points):
            line.append(_clip_point(query, points[b - 1], points[b])[None])
        base = np.concatenate(line)
        keep = np.concatenate([[True], np.linalg.norm(np.diff(base, axis=0), axis=1) > 1e-6])
        base = base[keep]
        hp, nrm, ok = query.project(base)
        hp, nrm = hp[ok], nrm[ok]
        if len(hp) < min_points:
            continue
        out.append(Pass(hp, matrix_to_quat(pose_frames(hp, nrm)), np.ones(len(hp), dtype=bool)))
    return out


def plan_raster_segment(mesh, probe: ProbeSpec, params: RasterParams, segment_id: int = 0
                        ) -> tuple[SegmentPlan, list[list[Pass]]]:
    """One segment: the plan (passes boustrophedon from the −v2 side) and the per-line
    pieces, all along +v1."""
    d = params.spacing_for(probe)
    v_in, t_in = mesh_arrays(mesh)
    cm = clean_topology(v_in, t_in)
    V, T = cm.vertices, cm.triangles
    axes = scan_axes(V, T, up=params.up)
    loc = axes.to_local(V)
    u0, u1 = float(loc[:, 0].min()), float(loc[:, 0].max())
    w0, w1 = float(loc[:, 1].min()), float(loc[:, 1].max())
    w = probe.scan_width
    n = pass_count(w1 - w0, w)
    if params.centred:
        offs = 0.5 * (w0 + w1) + (np.arange(n) - 0.5 * (n - 1)) * w
    else:
        offs = w0 + 0.5 * w + np.arange(n) * w
    m = max(2, int(math.ceil((u1 - u0) / d)) + 1)
    u = np.linspace(u0, u1, m)
    query = SurfaceQuery(V, T, axes.v3, params.normal_radius_mm)
    pieces: list[list[Pass]] = []
    for v in offs:
        base = axes.origin + u[:, None] * axes.v1 + v * axes.v2
        pieces.append(pieces_from_samples(base, query, params.min_points))
    passes = boustrophedon(pieces)
    diag = {
        "method": "raster",
        "axes": axes.to_dict(),
        "n_passes": int(n),
        "bbox_local_mm": {"v1": [u0, u1], "v2": [w0, w1]},
        "line_offsets_v2_mm": [float(x) for x in offs],
        "spacing_mm": d,
        "pieces": int(sum(len(p) for p in pieces)),
        "empty_lines": [int(i) for i, p in enumerate(pieces) if not p],
        "warnings": [],
    }
    return SegmentPlan(int(segment_id), passes, diag), pieces


def plan_raster(meshes: Sequence, probe: ProbeSpec | None = None, params: RasterParams | None = None,
                timings: dict[str, float] | None = None) -> Plan:
    """Plan every segment (ids = positions in ``meshes``) with the raster baseline and
    order them to shorten the transit (as :func:`~ndi_studio.edgefit.planner.plan_segments`)."""
    return plan_each(meshes, plan_raster_segment, probe or ProbeSpec(), params or RasterParams(), "raster", timings)
