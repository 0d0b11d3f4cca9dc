"""Headland passes along a segment's end edges (beyond the paper).

Units and frames: mm, robot base frame; poses as in ``shared/coverage-model.md``.

The paper's passes run along v1 between the two primary edges E1 and E2 and stop
where their footprint reaches the *end edges* (the outline between E1 and E2 at
either end of the part). A pass end cannot hang over an edge — a footprint row off
the part loses the water column — so the strip the pass ends leave along an end edge
is as wide as the gap between the scanned and the true outline, and only a pass
*along* the end edge can reach it (its footprint's side may hang over by up to 5 %
of its area). Closing those slivers with supplementary passes afterwards re-scans
most of what the pass ends already scanned.

So, as agricultural coverage planners do with headlands (Fields2Cover's
``headlands`` step), the end edges get passes of their own, planned first:

1. :func:`end_edges` — the loop stretches between E1 and E2 (corners included);
   those shorter than ``min_edge_mm`` get no headland (a rounded end split at its
   v1 extreme has none), nor do stretches along a neighbouring segment (a seam).
2. :func:`headland_pass` — the end edge shifted inwards over the surface by
   w/2 − ``overhang_mm``, smoothed by a Bézier fit (the same fit as the primary
   edges), sampled every d on the surface with the planner's pose rule, and kept
   where the water column holds.
3. :func:`trim_to_cover` with a :class:`StripCover` — a pass end gives way while
   the back edge of its footprint lies inside the strips other passes sweep (less
   ``overlap_mm``, off-part points not counted); the new end is found by bisection
   between two pass points, so it gives way continuously, not by whole steps. The
   headlands give way to the two edge passes (an edge pass runs into its corner and
   covers the corner of the long edge's band; in practice a headland keeps its ends
   where only it reaches the end edge's sliver, so the corners are scanned twice),
   and every pass between the edge passes gives way to the edge passes and headlands.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..errors import NdiError
from ..geometry import boundary_edges, matrix_to_quat, normalize, quat_to_matrix, resample, true_runs
from ..types import Pass, ProbeSpec
from . import bezier as bz
from .pass_sampling import ColumnTest
from .passes import shift_over_surface
from ..surface.poses import SurfaceQuery, pose_frames


@dataclass(frozen=True)
class HeadlandParams:
    """enabled: plan headlands; overhang_mm: the headland footprint's side reaches this
    far past the scanned end edge (the scanned outline lies a fraction of a point
    spacing inside the true one; ≤ 1.6 mm keeps 95 % of a 32 mm footprint on the
    part); overlap_mm: a pass running into a headland overlaps its footprint by this
    much; min_edge_mm: end edges shorter than this get none (None: 3 w — where it meets
    the edge passes a headland scans a w × w square twice, whatever its length, so it
    pays only where it spans several passes)."""

    enabled: bool = True
    overhang_mm: float = 0.5
    overlap_mm: float = 1.0
    min_edge_mm: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)

    def check(self, probe: ProbeSpec) -> None:
        for name in ("overhang_mm", "overlap_mm"):
            v = getattr(self, name)
            if not (0 <= v < 0.5 * probe.scan_width and math.isfinite(v)):
                raise NdiError(f"headland parameter {name} must be in [0, w/2) mm, got {v}", "use the default")
        if self.min_edge_mm is not None and not (self.min_edge_mm >= 0 and math.isfinite(self.min_edge_mm)):
            raise NdiError(f"headland parameter min_edge_mm must be zero or positive, got {self.min_edge_mm}",
                           "use the default (None: three scan widths)")


def end_edges(loop_points: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> list[np.ndarray]:
    """The loop stretches (M_k, 3) that belong to neither primary edge, each with the
    corner points on both sides, in loop order."""
    n = len(loop_points)
    used = np.zeros(n, dtype=bool)
    used[np.asarray(e1, dtype=np.int64) % n] = True
    used[np.asarray(e2, dtype=np.int64) % n] = True
    if used.all() or not used.any():
        return []
    start = int(np.flatnonzero(used)[0])
    order = (start + np.arange(n)) % n            # begins on a used position: runs do not wrap
    free = ~used[order]
    out = []
    for a, b in true_runs(free):
        idx = order[np.arange(a - 1, b + 1) % n]  # with the corner on either side
        out.append(loop_points[idx])
    return out


def boundary_points(mesh) -> np.ndarray:
    """(B, 3) the vertices on a mesh's boundary (edges used by one triangle), mm."""
    v = np.asarray(mesh.vertices, dtype=float)
    e = boundary_edges(np.asarray(mesh.triangles))
    return v[np.unique(e)] if len(e) else np.zeros((0, 3))


def off_seams(edge: np.ndarray, seams: np.ndarray | None, tol_mm: float = 1.0) -> list[np.ndarray]:
    """The stretches of an end edge (M, 3) that are the part's edge: away (> tol_mm)
    from ``seams`` (the neighbouring segments' boundary points), where the
    neighbour's passes take over and a headland would only scan twice."""
    if seams is None or len(seams) == 0:
        return [edge]
    d, _ = cKDTree(seams).query(edge, workers=-1)
    return [edge[a:b] for a, b in true_runs(d > tol_mm, 2)]


def headland_pass(edge: np.ndarray, surface: SurfaceQuery, column: ColumnTest, probe: ProbeSpec,
                  spacing: float, params: HeadlandParams) -> Pass | None:
    """The headland along one end edge (M, 3): see the module docstring. None where the
    edge is too short or no footprint along it holds the water column."""
    length = float(np.linalg.norm(np.diff(edge, axis=0), axis=1).sum())
    if length < (params.min_edge_mm if params.min_edge_mm is not None else 3.0 * probe.scan_width) or len(edge) < 3:
        return None
    pts = resample(edge, 1.0)
    tan = np.gradient(pts, axis=0)
    shift = 0.5 * probe.scan_width - params.overhang_mm
    best = None
    for side in (1.0, -1.0):  # inwards is the side whose walk stays on the surface
        sh, got, clean = shift_over_surface(surface, pts, tan, side, shift, 0.5)
        score = float(np.mean(clean & (got >= shift - 1e-6)))
        if best is None or score > best[0]:
            best = (score, sh)
    if best[0] < 0.5:
        return None
    sh = best[1]
    chord = sh[-1] - sh[0]
    fit = bz.fit_bezier_auto(sh, (3, 4, 5), rms_target_mm=0.2, forward=normalize(chord), min_forward=0.0)
    table = bz.arc_length_table(fit.ctrl)
    s = np.linspace(0.0, table.total, max(2, int(math.ceil(table.total / spacing)) + 1))
    hp, nrm, hit = surface.project(bz.evaluate(fit.ctrl, bz.t_at_arc_length(fit.ctrl, s, table)))
    hp, nrm = hp[hit], nrm[hit]
    if len(hp) < 2:
        return None
    rot = pose_frames(hp, nrm)
    ok = column.holds(hp, rot)
    # the longest run of holding positions
    runs = true_runs(ok)
    if not runs:
        return None
    a, b = max(runs, key=lambda r: (r[1] - r[0], -r[0]))
    if b - a < 2:
        return None
    hp, nrm = hp[a:b], nrm[a:b]
    rot = pose_frames(hp, nrm)
    if not column.holds(hp[[0, -1]], rot[[0, -1]]).all():   # the ends, with their new neighbours
        return None
    return Pass(hp, matrix_to_quat(rot), np.ones(len(hp), dtype=bool))


class StripCover:
    """The strips the footprints of some passes sweep (w − 2·margin wide, reaching
    b/2 − margin past each pass end, ±4 mm along the probe axis), as a point test: the
    centre lines densified every 0.5 mm in a k-d tree with their tangents and pose
    axes (a point is measured in the footprint frame of a nearby line sample)."""

    def __init__(self, passes: list[Pass], probe: ProbeSpec, margin: float):
        self.half_w = 0.5 * probe.scan_width - margin
        self.half_b = 0.5 * probe.breadth - margin
        self.band = 4.0                        # the footprint's ±4 mm along its axis
        lines, tans, nrms, ends = [], [], [], []
        for p in passes:
            if len(p) < 2:
                continue
            line = resample(p.points, 0.5)
            if len(line) < 2:
                continue
            t = normalize(np.gradient(line, axis=0))
            # the pose z axis of the nearest pass point, made normal to the line
            z = quat_to_matrix(p.quats)[:, :, 2]
            j = cKDTree(p.points).query(line)[1]
            n = normalize(z[j] - np.einsum("ij,ij->i", z[j], t)[:, None] * t)
            e = np.zeros(len(line), dtype=np.int8)
            e[0], e[-1] = -1, 1                    # beyond the start / the end
            lines.append(line)
            tans.append(t)
            nrms.append(n)
            ends.append(e)
        self.empty = not lines
        if not self.empty:
            self.line = np.concatenate(lines)
            self.tan = np.concatenate(tans)
            self.nrm = np.concatenate(nrms)
            self.lat = normalize(np.cross(self.nrm, self.tan))
            self.end = np.concatenate(ends)
            self.tree = cKDTree(self.line)

    def covered(self, q: np.ndarray) -> np.ndarray:
        """(Q,) bool: the points (Q, 3) lie inside one of the strips."""
        q = np.asarray(q, dtype=float).reshape(-1, 3)
        if self.empty or len(q) == 0:
            return np.zeros(len(q), dtype=bool)
        k = int(min(8, len(self.line)))
        _, j = self.tree.query(q, k=k, workers=-1)
        j = np.asarray(j).reshape(len(q), k)
        rel = q[:, None, :] - self.line[j]                      # (Q, k, 3)
        # in the footprint frame of the nearest line sample: along, across, along the axis
        along = np.einsum("qkd,qkd->qk", rel, self.tan[j])
        lateral = np.abs(np.einsum("qkd,qkd->qk", rel, self.lat[j]))
        height = np.abs(np.einsum("qkd,qkd->qk", rel, self.nrm[j]))
        end = self.end[j]
        past = np.where(end == 1, along, np.where(end == -1, -along, 0.0))   # beyond a pass end
        ok = (lateral <= self.half_w) & (past <= self.half_b) & (height <= self.band)
        # an interior sample is the nearest only if the point is beside it, not past it
        ok &= (end != 0) | (np.abs(along) <= 0.5)
        return ok.any(axis=1)


def _back_edge(points: np.ndarray, tangents: np.ndarray, normals: np.ndarray, probe: ProbeSpec,
               side_mm: float = 1.0) -> np.ndarray:
    """(P, 5, 3): five points across each footprint's back edge (the side it comes
    from), the outer two ``side_mm`` in from its sides (the strip a footprint may hang
    over an edge by)."""
    t = normalize(tangents)
    lat = normalize(np.cross(normals, t))
    s = np.array([-1.0, -0.5, 0.0, 0.5, 1.0]) * (0.5 * probe.scan_width - side_mm)
    return points[:, None, :] - 0.5 * probe.breadth * t[:, None, :] + s[None, :, None] * lat[:, None, :]


def trim_to_cover(p: Pass, cover: StripCover, surface: SurfaceQuery, column: ColumnTest,
                  probe: ProbeSpec, iters: int = 10) -> Pass | None:
    """``p`` with each end shortened for as long as its footprint's back edge stays in
    ``cover`` (the strips of the passes it gives way to), the new end placed by
    bisection between two pass points; None if the whole pass lies in the cover. An
    end whose new pose would not hold the water column is left as it was."""
    if cover.empty or len(p) < 2:
        return p
    pts = p.points
    changed = False

    def back_covered(q: np.ndarray, t: np.ndarray) -> np.ndarray:
        hp, nrm, hit = surface.project(q)
        nrm = np.where(hit[:, None], nrm, surface.v3[None, :])
        be = _back_edge(q, t, nrm, probe).reshape(-1, 3)
        off = ~surface.cast_down(be)[2]         # off the part: nothing there to cover
        return (cover.covered(be) | off).reshape(len(q), 5).all(axis=1)

    reach = probe.scan_width + probe.breadth
    for _ in range(2):                          # the start, then (reversed) the end
        tan = np.gradient(pts, axis=0)
        inside = back_covered(pts, tan)
        if inside.all():
            return None
        # the first run of covered points near the end (the very first may not be: the
        # cover's margin is kept on its far side, and so also on the part's edge)
        from_end = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        cand = np.flatnonzero(inside & (from_end <= reach))
        k = 0
        if len(cand):
            k = int(cand[0])
            while k < len(pts) and inside[k]:
                k += 1                          # the first point after it that must scan
            if k == len(pts):
                return None
        if k > 0:
            a, b = 0.0, 1.0                     # along pts[k-1] → pts[k]: covered at a, not at b
            seg = pts[k] - pts[k - 1]
            tk = tan[k - 1:k]
            for _i in range(iters):
                m = 0.5 * (a + b)
                if back_covered(pts[k - 1:k] + m * seg, tk)[0]:
                    a = m
                else:
                    b = m
            q = pts[k - 1] + a * seg
            hp, nrm, hit = surface.project(q[None])
            if hit[0]:
                new = np.vstack([hp, pts[k:]]) if np.linalg.norm(hp[0] - pts[k]) > 0.5 else \
                    np.vstack([hp, pts[k + 1:]])
                if len(new) >= 2:
                    _, nn, hh = surface.project(new[:2])
                    if hh.all() and column.holds(new[:1], pose_frames(new[:2], nn)[:1]).all():
                        pts, changed = new, True
        pts = pts[::-1]
    if not changed:
        return p
    hp, nrm, hit = surface.project(pts)
    if not hit.all() or len(pts) < 2:
        return p
    rot = pose_frames(hp, nrm)
    return Pass(hp, matrix_to_quat(rot), np.ones(len(hp), dtype=bool))
