"""Notch cuts: split a part at the reflex (inward) corners of its outline (beyond the paper).

Units and frames: mm, robot base frame; outlines are measured on the piece's own PCA
(v1, v2) plane.

The Morse sweep of :mod:`.decomposition` splits a part only where the sweep line's
pieces branch or join. An L-shaped or notched plate never does that — it is monotone
along both its axes — so it would reach the planner as one cell whose "primary
edges" are staircases, and passes interpolated between a straight edge and a
staircase zig-zag across the part. A coverage planner for rectilinear parts cuts such
a part at its reflex corners first, along the continuation of one of the corner's
two edges (the classic rectilinear partition). This module does that, before the
sweep:

1. :func:`reflex_corners` — on the outer loop (counter-clockwise), the turn over a
   chord of ``chord_mm`` either side of each vertex; a *corner* turns inwards by at
   least ``min_turn_deg`` and turns nearly as much over half the chord (a concave arc
   of the outline turns half as much over half the chord: it is not a corner).
2. :func:`cut_candidates` — from each corner, the two rays that continue its edges
   into the part; each runs to the first boundary it meets (outer loop or a hole).
3. :func:`cut_piece` — the shortest ray of all corners is cut: the mesh is split
   along the plane through the ray and v3, and separated only along the ray (the
   plane's other crossings stay joined). A cut is kept only if it separates the part,
   leaves both sides at least ``min_piece_area`` large and neither side folds over on
   its own PCA plane (the planner's precondition); the sides are cut again in turn,
   at most ``max_cuts`` times in all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..surface.boundary import chain_loops, signed_area
from ..geometry import boundary_edges, pca_axes
from ..surface.topology import Topology, compact, triangle_areas
from ..types import DEFAULT_SCAN_WIDTH
from .preconditions import check_segment
from .sweep import split_along

PLANE_OFFSET_MM = 1e-3


@dataclass(frozen=True)
class NotchParams:
    """enabled; min_turn_deg … max_turn_deg: inward turn that makes a corner (a turn
    near 180° is a slit or a spike of a ragged outline, not a notch); chord_mm:
    half-window for measuring it (None: w/2); min_piece_area: both sides of a cut at
    least this large, mm² (None: 2 w²); max_cuts per component; max_tries: candidate
    cuts tried per piece, shortest first (each costs a split of the mesh, so a ragged
    outline with many corners stays cheap); scan_width w, mm;
    max_flip_fraction: a cut is made only if neither side's projection on its own PCA
    plane folds over by more than this (the planner's precondition)."""

    enabled: bool = True
    min_turn_deg: float = 50.0
    max_turn_deg: float = 135.0
    chord_mm: float | None = None
    min_piece_area: float | None = None
    max_cuts: int = 16
    max_tries: int = 8
    scan_width: float = DEFAULT_SCAN_WIDTH
    max_flip_fraction: float = 1e-3

    def chord(self) -> float:
        return float(self.chord_mm) if self.chord_mm is not None else 0.5 * self.scan_width

    def piece_area(self) -> float:
        return float(self.min_piece_area) if self.min_piece_area is not None else 2.0 * self.scan_width ** 2


@dataclass
class Corner:
    """A reflex corner: loop position, point xy (2,) and p (3,) on the plane and in
    space, turn in degrees (negative: inwards); the two edge lines next to it, each as
    a point on the edge (2,) and the unit direction towards the corner (2,)."""

    index: int
    xy: np.ndarray
    p: np.ndarray
    turn_deg: float
    lines: tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass
class Cut:
    """A cut along the line o + t d (on the plane; o on the outline next to the corner),
    separated over t in [t0, t1] mm; the corner lies at t_corner."""

    corner: Corner
    origin: np.ndarray
    direction: np.ndarray
    t0: float
    t1: float
    t_corner: float
    outside: float          # +1: the outside next to the corner is left of the direction, −1: right

    @property
    def length_mm(self) -> float:
        """From the corner to the far boundary."""
        return self.t1 - self.t_corner


def piece_frame(v: np.ndarray, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centroid, axes rows v1 v2 v3) of a piece, v3 along its area normal."""
    p = v[tri]
    av = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]).sum(axis=0)
    used = np.unique(tri.ravel())
    c, axes, _ = pca_axes(v[used], av)
    return c, axes


def _at(xy: np.ndarray, s: np.ndarray, total: float, q: np.ndarray) -> np.ndarray:
    """Points at arc lengths q (wrapped) on a closed polyline with vertex arc lengths s."""
    q = np.mod(q, total)
    closed = np.vstack([xy, xy[:1]])
    sc = np.concatenate([s, [total]])
    return np.column_stack([np.interp(q, sc, closed[:, 0]), np.interp(q, sc, closed[:, 1])])


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-12)


def reflex_corners(xy: np.ndarray, points: np.ndarray, params: NotchParams) -> list[Corner]:
    """Reflex corners of a closed counter-clockwise outline xy (L, 2) (points (L, 3)).

    The turn at each vertex is measured between the chords to the outline ``chord_mm``
    before and after it (so a rounded inner corner of radius up to about the chord
    counts as a corner, and a gentle concave curve does not); the sharpest vertex of
    each run below −``min_turn_deg`` is the corner. Its edge lines run through the
    outline between 2 and 1 chords before (after) it, clear of a rounded corner.
    """
    if len(xy) < 8:
        return []
    seg = np.linalg.norm(np.diff(np.vstack([xy, xy[:1]]), axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
    total = float(seg.sum())
    c = params.chord()
    if total < 6.0 * c:
        return []
    before, after = _at(xy, s, total, s - c), _at(xy, s, total, s + c)
    a, b = xy - before, after - xy
    turn = np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], (a * b).sum(axis=1))
    cand = np.flatnonzero((turn <= -math.radians(params.min_turn_deg)) & (turn >= -math.radians(params.max_turn_deg)))
    out: list[Corner] = []
    taken: list[float] = []
    for i in cand[np.argsort(turn[cand], kind="stable")]:       # sharpest first
        if any(min(abs(s[i] - t), total - abs(s[i] - t)) < 2.0 * c for t in taken):
            continue
        taken.append(float(s[i]))
        q = np.array([s[i] - 2.0 * c, s[i] - c, s[i] + c, s[i] + 2.0 * c])
        p4 = _at(xy, s, total, q)
        lines = ((p4[1], _unit(p4[1] - p4[0])), (p4[2], _unit(p4[2] - p4[3])))
        out.append(Corner(int(i), xy[i].copy(), points[i].copy(), math.degrees(float(turn[i])), lines))
    out.sort(key=lambda k: k.index)
    return out


def _crossings(o: np.ndarray, d: np.ndarray, seg_a: np.ndarray, seg_b: np.ndarray) -> np.ndarray:
    """Parameters t of the line o + t d where it crosses the segments (sorted)."""
    e = seg_b - seg_a
    den = d[0] * e[:, 1] - d[1] * e[:, 0]
    w = seg_a - o
    ok = np.abs(den) > 1e-12
    t = (w[ok, 0] * e[ok, 1] - w[ok, 1] * e[ok, 0]) / den[ok]
    u = (w[ok, 0] * d[1] - w[ok, 1] * d[0]) / den[ok]
    return np.sort(t[(u >= 0.0) & (u <= 1.0)])


def cut_candidates(corners: list[Corner], seg_a: np.ndarray, seg_b: np.ndarray, chord: float,
                   margin_mm: float = 2.0) -> list[Cut]:
    """Both edge continuations of every corner: from the corner (its projection on the
    edge line) to the first boundary the line meets beyond it; shortest first, a cut
    that runs into another corner counted at half its length."""
    cuts = []
    for c in corners:
        # continuing the incoming edge, the outside is on its right; continuing the
        # outgoing edge backwards, on its left (the interior is left of travel)
        for (o, d), outside in zip(c.lines, (-1.0, 1.0)):
            t_c = float((c.xy - o) @ d)
            ts = _crossings(o, d, seg_a, seg_b)
            ts = ts[ts > t_c + margin_mm]
            if len(ts):   # separated from the edge point on (a rounded corner leaves the line there)
                cuts.append(Cut(c, o, d, min(0.0, t_c), float(ts[0]), t_c, outside))
    # a cut that ends at another corner resolves both: it ranks at half its length
    def rank(k: Cut) -> float:
        end = k.origin + k.t1 * k.direction
        both = any(o is not k.corner and np.linalg.norm(o.xy - end) < 0.5 * chord for o in corners)
        return k.length_mm * (0.5 if both else 1.0)

    cuts.sort(key=lambda k: (round(rank(k), 6), k.corner.index))
    return cuts


def cut_piece(v: np.ndarray, tri: np.ndarray, params: NotchParams) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, dict | None]:
    """One notch cut of the piece (v, tri) if one is worth making: (triangle index
    arrays of the two sides, new v, new tri, record) or ([all], v, tri, None)."""

    c, axes = piece_frame(v, tri)
    loops = [lp for lp in chain_loops(boundary_edges(tri)) if len(lp) >= 3]
    if not loops:
        return [np.arange(len(tri))], v, tri, None
    xy_all = [(v[lp] - c) @ axes[:2].T for lp in loops]
    areas = [signed_area(x) for x in xy_all]
    k = int(np.argmax(np.abs(areas)))
    ids, xy = loops[k], xy_all[k]
    if areas[k] < 0:
        ids, xy = ids[::-1], xy[::-1]
    corners = reflex_corners(xy, v[ids], params)
    if not corners:
        return [np.arange(len(tri))], v, tri, None
    seg_a = np.vstack(xy_all)
    seg_b = np.vstack([np.roll(x, -1, axis=0) for x in xy_all])
    min_area = params.piece_area()
    for cut in cut_candidates(corners, seg_a, seg_b, params.chord())[:params.max_tries]:
        d, o = cut.direction, cut.origin
        left = np.array([-d[1], d[0]])
        # the plane sits a hair off the line on the side that is outside next to the
        # corner: where the line runs along the corner's edge it then stays off the part
        # (else it would shave a sliver off the edge that joins both sides)
        o = o + cut.outside * PLANE_OFFSET_MM * left
        n3 = left[0] * axes[0] + left[1] * axes[1]            # the cut plane's normal
        t3 = d[0] * axes[0] + d[1] * axes[1]
        p0 = c + o[0] * axes[0] + o[1] * axes[1]               # a point of the line, in space
        vs, ts, _ = split_along(v, tri, (v - p0) @ n3, 0.0)
        topo = Topology(ts, len(vs))
        hp, e_ids = topo.manifold_pairs()
        fp = hp // 3
        ev = topo.edges[e_ids]
        on_plane = (ev[:, 0] >= len(v)) & (ev[:, 1] >= len(v))     # both ends new: a cut edge
        along = 0.5 * ((vs[ev[:, 0]] - p0) @ t3 + (vs[ev[:, 1]] - p0) @ t3)
        tol = 0.25 * params.chord()
        sep = on_plane & (along > cut.t0 - tol) & (along < cut.t1 + tol)
        keep = ~sep
        n, lab = _components(fp[keep], len(ts))
        if n < 2:
            continue
        a = np.bincount(lab, weights=triangle_areas(vs, ts), minlength=n)
        big = np.argsort(-a, kind="stable")
        if n > 2:
            if a[big[2:]].sum() > 0.01 * a.sum():
                continue                              # the cut leaves more than two real pieces
            # crumbs cut off along the outline rejoin across the plane
            crumb = np.isin(lab, big[2:])
            keep = keep | crumb[fp[:, 0]] | crumb[fp[:, 1]]
            n, lab = _components(fp[keep], len(ts))
            if n != 2:
                continue
            a = np.bincount(lab, weights=triangle_areas(vs, ts), minlength=n)
            big = np.argsort(-a, kind="stable")
        if a[big[1]] < min_area:
            continue
        sides = [np.flatnonzero(lab == big[0]), np.flatnonzero(lab == big[1])]
        sides.sort(key=lambda x: int(x.min()))
        if not all(_plannable(*compact(vs, ts[sd]), params.max_flip_fraction) for sd in sides):
            continue                                  # a side would fold over on its own plane
        rec = {"corner_mm": [round(float(x), 3) for x in cut.corner.p], "turn_deg": round(cut.corner.turn_deg, 2),
               "direction": [round(float(x), 6) for x in t3], "length_mm": round(cut.length_mm, 3),
               "areas_mm2": [round(float(a[big[0]]), 1), round(float(a[big[1]]), 1)]}
        return sides, vs, ts, rec
    return [np.arange(len(tri))], v, tri, None


def _components(pairs: np.ndarray, n_tri: int) -> tuple[int, np.ndarray]:
    """Connected components of triangles joined by the face pairs (P, 2)."""
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n_tri, n_tri))
    return connected_components(g, directed=False)


def _plannable(v: np.ndarray, tri: np.ndarray, max_flip: float) -> bool:
    """One piece whose projection on its own PCA plane neither folds over nor overlaps."""

    chk = check_segment(v, tri, max_flip)
    return (chk.get("components") == 1 and chk.get("flipped_area_fraction", 1.0) <= max_flip
            and not chk.get("outline_overlaps", 0))


def notch_cuts(v: np.ndarray, tri: np.ndarray, params: NotchParams) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[dict]]:
    """Cut a component (v, tri) at its reflex corners: a list of compact pieces
    (vertices, triangles) and a record of each cut made (deterministic order)."""
    if not params.enabled:
        return [(v, tri)], []
    cuts: list[dict] = []
    work = [(v, tri)]
    done: list[tuple[np.ndarray, np.ndarray]] = []
    while work:
        pv, pt = work.pop(0)
        if len(cuts) >= params.max_cuts:
            done.append((pv, pt))
            continue
        sides, vs, ts, rec = cut_piece(pv, pt, params)
        if rec is None:
            done.append((pv, pt))
            continue
        cuts.append(rec)
        work = [compact(vs, ts[s]) for s in sides] + work
    return done, cuts
