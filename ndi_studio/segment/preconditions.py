"""The planner's preconditions on a segment (paper Sec. III-A): one piece, a disc (one
boundary loop, Euler characteristic 1, no holes) whose projection onto its own PCA
v1-v2 plane is one-to-one (no fold-over, no overlap of distant parts of the
outline). Units mm, robot base frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..geometry import pca_axes
from ..surface.topology import Topology


def _segments_cross(a0, a1, b0, b1) -> np.ndarray:
    """(M,) bool: 2-D segments a0-a1 and b0-b1 properly intersect."""
    def orient(p, q, r):
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])
    d1, d2 = orient(b0, b1, a0), orient(b0, b1, a1)
    d3, d4 = orient(a0, a1, b0), orient(a0, a1, b1)
    return (d1 * d2 < 0) & (d3 * d4 < 0)


def _polygon_crossings(p2: np.ndarray) -> np.ndarray:
    """(K,) boundary-arc lengths, in edges, between the crossing edge pairs of the closed
    2-D polygon p2 (M, 2): a short arc is a local twist of the outline, a long one an
    overlap of two distant parts of the segment."""
    m = len(p2)
    if m < 4:
        return np.zeros(0, dtype=np.int64)
    a0, a1 = p2, np.roll(p2, -1, axis=0)
    mid = 0.5 * (a0 + a1)
    ln = np.linalg.norm(a1 - a0, axis=1)
    pairs = cKDTree(mid).query_pairs(float(ln.max()) + 1e-12, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros(0, dtype=np.int64)
    i, j = pairs[:, 0], pairs[:, 1]
    adjacent = (np.abs(i - j) == 1) | (np.abs(i - j) == m - 1)
    i, j = i[~adjacent], j[~adjacent]
    hit = _segments_cross(a0[i], a1[i], a0[j], a1[j])
    d = np.abs(i[hit] - j[hit])
    return np.minimum(d, m - d)


def check_segment(v: np.ndarray, tri: np.ndarray, max_flip_fraction: float = 1e-3,
                  topo: Topology | None = None, local_twist_edges: int = 8) -> dict[str, Any]:
    """Measure the planner's preconditions on a segment (vertices ``v`` all used by
    ``tri``); returns the figures, ``boundary_length`` and ``ok`` / ``reason``.

    Fold-overs are measured as the flipped share of the projected area (allowed up to
    ``max_flip_fraction``: a scanned mesh has the odd noisy sliver); the outline may
    cross itself only in local twists (the two crossing edges at most
    ``local_twist_edges`` apart along the outline, which such a sliver makes), never
    between distant parts (an overlap).
    """
    out: dict[str, Any] = {"ok": False, "reason": None}
    if len(tri) == 0:
        out["reason"] = "empty segment (no triangles)"
        return out
    topo = topo if topo is not None else Topology(tri, len(v))
    n_comp, _ = topo.components()
    loops, simple = topo.boundary_loop_count()
    used = np.unique(tri.ravel())
    euler = int(len(used) - len(topo.edges) + len(tri))
    oriented = bool(np.all(topo.consistent_pairs())) and bool(np.all(topo.counts <= 2))
    p = v[tri]
    av = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])  # 2 x area x normal
    c, axes, _ = pca_axes(v[used], av.sum(axis=0))
    proj = av @ axes[2]
    total = float(np.abs(proj).sum())
    flipped = float(-proj[proj < 0].sum()) / total + 0.0 if total > 0 else 1.0  # (+ 0.0: no "-0.0")
    n_flipped = int((proj < 0).sum())
    crossings = overlaps = 0
    if loops == 1 and simple:
        lp = topo.boundary_loops()
        if len(lp) == 1:
            arcs = _polygon_crossings((v[lp[0]] - c) @ axes[:2].T)
            crossings = int(len(arcs))
            overlaps = int((arcs > local_twist_edges).sum())
    bhe = topo.boundary_he()
    blen = float(np.linalg.norm(v[bhe[:, 0]] - v[bhe[:, 1]], axis=1).sum()) if len(bhe) else 0.0
    out.update(boundary_length=blen, area=0.5 * float(np.linalg.norm(av, axis=1).sum()),
               components=n_comp, boundary_loops=loops, boundary_simple=simple, euler=euler,
               oriented=oriented, flipped_area_fraction=flipped, flipped_triangles=n_flipped,
               outline_crossings=crossings, outline_overlaps=overlaps)
    if n_comp != 1:
        out["reason"] = f"segment is in {n_comp} disconnected pieces"
    elif not oriented:
        out["reason"] = "triangles are not consistently oriented (or an edge has more than two triangles)"
    elif loops == 0:
        out["reason"] = "closed surface: no boundary loop"
    elif loops > 1:
        out["reason"] = f"{loops - 1} interior hole(s): {loops} boundary loops"
    elif not simple or euler != 1:
        out["reason"] = f"not a disc (Euler characteristic {euler}, boundary simple: {simple})"
    elif flipped > max_flip_fraction:
        out["reason"] = (f"projection onto its PCA v1-v2 plane folds over: {100 * flipped:.2f} % of the projected "
                         f"area ({n_flipped} triangles) is flipped")
    elif overlaps:
        out["reason"] = (f"projection onto its PCA v1-v2 plane overlaps itself: distant parts of the outline "
                         f"cross {overlaps} time(s)")
    else:
        out["ok"] = True
    return out
