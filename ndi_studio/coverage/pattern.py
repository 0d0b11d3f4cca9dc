"""The pass pattern's own measures, beside the coverage figures: how often inspecting
moves cross, how far the redundancy sits above what the part's shape forces, and how
much of the robot's travel is transit.

Units and frames: mm, mm²; the plan and the meshes in the robot base frame; each
segment is measured in its own scan frame (v1 along its passes, v2 across, v3 its
normal: ``diagnostics.axes`` of the plan, else the PCA frame of the segment's mesh).

- **Crossings** (:func:`crossings`): pairs of inspecting moves (both ends ``scan``)
  of a segment that cross in its scan plane (v1, v2), moves of different passes or
  non-adjacent moves of one pass; touching ends do not count.
- **Redundancy bound** (:func:`redundancy_bound_share`): the redundant share a plan with the
  fewest passes whose footprints stay on the part must have. The segment is sliced
  across its scan direction (planes normal to v1, every ``station_mm``); each
  stretch of a slice the part spans without a gap, of width W over the surface, needs
  n = ⌈W / w⌉ passes, which overlap by n·w − W when n ≥ 2 (one pass narrower than
  the part's width hangs off it, overlapping nothing). The bound is the overlap
  integrated along v1 over the width integrated along v1 (shared/coverage-model.md's
  *redundant* counts the area scanned twice or more once, and an even overlap of n
  strips is n·w − W of it).
- **Scan length over its bound per segment**: the segment's inspecting moves against
  its area / w.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..surface.topology import triangle_areas
from ..types import Plan, SegmentPlan


@dataclass
class PatternFigures:
    """The measures of one plan; per-segment dicts keyed by segment id (str)."""

    crossings: int = 0
    crossings_per_segment: dict[str, int] = field(default_factory=dict)
    redundant_bound: float | None = None
    bound_per_segment: dict[str, float] = field(default_factory=dict)
    scan_length_over_bound_per_segment: dict[str, float | None] = field(default_factory=dict)

    def to_dict(self, redundant: float | None = None, transit_mm: float | None = None,
                scan_mm: float | None = None) -> dict[str, Any]:
        """``report.json: pattern``; with the judge's ``redundant``, transit and scan
        lengths: the excess over the bound and the transit share."""
        over = None if redundant is None or self.redundant_bound is None else round(redundant - self.redundant_bound, 6)
        return {
            "crossings": int(self.crossings),
            "crossings_per_segment": dict(self.crossings_per_segment),
            "redundant_bound": None if self.redundant_bound is None else round(self.redundant_bound, 6),
            "redundant_over_bound": over,
            "redundant_bound_per_segment": {k: round(v, 6) for k, v in self.bound_per_segment.items()},
            "scan_length_over_bound_per_segment": dict(self.scan_length_over_bound_per_segment),
            "transit_over_scan": None if not scan_mm or transit_mm is None else round(transit_mm / scan_mm, 6),
        }


def segment_frame(seg: SegmentPlan, vertices: np.ndarray | None, triangles: np.ndarray | None):
    """The segment's scan frame: its plan's ``diagnostics.axes``, else the PCA frame of
    its mesh (None without either)."""
    from ..surface.directions import ScanAxes, scan_axes

    ax = ScanAxes.from_dict(seg.diagnostics.get("axes") or {})
    if ax is None and vertices is not None and len(vertices) >= 3:
        ax = scan_axes(vertices, triangles)
    return ax


def _moves_2d(seg: SegmentPlan, ax) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Inspecting moves of the segment in its scan plane: starts (M, 2), ends (M, 2),
    owning pass (M,), index of the move in its pass (M,)."""
    B = np.column_stack([ax.v1, ax.v2])
    a, b, own, idx = [], [], [], []
    for k, p in enumerate(seg.passes):
        if len(p) < 2:
            continue
        ok = p.scan[:-1] & p.scan[1:]
        xy = (p.points - ax.origin) @ B
        m = np.flatnonzero(ok)
        a.append(xy[m])
        b.append(xy[m + 1])
        own.append(np.full(len(m), k))
        idx.append(m)
    if not a:
        z = np.zeros((0, 2))
        return z, z, np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    return np.vstack(a), np.vstack(b), np.concatenate(own), np.concatenate(idx)


def side(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(K,) z of (a − o) × (b − o), mm²: > 0 when b lies left of the line o → a."""
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])


def crossing_pairs(a: np.ndarray, b: np.ndarray, own: np.ndarray, idx: np.ndarray,
                   chunk: int = 512) -> np.ndarray:
    """(K, 2) int64 pairs (i, j), i < j, of the 2-D moves a[i] → b[i] that properly
    cross (each end strictly on either side of the other move's line; adjacent
    moves of one pass, same ``own`` and ``idx`` one apart, excluded), sorted;
    bounding boxes first, in chunks of ``chunk`` rows (memory ``chunk`` × M)."""
    M = len(a)
    if M < 2:
        return np.zeros((0, 2), dtype=np.int64)
    tol = 1e-9 * max(1.0, float(np.abs(np.vstack([a, b])).max()))
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    out = []
    for s in range(0, M, chunk):
        i = np.arange(s, min(M, s + chunk))
        over = (lo[i, None, 0] <= hi[None, :, 0]) & (hi[i, None, 0] >= lo[None, :, 0]) & \
               (lo[i, None, 1] <= hi[None, :, 1]) & (hi[i, None, 1] >= lo[None, :, 1])
        over &= np.arange(M)[None, :] > i[:, None]
        ii, jj = np.nonzero(over)
        ii = i[ii]
        keep = ~((own[ii] == own[jj]) & (np.abs(idx[ii] - idx[jj]) <= 1))
        ii, jj = ii[keep], jj[keep]
        d1, d2 = side(a[jj], b[jj], a[ii]), side(a[jj], b[jj], b[ii])
        d3, d4 = side(a[ii], b[ii], a[jj]), side(a[ii], b[ii], b[jj])
        proper = (((d1 > tol) & (d2 < -tol)) | ((d1 < -tol) & (d2 > tol))) & \
                 (((d3 > tol) & (d4 < -tol)) | ((d3 < -tol) & (d4 > tol)))
        out.append(np.column_stack([ii[proper], jj[proper]]))
    pairs = np.vstack(out).astype(np.int64)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def count_crossings(a: np.ndarray, b: np.ndarray, own: np.ndarray, idx: np.ndarray, chunk: int = 512) -> int:
    """Pairs of the 2-D moves a[i] → b[i] that properly cross (:func:`crossing_pairs`),
    counted once."""
    return len(crossing_pairs(a, b, own, idx, chunk))


def crossings(seg: SegmentPlan, ax) -> int:
    """Crossings of the segment's inspecting moves in its scan plane (module docstring)."""
    return count_crossings(*_moves_2d(seg, ax))


def slice_stretches(vertices: np.ndarray, triangles: np.ndarray, origin: np.ndarray, v1: np.ndarray,
                    v2: np.ndarray, station_mm: float = 1.0) -> tuple[np.ndarray, np.ndarray, float]:
    """The stretches of the mesh's slices across v1 (planes normal to v1 every
    ``station_mm``): (station index (S,), surface width (S,) mm, station step mm).
    The cut segments of a slice are joined into stretches along v2 where they touch or
    overlap (within 1e-6 of the part's size)."""
    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles, dtype=np.int64)
    u = (v - origin) @ v1
    lo, hi = float(u.min()), float(u.max())
    span = hi - lo
    if span <= 0 or len(t) == 0:
        return np.zeros(0, dtype=int), np.zeros(0), 0.0
    k = max(2, int(math.ceil(span / station_mm)) + 1)
    step = span / (k - 1)
    eps = min(1e-3 * span, 0.05 * station_mm)
    stations = np.linspace(lo + eps, hi - eps, k)
    ut = u[t]
    first = np.searchsorted(stations, ut.min(axis=1), side="left")
    last = np.searchsorted(stations, ut.max(axis=1), side="left")
    cnt = np.maximum(last - first, 0)
    tri = np.repeat(np.arange(len(t)), cnt)
    st = np.repeat(first, cnt) + (np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt))
    if len(tri) == 0:
        return np.zeros(0, dtype=int), np.zeros(0), step
    d = ut[tri] - stations[st, None]
    pos = d > 0
    P = v[t[tri]]
    X, C = [], []
    for a_, b_ in ((0, 1), (1, 2), (2, 0)):
        cr = pos[:, a_] != pos[:, b_]
        da, db = d[:, a_], d[:, b_]
        s = np.where(cr, da / np.where(cr, da - db, 1.0), 0.0)
        X.append(P[:, a_] + s[:, None] * (P[:, b_] - P[:, a_]))
        C.append(cr)
    c = np.stack(C, axis=1)
    X = np.stack(X, axis=1)
    ok = c.sum(axis=1) == 2
    rows = np.arange(len(c))
    e1 = np.argmax(c, axis=1)
    e2 = 2 - np.argmax(c[:, ::-1], axis=1)
    A, B = X[rows, e1][ok], X[rows, e2][ok]
    st = st[ok]
    length = np.linalg.norm(B - A, axis=1)
    pa, pb = (A - origin) @ v2, (B - origin) @ v2
    s0, s1 = np.minimum(pa, pb), np.maximum(pa, pb)
    order = np.lexsort((s0, st))
    st, s0, s1, length = st[order], s0[order], s1[order], length[order]
    # running end of the stretch within each station: a new stretch where a cut starts
    # beyond every earlier cut's end of that station
    tol = 1e-6 * max(1.0, span)
    big = 4.0 * (float(np.abs(np.concatenate([s0, s1])).max()) + 1.0)
    run_end = np.maximum.accumulate(s1 + st * big) - st * big
    new = np.ones(len(st), dtype=bool)
    new[1:] = (st[1:] != st[:-1]) | (s0[1:] > run_end[:-1] + tol)
    group = np.cumsum(new) - 1
    width = np.bincount(group, weights=length)
    return st[new], width, step


def redundancy_bound_share(vertices: np.ndarray, triangles: np.ndarray, ax, scan_width: float,
                           station_mm: float = 1.0) -> float | None:
    """The segment's redundancy bound (module docstring): overlap / width, both
    integrated along v1. None for an empty mesh."""
    _, width, step = slice_stretches(vertices, triangles, ax.origin, ax.v1, ax.v2, station_mm)
    if len(width) == 0 or width.sum() <= 0:
        return None
    n = np.maximum(1, np.ceil(width / scan_width - 1e-9))
    overlap = np.where(n >= 2, n * scan_width - width, 0.0)
    return float(overlap.sum() / width.sum())


def pattern_figures(plan: Plan, meshes: Mapping[int, tuple[np.ndarray, np.ndarray]],
                    station_mm: float = 1.0) -> PatternFigures:
    """The pattern measures of ``plan``; ``meshes``: segment id → (vertices, triangles)
    of the mesh each segment was planned on (segments without one: crossings in their
    plan's frame only, no bound). The part's bound weighs each segment's by its area."""
    out = PatternFigures()
    w = float(plan.probe.scan_width)
    bound_area = total_area = 0.0
    for seg in plan.segments:
        key = str(int(seg.id))
        vt = meshes.get(int(seg.id))
        v, t = (None, None) if vt is None else vt
        ax = segment_frame(seg, v, t)
        if ax is None:
            continue
        out.crossings_per_segment[key] = crossings(seg, ax)
        if v is None or len(t) == 0:
            continue
        share = redundancy_bound_share(v, t, ax, w, station_mm)
        area = float(triangle_areas(np.asarray(v, dtype=float), np.asarray(t, dtype=np.int64)).sum())
        if share is not None:
            out.bound_per_segment[key] = share
            bound_area += share * area
            total_area += area
        scan = sum(float(np.linalg.norm(np.diff(p.points, axis=0), axis=1)[p.scan[:-1] & p.scan[1:]].sum())
                   for p in seg.passes if len(p) > 1)
        out.scan_length_over_bound_per_segment[key] = round(scan / (area / w), 6) if area > 0 else None
    out.crossings = int(sum(out.crossings_per_segment.values()))
    out.redundant_bound = bound_area / total_area if total_area > 0 else None
    return out
