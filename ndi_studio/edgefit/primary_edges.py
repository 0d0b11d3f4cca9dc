"""Primary boundary edges E1, E2 of a segment (paper Sec. III-C).

Units and frames: loop points in mm (base frame) and their (v1, v2) projection; the
loop is counter-clockwise seen from +v3 (:mod:`.boundary`), so the part lies to the
left of the direction of travel.

The corners split the loop into edges. An edge *runs along v1* if its chord is
within ``max_angle_deg`` of ±v1. On a counter-clockwise loop the edges on the −v2
side head +v1 and those on the +v2 side head −v1, so the two sides are told apart
by heading alone, whatever the outline's shape. Consecutive edges heading the same
way (a side with a shallow kink that still counts as a corner) are joined into one
side. E1 is the longest such side heading +v1 (on the −v2 side) and E2 the longest
heading −v1 (the +v2 side), both returned ordered along +v1: E1 runs from the corner
with the smaller v1 to the one with the larger, and so does E2 (reversed from loop
order). If either side is missing, :func:`primary_edges` returns None and the caller
falls back to splitting the loop at its extremes along v1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class LoopEdge:
    """Loop positions from one corner to the next, both included (wrapping); 3-D
    length_mm; angle_deg between its chord and +v1 on the (v1, v2) plane (0 … 180);
    role: "E1", "E2" or ""."""

    positions: np.ndarray
    length_mm: float
    angle_deg: float
    role: str = ""

    def to_dict(self) -> dict:
        return {"from": int(self.positions[0]), "to": int(self.positions[-1]),
                "length_mm": float(self.length_mm), "angle_deg": float(self.angle_deg), "role": self.role}


@dataclass
class PrimaryEdges:
    """e1, e2: loop positions, ordered along +v1 (E1 on the −v2 side, E2 on +v2);
    edges: every loop edge between corners with its role; breaks: the corner
    positions used."""

    e1: np.ndarray
    e2: np.ndarray
    edges: list[LoopEdge] = field(default_factory=list)
    breaks: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


def split_loop(n: int, breaks: np.ndarray) -> list[np.ndarray]:
    """Loop positions of the edges between consecutive break positions (wrapping)."""
    b = np.unique(np.asarray(breaks, dtype=np.int64) % n)
    out = []
    for k in range(len(b)):
        a, c = int(b[k]), int(b[(k + 1) % len(b)])
        if c <= a:
            c += n
        out.append(np.arange(a, c + 1) % n)
    return out


def loop_edges(points: np.ndarray, xy: np.ndarray, breaks: np.ndarray) -> list[LoopEdge]:
    """Edges between consecutive corners with their 3-D length and chord angle."""
    edges = []
    for pos in split_loop(len(points), breaks):
        p = points[pos]
        length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
        ch = xy[pos[-1]] - xy[pos[0]]
        ang = math.degrees(math.atan2(abs(ch[1]), ch[0])) if np.linalg.norm(ch) > 0 else 90.0
        edges.append(LoopEdge(pos, length, ang))
    return edges


def _longest_run(flags: np.ndarray, lengths: np.ndarray) -> list[int] | None:
    """Indices of the longest cyclic run of True flags (by summed length; the first
    in loop order on ties)."""
    n = len(flags)
    if not flags.any():
        return None
    if flags.all():
        return list(range(n))
    start = int(np.flatnonzero(~flags)[0])
    best, best_len, cur = None, -1.0, []
    for k in [(start + i) % n for i in range(1, n + 1)]:
        if flags[k]:
            cur.append(k)
        if (not flags[k] or k == start) and cur:
            ln = float(lengths[cur].sum())
            if ln > best_len + 1e-9:
                best, best_len = list(cur), ln
            cur = []
    return best


def primary_edges(points: np.ndarray, xy: np.ndarray, breaks: np.ndarray,
                  max_angle_deg: float = 45.0) -> PrimaryEdges | None:
    """E1 and E2 from the corners (``breaks``, loop positions), or None if the loop has
    no side heading +v1 or none heading −v1 (the caller then splits at v1 extremes)."""
    if len(np.unique(breaks)) < 2:
        return None
    edges = loop_edges(points, xy, breaks)
    ang = np.array([e.angle_deg for e in edges])
    lengths = np.array([e.length_mm for e in edges])
    lower = ang <= max_angle_deg               # heads +v1: the −v2 side
    upper = ang >= 180.0 - max_angle_deg       # heads −v1: the +v2 side
    r1, r2 = _longest_run(lower, lengths), _longest_run(upper, lengths)
    if r1 is None or r2 is None:
        return None

    def chain(run: list[int]) -> np.ndarray:
        pos = [edges[run[0]].positions]
        for k in run[1:]:
            pos.append(edges[k].positions[1:])
        return np.concatenate(pos)

    for k in r1:
        edges[k].role = "E1"
    for k in r2:
        edges[k].role = "E2"
    return PrimaryEdges(chain(r1), chain(r2)[::-1], edges, np.unique(np.asarray(breaks, np.int64)))


@dataclass(frozen=True)
class PickedEdges:
    """The operator's two picked outline edges, read as a primary-edge choice.

    choice: "v1" (the passes run along PCA v1) or "v2" (along v2, the frame turned);
    tangents: (2, 3) unit directions of the outline at the two picks (mm, base frame);
    off_axis_deg: the angle between the picked edges' mean direction and the chosen
    axis; gap_mm: how far apart the two edges lie, across their direction."""

    choice: str
    tangents: np.ndarray
    off_axis_deg: float
    gap_mm: float


def choice_from_picked_edges(vertices: np.ndarray, triangles: np.ndarray, picks,
                             window_mm: float = 10.0, max_pick_mm: float = 15.0,
                             max_angle_deg: float = 45.0) -> PickedEdges:
    """Which primary-edge choice makes the passes run between the two outline edges the
    operator picked at ``picks`` ((2, 3) points near the outline, mm, base frame) on the
    segment mesh ``vertices`` (N, 3) mm / ``triangles`` (T, 3).

    The scan frame is the planner's own (:func:`.directions.scan_axes` on the cleaned
    mesh). Each pick is snapped to the nearest point of the outer outline (within
    ``max_pick_mm``); the outline's direction there is the chord of the outline within
    ``window_mm`` either side. The picked edges must be roughly parallel (within
    ``max_angle_deg``: two edges meeting at a corner are refused) and lie apart
    across that direction (two picks on one edge are refused). The passes then run
    along the PCA axis nearer the edges' mean direction: "v1" or "v2".
    Raises :class:`~ndi_studio.errors.NdiError` with what to pick instead.
    """
    from ..errors import NdiError
    from ..surface.boundary import clean_topology, outer_loop
    from ..surface.directions import scan_axes

    picks = np.asarray(picks, dtype=float).reshape(-1, 3)
    if len(picks) != 2 or not np.all(np.isfinite(picks)):
        raise NdiError("pick two outline edges (two points), got "
                       f"{len(picks)}", "Ctrl + click once on each of the two edges the passes should run between")
    clean = clean_topology(np.asarray(vertices, dtype=float), np.asarray(triangles, dtype=np.int64))
    axes = scan_axes(clean.vertices, clean.triangles)
    loop = outer_loop(clean.vertices, clean.triangles, axes.project)
    pts = loop.points
    s = loop.arclength
    per = loop.length_mm
    tangents, snapped = [], []
    for k, p in enumerate(picks):
        d = np.linalg.norm(pts - p, axis=1)
        i = int(np.argmin(d))
        if d[i] > max_pick_mm:
            raise NdiError(f"pick {k + 1} at ({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) mm is {d[i]:.1f} mm from the "
                           f"segment's outline (more than {max_pick_mm:g} mm)",
                           "Ctrl + click on the segment next to the edge you mean")
        ds = (s - s[i] + 0.5 * per) % per - 0.5 * per          # signed arc length from the pick, wrapping
        near = np.abs(ds) <= window_mm
        a, b = pts[near][np.argmin(ds[near])], pts[near][np.argmax(ds[near])]
        t = b - a
        t -= (t @ axes.v3) * axes.v3
        if np.linalg.norm(t) < 1e-9:
            raise NdiError(f"the outline at pick {k + 1} has no direction", "pick nearer the middle of an edge")
        tangents.append(t / np.linalg.norm(t))
        snapped.append(pts[i])
    t1, t2 = tangents
    if t1 @ t2 < 0:
        t2 = -t2
    cos = float(np.clip(t1 @ t2, -1.0, 1.0))
    if cos < math.cos(math.radians(max_angle_deg)):
        raise NdiError(f"the two picked edges meet at {math.degrees(math.acos(cos)):.0f}° (more than "
                       f"{max_angle_deg:g}°): they are neighbours, not a pair the passes can run between",
                       "pick two opposite edges of the outline")
    mean = t1 + t2
    mean /= np.linalg.norm(mean)
    across = np.cross(axes.v3, mean)
    gap = abs(float((snapped[1] - snapped[0]) @ across))
    extent = np.ptp(pts @ across)
    if gap < 0.25 * extent:
        raise NdiError(f"the two picks lie {gap:.0f} mm apart across the edge (the segment is {extent:.0f} mm "
                       "across): both are on the same edge", "pick the opposite edge for the second click")
    c1, c2 = abs(float(mean @ axes.v1)), abs(float(mean @ axes.v2))
    choice = "v1" if c1 >= c2 else "v2"
    off = math.degrees(math.acos(min(1.0, max(c1, c2))))
    return PickedEdges(choice, np.stack([t1, t2]), off, gap)
