"""The scan map of a segment (paper Sec. IV): which vertices the pass points inspect.

Units and frames: mm, the robot base frame. A pass point's pose has its origin on the
surface, x along the travel, z the surface normal towards the probe, y = z × x.

As in the paper, a k-d tree (scipy ``cKDTree``) is built over the segment's vertices.
Each pass point's footprint is the probe's w × b rectangle in its pose (|x| ≤ b/2,
stretched to half-way to a neighbour where the points are further apart than b;
|y| ≤ w/2; |z| ≤ 4 mm, the coverage model's box), and it marks the vertices inside
whose (area-weighted, undirected) normal is within 20° of the probe axis. The
footprint is cut into three pieces along the travel and the coverage model's
water-column test (:func:`~ndi_studio.coverage.column_holds`, when a judge surface is
given) is made at each piece's centre; a piece where it fails marks nothing. A point
contributes only if it scans and lies on an inspecting move
(a neighbour scans too). The map counts, per vertex, how many *different* passes mark
it: 0 red (unscanned), 1 green, 2+ blue. Vertex weights are a third of the adjacent
triangle areas (mm²), so red area is comparable with the judge's figures.

Queries are batched (one ball query per chunk of points, box tests vectorised);
:meth:`ScanMap.update_pass` recomputes only the points whose pose changed.

This is the fast inner loop of the refinement; whether a plan covers the surface is
decided by the coverage judge (:mod:`ndi_studio.coverage`, :mod:`.pass_atlas`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..coverage import ModelConstants, SurfaceModel, column_holds
from ..coverage.surface import flatten_rows
from ..surface.poses import SurfaceQuery
from ..types import Pass, ProbeSpec

RED, GREEN, BLUE = (0.86, 0.13, 0.13), (0.16, 0.66, 0.27), (0.16, 0.38, 0.86)
_EPS = 1e-6


def _union_ids(arrays, n: int) -> np.ndarray:
    """Sorted unique ids (int64) of a list of id arrays into range(n): a mask, not a sort."""
    m = np.zeros(n, dtype=bool)
    for a in arrays:
        m[a] = True
    return np.flatnonzero(m).astype(np.int64, copy=False)


def half_lengths(points: np.ndarray, breadth: float) -> tuple[np.ndarray, np.ndarray]:
    """(N,), (N,): extent of each point's footprint behind and ahead of it along the
    travel, mm: b/2, or half the distance to the neighbour where that is larger."""
    n = len(points)
    back = np.full(n, 0.5 * breadth)
    ahead = np.full(n, 0.5 * breadth)
    if n > 1:
        gap = np.linalg.norm(np.diff(points, axis=0), axis=1)
        ahead[:-1] = np.maximum(ahead[:-1], 0.5 * gap)
        back[1:] = np.maximum(back[1:], 0.5 * gap)
    return back, ahead


def footprint_members(tree: cKDTree, targets: np.ndarray, target_normals: np.ndarray, points: np.ndarray,
                      rotations: np.ndarray, probe: ProbeSpec, back: np.ndarray, ahead: np.ndarray,
                      constants: ModelConstants | None = None, chunk: int = 512, with_x: bool = False):
    """Pairs (point index, target index), sorted, of targets (K, 3) inside each point's
    footprint box (−back ≤ x ≤ ahead, |y| ≤ w/2, |z| ≤ 4 mm in its pose frame) whose
    normal is within the inspection angle of the pose z (undirected); with ``with_x``
    also each pair's x in the pose frame, mm."""
    c = constants or ModelConstants()
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    owners, members, xs = [], [], []
    if len(points) == 0 or len(targets) == 0:
        e = np.zeros(0, np.int64)
        return (e, e, np.zeros(0)) if with_x else (e, e)
    hy, hz = 0.5 * probe.scan_width + _EPS, c.box_half_height_mm + _EPS
    cos_min = math.cos(math.radians(c.inspect_angle_deg)) - 1e-12
    for s in range(0, len(points), chunk):
        P, R = points[s:s + chunk], rotations[s:s + chunk]
        hb, ha = back[s:s + chunk] + _EPS, ahead[s:s + chunk] + _EPS
        # each half of the box (y ≥ 0, y < 0) lies within one ball about its own centre,
        # (x, ±w/4, 0): two such balls hold ~30 % fewer candidates than one about the pose
        radius = np.sqrt(np.maximum(hb, ha) ** 2 + 0.25 * hy * hy + hz * hz) + _EPS
        workers = -1 if len(P) >= 256 else 1      # threads pay off only for big batches
        for side in (1.0, -1.0):
            centres = P + (side * 0.5 * hy) * R[:, :, 1]
            own, mem = flatten_rows(tree.query_ball_point(centres, radius, workers=workers, return_sorted=True))
            if len(mem) == 0:
                continue
            d = targets[mem] - P[own]
            # Rᵀ d per pair, written out per component (no (n, 3, 3) gather of the frames)
            loc = np.empty_like(d)
            for i in range(3):
                loc[:, i] = R[own, 0, i] * d[:, 0] + R[own, 1, i] * d[:, 1] + R[own, 2, i] * d[:, 2]
            half = loc[:, 1] >= 0.0 if side > 0 else loc[:, 1] < 0.0
            ok = half & (loc[:, 0] >= -hb[own]) & (loc[:, 0] <= ha[own]) & (np.abs(loc[:, 1]) <= hy) & \
                (np.abs(loc[:, 2]) <= hz)
            cosang = np.einsum("ij,ij->i", target_normals[mem[ok]], R[own[ok], :, 2])
            if c.two_sided:
                cosang = np.abs(cosang)
            sel = np.flatnonzero(ok)[cosang >= cos_min]
            owners.append(own[sel] + s)
            members.append(mem[sel])
            xs.append(loc[sel, 0])
    own = np.concatenate(owners) if owners else np.zeros(0, np.int64)
    mem = np.concatenate(members) if members else np.zeros(0, np.int64)
    order = np.lexsort((mem, own))
    if with_x:
        x = np.concatenate(xs) if xs else np.zeros(0)
        return own[order], mem[order], x[order]
    return own[order], mem[order]


@dataclass
class Proposal:
    """Pass ``k`` replaced by ``new_pass``: its per-point footprints, the vertices each
    point inspects, water-column flags and the vertex ids the pass would mark."""

    k: int
    new_pass: Pass
    footprints: list
    marks: list
    holds: np.ndarray
    union: np.ndarray


class ScanMap:
    """Per-vertex scan map of one segment for a list of passes (see the module docstring).

    ``surface``: the segment's :class:`SurfaceQuery` (vertices, oriented vertex
    normals); ``judge_surface``: the judge's :class:`SurfaceModel` of the same mesh for
    the water-column test at each point (None: no test).
    Attributes: vertices (V, 3), normals (V, 3), areas (V,) mm², counts (V,) int32.
    """

    def __init__(self, surface: SurfaceQuery, probe: ProbeSpec, judge_surface: SurfaceModel | None = None,
                 constants: ModelConstants | None = None, pieces: int = 3):
        self.probe = probe
        self.pieces = max(1, int(pieces))
        self.constants = constants or ModelConstants()
        self.judge_surface = judge_surface
        self.vertices = surface.vertices
        self.normals = surface.vertex_normals
        t = surface.triangles
        self.areas = np.zeros(len(self.vertices))
        for k in range(3):
            self.areas += np.bincount(t[:, k], weights=surface.face_areas / 3.0, minlength=len(self.vertices))
        self.tree = cKDTree(self.vertices)
        self.counts = np.zeros(len(self.vertices), dtype=np.int32)
        self.passes: list[Pass] = []
        self.footprints: list[list[np.ndarray]] = []   # per pass, per point: vertex ids in the box
        self.marks: list[list[np.ndarray]] = []        # per pass, per point: those it inspects
        self.holds: list[np.ndarray] = []               # per pass (N,) bool: the column holds somewhere
        self._union: list[np.ndarray] = []              # per pass: vertex ids it marks
        self.points_evaluated = 0

    # ------------------------------------------------------------------ building
    def _point_footprints(self, p: Pass, idx: np.ndarray):
        """Footprint vertex ids, the ids inspected and water-column flags of points
        ``idx`` of pass ``p``. The footprint is cut into ``pieces`` along the travel;
        the column is tested at each piece's centre (the pose shifted along x) and a
        piece inspects only where it holds — closer to the judge's sweep, which tests
        every millimetre, than one test per point."""
        self.points_evaluated += len(idx)
        if len(idx) == 0:
            return [], [], np.zeros(0, dtype=bool)
        back, ahead = half_lengths(p.points, self.probe.breadth)
        back, ahead = back[idx], ahead[idx]
        rot = p.rotations()[idx]
        pts = p.points[idx]
        own, mem, x = footprint_members(self.tree, self.vertices, self.normals, pts, rot, self.probe,
                                        back, ahead, self.constants, with_x=True)
        span = back + ahead
        # pieces along the footprint, at most one per third of the breadth of travel
        # between points: dense points (d ≤ b/3) need one column test each
        gap = np.diff(p.points, axis=0)
        d_med = float(np.median(np.linalg.norm(gap, axis=1))) if len(gap) else self.probe.breadth
        K = int(max(1, min(self.pieces, round(3.0 * d_med / self.probe.breadth))))
        if self.judge_surface is not None:
            frac = (np.arange(K) + 0.5) / K
            off = -back[:, None] + frac[None, :] * span[:, None]              # (n, K) along x
            centres = pts[:, None, :] + off[:, :, None] * rot[:, None, :, 0]
            rk = np.repeat(rot, K, axis=0)
            hold = column_holds(self.judge_surface, centres.reshape(-1, 3), rk, self.probe,
                                self.constants).holds.reshape(-1, K)
        else:
            hold = np.ones((len(idx), K), dtype=bool)
        piece = np.clip(np.floor((x + back[own]) / np.maximum(span[own], 1e-12) * K), 0, K - 1).astype(np.int64)
        keep = hold[own, piece]
        cuts = np.searchsorted(own, np.arange(1, len(idx)))
        fps = np.split(mem, cuts)
        marks = np.split(mem[keep], np.searchsorted(own[keep], np.arange(1, len(idx))))
        return fps, marks, hold.any(axis=1)

    @staticmethod
    def active_points(scan: np.ndarray) -> np.ndarray:
        """(N,) bool: points that scan and lie on an inspecting move."""
        s = np.asarray(scan, dtype=bool)
        if len(s) < 2:
            return np.zeros(len(s), dtype=bool)
        on_move = np.zeros(len(s), dtype=bool)
        mv = s[:-1] & s[1:]
        on_move[:-1] |= mv
        on_move[1:] |= mv
        return on_move

    def _pass_union(self, k: int, scan: np.ndarray | None = None) -> np.ndarray:
        s = self.passes[k].scan if scan is None else scan
        act = np.flatnonzero(self.active_points(s))
        if len(act) == 0:
            return np.zeros(0, dtype=np.int64)
        return _union_ids([self.marks[k][i] for i in act], len(self.vertices))

    def set_passes(self, passes: list[Pass]) -> None:
        """Compute the map for ``passes`` from scratch."""
        self.passes = [p.copy() for p in passes]
        self.footprints, self.marks, self.holds, self._union = [], [], [], []
        self.counts[:] = 0
        for k, p in enumerate(self.passes):
            fps, marks, hold = self._point_footprints(p, np.arange(len(p)))
            self.footprints.append(fps)
            self.marks.append(marks)
            self.holds.append(hold)
            self._union.append(np.zeros(0, dtype=np.int64))
            self._refresh_union(k)

    def _refresh_union(self, k: int) -> None:
        old = self._union[k]
        new = self._pass_union(k)
        self.counts[old] -= 1      # ids are unique within a pass
        self.counts[new] += 1
        self._union[k] = new

    def propose(self, k: int, p: Pass, changed: np.ndarray | None = None,
                base: "Proposal | None" = None) -> "Proposal":
        """Footprints of pass ``k`` replaced by ``p`` (same number of points), without
        changing the map. Only the ``changed`` points are recomputed (default: those
        whose pose differs from the current pass — or from ``base``, an earlier
        proposal for the same pass whose footprints are reused — and their neighbours,
        whose footprint length may change)."""
        ref = base.new_pass if base is not None else self.passes[k]
        if len(p) != len(ref):
            raise ValueError("a pass keeps its number of points; use set_passes to change it")
        if changed is None:
            moved = np.any(p.points != ref.points, axis=1) | np.any(p.quats != ref.quats, axis=1)
            changed = moved.copy()
            changed[1:] |= moved[:-1]
            changed[:-1] |= moved[1:]
        idx = np.flatnonzero(changed)
        src_fps = base.footprints if base is not None else self.footprints[k]
        src_marks = base.marks if base is not None else self.marks[k]
        fps = list(src_fps)
        marks = list(src_marks)
        hold = (base.holds if base is not None else self.holds[k]).copy()
        if len(idx):
            new_fps, new_marks, new_hold = self._point_footprints(p, idx)
            for i, f, mk in zip(idx, new_fps, new_marks):
                fps[i] = f
                marks[i] = mk
            hold[idx] = new_hold
        act = np.flatnonzero(self.active_points(p.scan))
        union = _union_ids([marks[i] for i in act], len(self.vertices)) if len(act) else np.zeros(0, dtype=np.int64)
        return Proposal(k, p.copy(), fps, marks, hold, union)

    def gain(self, prop: "Proposal") -> float:
        """Red area (mm²) the proposal would cover minus the area it would leave red."""
        old = self._union[prop.k]
        newly = prop.union[self.counts[prop.union] == 0]
        only_old = old[self.counts[old] == 1]
        lost = np.setdiff1d(only_old, prop.union, assume_unique=True)
        return float(self.areas[newly].sum() - self.areas[lost].sum())

    def commit(self, prop: "Proposal") -> None:
        """Apply a proposal to the map."""
        k = prop.k
        self.passes[k] = prop.new_pass
        self.footprints[k] = prop.footprints
        self.marks[k] = prop.marks
        self.holds[k] = prop.holds
        self.counts[self._union[k]] -= 1
        self.counts[prop.union] += 1
        self._union[k] = prop.union

    def update_pass(self, k: int, p: Pass, changed: np.ndarray | None = None) -> None:
        """Replace pass ``k`` by ``p``, recomputing only the changed points (see
        :meth:`propose`), and update the counts."""
        self.commit(self.propose(k, p, changed))

    def set_scan(self, k: int, scan: np.ndarray) -> None:
        """Change the scan flags of pass ``k`` (no footprint is recomputed)."""
        p = self.passes[k]
        self.passes[k] = p.like(p.points, p.quats, np.asarray(scan, dtype=bool).copy())
        self._refresh_union(k)

    # ------------------------------------------------------------------ reading
    def pass_union(self, k: int) -> np.ndarray:
        """Vertex ids that pass ``k`` marks."""
        return self._union[k]

    @property
    def red(self) -> np.ndarray:
        """(V,) bool: vertices no pass marks."""
        return self.counts == 0

    def red_area(self) -> float:
        return float(self.areas[self.counts == 0].sum())

    def colors(self) -> np.ndarray:
        """(V, 3) RGB: red unscanned, green one pass, blue two or more."""
        c = np.empty((len(self.counts), 3))
        c[:] = RED
        c[self.counts == 1] = GREEN
        c[self.counts >= 2] = BLUE
        return c

    def summary(self) -> dict:
        A = float(self.areas.sum())
        return {
            "vertices": int(len(self.vertices)),
            "red_area_mm2": round(self.red_area(), 3),
            "green_area_mm2": round(float(self.areas[self.counts == 1].sum()), 3),
            "blue_area_mm2": round(float(self.areas[self.counts >= 2].sum()), 3),
            "red_fraction": round(self.red_area() / A, 6) if A > 0 else 0.0,
        }
