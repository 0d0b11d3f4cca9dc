"""The boundary loop of a segment, found from the mesh topology (paper Sec. III-C).

Units and frames: vertex coordinates in mm, robot base frame; loops are vertex ids.

Boundary edges are the edges used by exactly one triangle. They are chained into
closed loops by following shared vertices (the paper orders edge points by their
angle around an interior point, which breaks on outlines that are not star-shaped;
topology does not). The outer loop is the one enclosing the largest area on the
(v1, v2) plane; it is returned counter-clockwise seen from +v3, so the part's
interior lies to the left of the direction of travel along it.

Exactly coincident vertices are welded first (STL files repeat every vertex per
triangle, which would make every edge a boundary edge), and triangles that use a
vertex twice are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import NdiError
from ..geometry import boundary_edges, unique_rows  # noqa: F401 (boundary_edges re-exported)


@dataclass
class CleanMesh:
    """vertices (V, 3) mm, triangles (T, 3) int64 into them; inverse (V_in,): the
    cleaned id of every input vertex; first (V,): an input id of every cleaned vertex
    (its first occurrence); welded: vertices merged; dropped_triangles."""

    vertices: np.ndarray
    triangles: np.ndarray
    inverse: np.ndarray
    first: np.ndarray
    welded: int = 0
    dropped_triangles: int = 0


def clean_topology(vertices: np.ndarray, triangles: np.ndarray) -> CleanMesh:
    """Weld exactly coincident vertices and drop degenerate or repeated triangles."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(t) == 0 or len(v) < 3:
        raise NdiError("the segment mesh has no triangles", "give a triangle mesh of the segment surface")
    if t.min() < 0 or t.max() >= len(v):
        raise NdiError("the segment mesh has triangle indices outside its vertex list", "repair or re-export the mesh")
    if not np.all(np.isfinite(v)):
        raise NdiError("the segment mesh has non-finite vertex coordinates", "repair or re-export the mesh")
    uniq, first_idx, inv = unique_rows(v, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    t2 = inv[t]
    ok = (t2[:, 0] != t2[:, 1]) & (t2[:, 1] != t2[:, 2]) & (t2[:, 0] != t2[:, 2])
    t2 = t2[ok]
    # repeated triangles (same vertex set) are kept once, in first-seen order
    key = np.sort(t2, axis=1)
    _, first = unique_rows(key, return_index=True)
    keep = np.sort(first)
    dropped = int((~ok).sum() + len(t2) - len(keep))
    t2 = t2[keep]
    if len(t2) == 0:
        raise NdiError("the segment mesh has only degenerate triangles", "repair or re-export the mesh")
    return CleanMesh(uniq, t2, inv, first_idx, int(len(v) - len(uniq)), dropped)


def chain_loops(edges: np.ndarray) -> list[np.ndarray]:
    """Chain boundary edges into loops of vertex ids by following shared vertices.

    Deterministic: loops start at their smallest vertex id, and where a vertex has
    more than two boundary edges (two loops touching at a vertex) the unused edge to
    the smallest neighbour id is taken. An open chain (non-manifold boundary) is
    returned as it was walked.
    """
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if len(edges) == 0:
        return []
    # adjacency lists in sorted neighbour order (CSR)
    both = np.concatenate([edges, edges[:, ::-1]])
    eid = np.concatenate([np.arange(len(edges)), np.arange(len(edges))])
    order = np.lexsort((both[:, 1], both[:, 0]))
    both, eid = both[order], eid[order]
    verts, start = np.unique(both[:, 0], return_index=True)
    stop = np.append(start[1:], len(both))
    pos = {int(v): (int(a), int(b)) for v, a, b in zip(verts, start, stop)}
    used = np.zeros(len(edges), dtype=bool)
    loops: list[np.ndarray] = []
    for v0 in verts:  # ascending: each loop starts at its smallest unvisited id
        v0 = int(v0)
        a, b = pos[v0]
        if used[eid[a:b]].all():
            continue
        loop = [v0]
        cur = v0
        while True:
            a, b = pos[cur]
            nxt = None
            for k in range(a, b):
                if not used[eid[k]]:
                    used[eid[k]] = True
                    nxt = int(both[k, 1])
                    break
            if nxt is None or nxt == v0:
                break
            loop.append(nxt)
            cur = nxt
        loops.append(np.array(loop, dtype=np.int64))
    return loops


def signed_area(xy: np.ndarray) -> float:
    """Shoelace area of a closed 2-D polygon (positive counter-clockwise), mm²."""
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


@dataclass
class BoundaryLoop:
    """The segment's outer boundary: ids (L,) into the cleaned vertices, ordered
    counter-clockwise seen from +v3 (the loop closes from the last to the first);
    points (L, 3) mm; xy (L, 2) its projection on (v1, v2) (eq. 3); length_mm;
    n_loops: boundary loops found (more than one means holes); warnings."""

    ids: np.ndarray
    points: np.ndarray
    xy: np.ndarray
    length_mm: float
    n_loops: int
    warnings: list[str] = field(default_factory=list)

    @property
    def arclength(self) -> np.ndarray:
        """(L,) arc length from ids[0] to each vertex, mm."""
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])


def outer_loop(vertices: np.ndarray, triangles: np.ndarray, project) -> BoundaryLoop:
    """The outer boundary loop, counter-clockwise on the (v1, v2) plane.

    ``project`` maps (N, 3) points to (N, 2) coordinates on the (v1, v2) plane
    (:meth:`ScanAxes.project`). Starts at the loop vertex with the smallest v1 (then
    smallest v2), so the result depends only on the geometry and topology.
    """
    loops = chain_loops(boundary_edges(triangles))
    loops = [lp for lp in loops if len(lp) >= 3]
    if not loops:
        raise NdiError("the segment mesh has no boundary (a closed surface or too few triangles)",
                       "segment the part into open surfaces that face the probe")
    areas = [signed_area(project(vertices[lp])) for lp in loops]
    k = int(np.argmax(np.abs(areas)))
    ids = loops[k]
    if areas[k] < 0:
        ids = ids[::-1]
    xy = project(vertices[ids])
    start = int(np.lexsort((xy[:, 1], xy[:, 0]))[0])
    ids = np.roll(ids, -start)
    xy = np.roll(xy, -start, axis=0)
    pts = vertices[ids]
    closed = np.vstack([pts, pts[:1]])
    length = float(np.sum(np.linalg.norm(np.diff(closed, axis=0), axis=1)))
    warnings = []
    if len(loops) > 1:
        warnings.append(f"the segment has {len(loops)} boundary loops (holes); the planner follows the outer one "
                        "and passes skip the holes — segment around holes for edge-following passes there")
    return BoundaryLoop(ids, pts, xy, length, len(loops), warnings)
