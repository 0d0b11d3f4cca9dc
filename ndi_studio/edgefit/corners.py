"""Corners of a segment's boundary loop (paper Sec. III-C, eq. 3).

Units and frames: the loop is projected onto the (v1, v2) plane (eq. 3, mm); windows
and distances are millimetres of arc length along the loop; turning angles degrees.

At every loop vertex the turning angle is measured between the chords to the points
one window *in millimetres* behind and ahead along the loop (not a number of
vertices: scan noise at the scale of the triangles does not fire it, and the answer
does not depend on the vertex density). Candidates are local maxima of |turn| over
±window that turn by at least ``min_turn_deg``; a rounded corner's plateau of equal
turn is reduced to its middle. The paper's |dot product| near 0 is a 90° turn; the
turning angle also finds corners that are not right angles.

An operator can override the corners (vertex ids of the segment mesh, or points in
the base frame snapped to the nearest loop vertex). Where no clear corners exist, the
caller splits the loop at its extremes along v1 (:func:`extreme_split`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..errors import NdiError


@dataclass
class Corners:
    """index (K,) positions in the loop, ascending; turn_deg (K,) signed turning angle
    there (positive = convex for a counter-clockwise loop); source: "detected",
    "override", "extremes" or "detected+extremes"; warnings; smooth: the positions
    among ``index`` that are v1 extremes of a fallback split, not corners."""

    index: np.ndarray
    turn_deg: np.ndarray
    source: str
    warnings: list[str] = field(default_factory=list)
    smooth: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


def _periodic_interp(s_query: np.ndarray, s: np.ndarray, xy: np.ndarray, perimeter: float) -> np.ndarray:
    sq = np.mod(s_query, perimeter)
    sp = np.concatenate([s, [perimeter]])
    xyp = np.vstack([xy, xy[:1]])
    return np.stack([np.interp(sq, sp, xyp[:, 0]), np.interp(sq, sp, xyp[:, 1])], axis=1)


def loop_arclength(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """(L,) arc length of each vertex from the first along the closed 2-D loop, and the
    perimeter, mm."""
    seg = np.linalg.norm(np.diff(np.vstack([xy, xy[:1]]), axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg[:-1])]), float(seg.sum())


def turning_angles(xy: np.ndarray, window_mm: float) -> np.ndarray:
    """(L,) signed turning angle (rad) at every vertex of the closed loop, between the
    chord from the point ``window_mm`` behind to the vertex and the chord from the
    vertex to the point ``window_mm`` ahead (arc length along the loop)."""
    s, per = loop_arclength(xy)
    w = min(float(window_mm), per / 6.0)
    back = _periodic_interp(s - w, s, xy, per)
    ahead = _periodic_interp(s + w, s, xy, per)
    a = xy - back
    b = ahead - xy
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dot = np.sum(a * b, axis=1)
    return np.arctan2(cross, dot)


def detect_corners(xy: np.ndarray, window_mm: float, min_turn_deg: float) -> Corners:
    """Corner candidates: local maxima of |turn| over ±window with |turn| ≥ the
    threshold, sharpest first when two fall within one window; returned in loop order."""
    L = len(xy)
    turn = turning_angles(xy, window_mm)
    mag = np.abs(turn)
    s, per = loop_arclength(xy)
    w = min(float(window_mm), per / 6.0)
    thr = math.radians(min_turn_deg)
    above = mag >= thr
    if not above.any():
        return Corners(np.zeros(0, np.int64), np.zeros(0), "detected")
    # runs: contiguous stretches of the loop above the threshold, turning one way
    sign = np.sign(turn)
    picked: list[int] = []
    # walk runs starting just after a vertex that is below threshold (or anywhere if all above)
    start = int(np.flatnonzero(~above)[0]) if (~above).any() else 0
    order = (start + np.arange(L)) % L
    runs: list[list[int]] = []
    cur: list[int] = []
    for i in order:
        if above[i] and (not cur or sign[i] == sign[cur[-1]]):
            cur.append(int(i))
        else:
            if cur:
                runs.append(cur)
            cur = [int(i)] if above[i] else []
    if cur:
        runs.append(cur)
    for run in runs:
        r = np.array(run)
        peak = float(mag[r].max())
        top = r[mag[r] >= peak - max(0.02 * peak, 1e-9)]
        # middle of the near-peak stretch (by arc length, unwrapped along the run)
        ss = s[top].copy()
        ss[ss < ss[0]] += per
        mid = 0.5 * (ss.min() + ss.max())
        k = top[int(np.argmin(np.abs(ss - mid)))]
        picked.append(int(k))
    picked_arr = np.array(sorted(set(picked)), dtype=np.int64)
    # non-maximum suppression: of two corners closer than one window, keep the sharper
    by_strength = picked_arr[np.lexsort((picked_arr, -mag[picked_arr]))]
    kept: list[int] = []
    for k in by_strength:
        d = np.abs(s[k] - s[np.array(kept, dtype=np.int64)]) if kept else np.zeros(0)
        d = np.minimum(d, per - d)
        if np.all(d >= w):
            kept.append(int(k))
    idx = np.array(sorted(kept), dtype=np.int64)
    return Corners(idx, np.degrees(turn[idx]), "detected")


def corners_from_overrides(overrides, loop_ids: np.ndarray, loop_points: np.ndarray, xy: np.ndarray,
                           window_mm: float, snap_mm: float) -> Corners:
    """Corners given by an operator: mesh vertex ids (int) on the boundary loop, or
    base-frame points (x, y, z) snapped to the nearest loop vertex within ``snap_mm``."""
    idx = []
    tree = None
    where = {int(v): i for i, v in enumerate(loop_ids)}
    for o in overrides:
        if isinstance(o, (int, np.integer)):
            if int(o) not in where:
                raise NdiError(f"corner override vertex {int(o)} is not on the segment's outer boundary",
                               "pick boundary vertices, or give base-frame points instead")
            idx.append(where[int(o)])
        else:
            p = np.asarray(o, dtype=float).reshape(-1)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise NdiError(f"corner override {o!r} is neither a vertex id nor an (x, y, z) point",
                               "give vertex ids or base-frame points in mm")
            tree = tree or cKDTree(loop_points)
            d, k = tree.query(p)
            if d > snap_mm:
                raise NdiError(f"corner override point {p.tolist()} is {d:.1f} mm from the segment boundary "
                               f"(more than {snap_mm:g} mm)", "click closer to the edge, or check the frame")
            idx.append(int(k))
    seen: dict[int, int] = {}
    for j, k in enumerate(idx):
        if k in seen:
            raise NdiError(f"corner overrides {seen[k] + 1} and {j + 1} snap to the same boundary point "
                           f"{np.round(loop_points[k], 1).tolist()}: a duplicate",
                           "give each corner at a different end of the outline")
        seen[k] = j
    idx = sorted(idx)
    if len(idx) < 2:
        raise NdiError(f"corner overrides name {len(idx)} distinct boundary point(s); at least 2 are needed",
                       "give two or more corners (four for a quadrilateral part)")
    turn = np.degrees(turning_angles(xy, window_mm))[idx]
    return Corners(np.array(idx, dtype=np.int64), turn, "override")


def extreme_split(xy: np.ndarray, tol_mm: float = 0.5) -> np.ndarray:
    """The two loop positions at the extremes along v1 (min and max of the first
    coordinate). Where the extreme is a flat stretch (within ``tol_mm``), the middle of
    that stretch (in v2) is taken, so the split does not depend on noise."""
    out = []
    for sgn in (-1.0, 1.0):
        u = sgn * xy[:, 0]
        near = np.flatnonzero(u >= u.max() - tol_mm)
        mid = 0.5 * (xy[near, 1].min() + xy[near, 1].max())
        out.append(int(near[np.argmin(np.abs(xy[near, 1] - mid))]))
    return np.array(sorted(set(out)), dtype=np.int64)
