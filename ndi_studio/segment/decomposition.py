"""Segmentation: a Morse-style decomposition into surfaces the planner can take.

Paper, Sec. III-A: each segment must have **no interior holes** and a **one-to-one
projection onto its primary-secondary (PCA v1-v2) plane**; the decomposition "sweeps
across the part along the principal axis, identifying critical points where the
continuity of the sweep line changes due to interior holes or part geometry. At the
critical points, new segments are formed."

Units mm, robot base frame. Per connected component of the mesh:

0. **Notch cuts** (beyond the paper, :mod:`.reflex_cuts`) — the sweep never splits
   an L-, T- or U-shaped outline (the sweep line's piece count does not change), so
   the component is first cut at the reflex corners of its outline, along the
   continuation of one of the corner's edges; each piece is swept on its own.
1. **Sweep** — PCA of the component's vertices (paper Eq. 1-2); stations every
   ``station_step`` mm along v1. At each station the mesh is sliced: every edge the
   station plane crosses gives a cut point, every crossing triangle joins its two cut
   points, and the connected pieces of that graph (all stations at once, one sparse
   connected-components call) are the pieces of the cut. Pieces shorter than
   ``min_piece_length`` are not counted, and a change of the count that lasts less
   than ``min_feature`` mm of sweep is flicker of a ragged outline, not a feature.
2. **Critical stations** — where the count of pieces changes between neighbouring
   stations (a hole, a notch, a concave outline starts or ends). The mesh is split
   exactly along a plane half-way between the two stations (triangles cut in three,
   new vertices shared), and the cells are the edge-connected pieces of each slab
   between critical planes.
3. **Reeb reduction** — across a critical plane, a cell whose only neighbour on that
   side is a cell whose only neighbour back is it (the sweep line's piece just
   continues) is merged with it: splits happen only where pieces branch or join.
4. **Small cells** — a cell of area below ``min_cell_area`` (default
   ``min_cell_area_factor x probe_width²``, 2 x 32² = 2048 mm²: a cell that cannot take
   two passes of the probe is not worth planning alone) is merged into the neighbour
   with which it shares the longest border, provided the union is still a disc and
   still projects one-to-one; 3 is then repeated.
5. **Preconditions** (:func:`check_segment`), checked on every output segment:
   one edge-connected piece, consistently oriented, exactly one boundary loop with
   Euler characteristic 1 (a disc: no holes), no triangle whose projection onto the
   segment's own PCA v1-v2 plane is flipped (fold-over) beyond ``max_flip_fraction``
   of the projected area, and a projected outline whose distant parts do not cross
   (an overlap; a local twist at a noisy sliver is measured by the flips).
6. **Re-split** (:func:`_resplit_failures`) — a segment that fails is split further:
   into its pieces, or by a sweep along its own PCA v2; what still fails is returned
   with ``ok = False``, the reason and, unless it is closed, ``fallback`` (the plan job
   plans it with the raster baseline). ``split`` says why a segment was re-split.
7. **No sliver alone** (:func:`_absorb_slivers`) — a segment under one probe
   footprint (``probe_width x probe_breadth``, 320 mm²) is merged into the neighbour
   sharing the longest seam (if the union still passes, or the neighbour failed
   already), else dropped and listed in ``SegmentReport.dropped``.

Everything is vectorised (numpy / scipy.sparse); merges are decided by Euler
characteristic bookkeeping and dot products, not by rebuilding meshes.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import open3d as o3d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..errors import NdiError
from ..geometry import jsonable
from ..scan.meshing import MeshParams, Topology, compact, repair_mesh, triangle_areas
from .notch_cuts import NotchParams, notch_cuts, piece_frame

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SegmentParams:
    """Segmentation parameters (mm); see the module docstring."""

    station_step: float = 1.0
    max_stations: int = 4000
    min_piece_length: float = 2.0
    min_feature: float = 3.0
    probe_width: float = 32.0
    probe_breadth: float = 10.0
    min_cell_area_factor: float = 2.0
    min_cell_area: float | None = None
    max_flip_fraction: float = 1e-3
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    notch_cuts: bool = True
    notch_min_turn_deg: float = 50.0

    def footprint_area(self) -> float:
        """One probe footprint, w x b (mm²): no segment smaller is emitted on its own."""
        return float(self.probe_width * self.probe_breadth)

    def cell_area_threshold(self) -> float:
        if self.min_cell_area is not None:
            return float(self.min_cell_area)
        return float(self.min_cell_area_factor * self.probe_width ** 2)

    def notch_params(self) -> NotchParams:
        """The notch cuts' parameters (:mod:`.reflex_cuts`): pieces at least as large as a cell."""
        return NotchParams(enabled=self.notch_cuts, min_turn_deg=self.notch_min_turn_deg,
                           min_piece_area=self.cell_area_threshold(), probe_width=self.probe_width,
                           max_flip_fraction=self.max_flip_fraction)


@dataclass
class Segment:
    """One surface segment for the planner (mm, base frame).

    ``axes`` rows are the PCA directions v1 (primary, scan), v2 (secondary, index),
    v3 (normal side, towards the probe), right-handed; ``eigenvalues`` λ1 ≥ λ2 ≥ λ3
    (mm², covariance of the vertices, paper Eq. 2); ``extent`` the segment's size
    along v1, v2, v3. ``ok`` is True when every precondition holds; otherwise
    ``reason`` says which failed. ``checks`` holds the measured figures.

    ``split``: why this segment came out of a re-split of a failing one (None: the
    first decomposition's). ``fallback``: for a segment that still fails but can be
    planned by a baseline, ``{"planner", "reason"}`` (the plan job plans it so).
    ``merged_slivers``: the slivers (under one probe footprint) merged into it.
    """

    id: int
    mesh: o3d.geometry.TriangleMesh
    area: float
    boundary_length: float
    centroid: np.ndarray
    axes: np.ndarray
    eigenvalues: np.ndarray
    extent: np.ndarray
    boundary_loops: int
    ok: bool
    reason: str | None
    checks: dict[str, Any] = field(default_factory=dict)
    component: int = 0
    split: str | None = None
    fallback: dict[str, Any] | None = None
    merged_slivers: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": int(self.id),
            "component": int(self.component),
            "ok": bool(self.ok),
            "reason": self.reason,
            "split": self.split,
            "fallback": self.fallback,
            "merged_slivers": jsonable(self.merged_slivers),
            "area_mm2": round(float(self.area), 6),
            "boundary_length_mm": round(float(self.boundary_length), 6),
            "boundary_loops": int(self.boundary_loops),
            "vertices": int(len(self.mesh.vertices)),
            "triangles": int(len(self.mesh.triangles)),
            "centroid": [round(float(x), 6) for x in self.centroid],
            "pca": {
                "axes": [[round(float(x), 9) for x in row] for row in self.axes],
                "eigenvalues": [round(float(x), 6) for x in self.eigenvalues],
                "extent_mm": [round(float(x), 6) for x in self.extent],
            },
            "checks": jsonable(self.checks),
        }


@dataclass
class SegmentReport:
    """How the decomposition went, per mesh component."""

    components: list[dict[str, Any]] = field(default_factory=list)
    segments: int = 0
    failed: int = 0
    min_cell_area: float = 0.0
    min_segment_area: float = 0.0
    repair: dict[str, Any] = field(default_factory=dict)
    split: list[dict[str, Any]] = field(default_factory=list)
    dropped: list[dict[str, Any]] = field(default_factory=list)
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return jsonable({"components": self.components, "segments": self.segments, "failed": self.failed,
                          "min_cell_area_mm2": self.min_cell_area, "min_segment_area_mm2": self.min_segment_area,
                          "repair": self.repair, "split": self.split, "dropped": self.dropped,
                          "seconds": self.seconds})


# --------------------------------------------------------------------------------------
# PCA and the preconditions


def pca_frame(points: np.ndarray, area_vector: np.ndarray | None = None):
    """(centroid, axes rows v1 v2 v3, eigenvalues desc) of points, sign-fixed.

    v3 points along ``area_vector`` (the sum of triangle area normals: the side the
    surface faces), v1's largest component is positive, v2 = v3 x v1.
    """
    c = points.mean(axis=0)
    x = points - c
    cov = x.T @ x / len(points)
    w, vec = np.linalg.eigh(cov)
    order = np.argsort(w)[::-1]
    w, vec = np.maximum(w[order], 0.0), vec[:, order]
    v1, v3 = vec[:, 0], vec[:, 2]
    if area_vector is not None and float(v3 @ area_vector) < 0:
        v3 = -v3
    if v1[np.argmax(np.abs(v1))] < 0:
        v1 = -v1
    v2 = np.cross(v3, v1)
    return c, np.vstack([v1, v2, v3]), w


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
    c, axes, _ = pca_frame(v[used], av.sum(axis=0))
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


# --------------------------------------------------------------------------------------
# the sweep


def _cut_counts(v, tri, topo: Topology, h, stations, min_len):
    """Pieces (longer than min_len) of the cut at every station; (S,) ints."""
    S = len(stations)
    edges = topo.edges
    ha, hb = h[edges[:, 0]], h[edges[:, 1]]
    lo_h, hi_h = np.minimum(ha, hb), np.maximum(ha, hb)
    k_lo = np.searchsorted(stations, lo_h, side="right")
    k_hi = np.searchsorted(stations, hi_h, side="right") - 1
    n_e = np.maximum(k_hi - k_lo + 1, 0)
    offset = np.concatenate([[0], np.cumsum(n_e)])
    n_nodes = int(offset[-1])
    if n_nodes == 0:
        return np.zeros(S, dtype=np.int64)
    node_edge = np.repeat(np.arange(len(edges)), n_e)
    node_k = k_lo[node_edge] + (np.arange(n_nodes) - offset[node_edge])
    # cut point of every node
    a, b = edges[node_edge, 0], edges[node_edge, 1]
    t = (stations[node_k] - h[a]) / (h[b] - h[a])
    pts = v[a] + t[:, None] * (v[b] - v[a])
    # crossing triangles: (triangle, station) pairs, each joining its two crossing edges
    ht = h[tri]
    t_lo = np.searchsorted(stations, ht.min(axis=1), side="right")
    t_hi = np.searchsorted(stations, ht.max(axis=1), side="right") - 1
    n_t = np.maximum(t_hi - t_lo + 1, 0)
    toff = np.concatenate([[0], np.cumsum(n_t)])
    n_links = int(toff[-1])
    link_tri = np.repeat(np.arange(len(tri)), n_t)
    link_k = t_lo[link_tri] + (np.arange(n_links) - toff[link_tri])
    te = topo.he_edge.reshape(-1, 3)[link_tri]  # (L, 3) edge ids
    crosses = (k_lo[te] <= link_k[:, None]) & (link_k[:, None] <= k_hi[te])
    # exactly two of the three edges cross (parity); take them in order
    first = np.argmax(crosses, axis=1)
    crosses2 = crosses.copy()
    crosses2[np.arange(n_links), first] = False
    second = np.argmax(crosses2, axis=1)
    e1, e2 = te[np.arange(n_links), first], te[np.arange(n_links), second]
    n1 = offset[e1] + (link_k - k_lo[e1])
    n2 = offset[e2] + (link_k - k_lo[e2])
    g = coo_matrix((np.ones(n_links), (n1, n2)), shape=(n_nodes, n_nodes))
    n_comp, lab = connected_components(g, directed=False)
    seg_len = np.linalg.norm(pts[n1] - pts[n2], axis=1)
    comp_len = np.bincount(lab[n1], weights=seg_len, minlength=n_comp)
    comp_k = np.zeros(n_comp, dtype=np.int64)
    comp_k[lab] = node_k
    keep = comp_len >= min_len
    return np.bincount(comp_k[keep], minlength=S)


def _split_along(v, tri, h, q):
    """Cut every triangle crossing the plane h = q into three; new vertices shared."""
    scale = max(1.0, float(np.abs(h).max()))
    while np.any(np.abs(h - q) <= 1e-9 * scale):  # no vertex exactly on the plane
        q += 1e-7 * scale
    side = h[tri] >= q
    n_hi = side.sum(axis=1)
    cross = (n_hi == 1) | (n_hi == 2)
    if not cross.any():
        return v, tri, h
    ct = tri[cross]
    cs = side[cross]
    # the lone vertex: the one whose side differs from the other two
    lone = np.where(cs.sum(axis=1) == 1, np.argmax(cs, axis=1), np.argmax(~cs, axis=1))
    r = np.arange(len(ct))
    a = ct[r, lone]
    b = ct[r, (lone + 1) % 3]
    c = ct[r, (lone + 2) % 3]
    # new vertices on edges ab and ac, unique per undirected edge
    nv = len(v)
    e_ab = np.column_stack([np.minimum(a, b), np.maximum(a, b)])
    e_ac = np.column_stack([np.minimum(a, c), np.maximum(a, c)])
    keys = np.concatenate([e_ab[:, 0] * nv + e_ab[:, 1], e_ac[:, 0] * nv + e_ac[:, 1]])
    uk, inv = np.unique(keys, return_inverse=True)
    p0, p1 = uk // nv, uk % nv
    t = (q - h[p0]) / (h[p1] - h[p0])
    new_pts = v[p0] + t[:, None] * (v[p1] - v[p0])
    new_idx = nv + inv
    pab, pac = new_idx[: len(ct)], new_idx[len(ct):]
    add = np.vstack([np.column_stack([a, pab, pac]), np.column_stack([pab, b, c]), np.column_stack([pab, c, pac])])
    v2 = np.vstack([v, new_pts])
    h2 = np.concatenate([h, np.full(len(uk), q)])
    return v2, np.vstack([tri[~cross], add]), h2


# --------------------------------------------------------------------------------------
# cells and merging


class _Cells:
    """Union-find over cells; a union is accepted only if it is a disc that projects one-to-one.

    The Euler characteristic of a union is exact and cheap: the cells' own V - E + F,
    less the vertices and edges they share (only those on the cut planes can be
    shared). The union's PCA comes from per-cell vertex moments.
    """

    def __init__(self, v, tri, cell, n_cells, max_flip):
        self.v, self.tri, self.cell = v, tri, cell
        self.n = n_cells
        self.parent = np.arange(n_cells)
        self.max_flip = max_flip
        p = v[tri]
        self.av = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        self.area = np.bincount(cell, weights=0.5 * np.linalg.norm(self.av, axis=1), minlength=n_cells)
        faces = np.bincount(cell, minlength=n_cells)
        corner_cell = np.repeat(cell, 3)
        vc = np.unique(tri.ravel() * n_cells + corner_cell)
        vc_v, vc_c = vc // n_cells, vc % n_cells
        he = tri[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        ek = np.minimum(he[:, 0], he[:, 1]) * len(v) + np.maximum(he[:, 0], he[:, 1])
        ec = np.unique(ek * n_cells + corner_cell)
        ec_e, ec_c = ec // n_cells, ec % n_cells
        self.chi = np.bincount(vc_c, minlength=n_cells) - np.bincount(ec_c, minlength=n_cells) + faces
        # incidences of shared vertices / edges (in more than one cell); vc / ec are sorted by element
        sv = np.flatnonzero(np.bincount(vc_v) > 1)
        m = np.isin(vc_v, sv)
        self.sv_id, self.sv_c = np.searchsorted(sv, vc_v[m]), vc_c[m]
        self.n_sv = len(sv)
        ue, cnt = np.unique(ec_e, return_counts=True)
        se = ue[cnt > 1]
        m = np.isin(ec_e, se)
        self.se_id, self.se_c = np.searchsorted(se, ec_e[m]), ec_c[m]
        self.n_se = len(se)
        # vertex moments per cell (for the union's PCA)
        pv = v[vc_v]
        self.m0 = np.bincount(vc_c, minlength=n_cells).astype(float)
        self.m1 = np.column_stack([np.bincount(vc_c, weights=pv[:, a], minlength=n_cells) for a in range(3)])
        self.m2 = np.zeros((n_cells, 3, 3))
        for a in range(3):
            for b in range(a, 3):
                self.m2[:, a, b] = self.m2[:, b, a] = np.bincount(vc_c, weights=pv[:, a] * pv[:, b], minlength=n_cells)
        self.tri_order = np.argsort(cell, kind="stable")
        self.tri_start = np.searchsorted(cell[self.tri_order], np.arange(n_cells + 1))

    def find(self, c: int) -> int:
        while self.parent[c] != c:
            self.parent[c] = self.parent[self.parent[c]]
            c = self.parent[c]
        return int(c)

    def groups(self) -> np.ndarray:
        return np.array([self.find(c) for c in range(self.n)], dtype=np.int64)

    def _members(self, groups: tuple[int, ...]) -> np.ndarray:
        return np.flatnonzero(np.isin(self.groups(), groups))

    def euler(self, members: np.ndarray) -> int:
        inm = np.zeros(self.n, dtype=bool)
        inm[members] = True
        mv = np.bincount(self.sv_id[inm[self.sv_c]], minlength=self.n_sv)
        me = np.bincount(self.se_id[inm[self.se_c]], minlength=self.n_se)
        return int(self.chi[members].sum() - np.maximum(mv - 1, 0).sum() + np.maximum(me - 1, 0).sum())

    def flip_fraction(self, members: np.ndarray) -> float:
        n0 = self.m0[members].sum()
        mean = self.m1[members].sum(axis=0) / n0
        cov = self.m2[members].sum(axis=0) / n0 - np.outer(mean, mean)
        tris = np.concatenate([self.tri_order[self.tri_start[m]:self.tri_start[m + 1]] for m in members])
        av = self.av[tris]
        w, vec = np.linalg.eigh(cov)
        n3 = vec[:, 0]
        proj = av @ n3
        if proj.sum() < 0:
            proj = -proj
        total = float(np.abs(proj).sum())
        return float(-proj[proj < 0].sum()) / total if total > 0 else 1.0

    def union_ok(self, g1: int, g2: int, topology_only: bool = False) -> bool:
        """Would the union of groups g1 and g2 be a disc (Euler 1) that projects one-to-one?

        ``topology_only``: check the disc only (used to absorb slivers).
        """
        members = self._members((g1, g2))
        if self.euler(members) != 1:
            return False
        return topology_only or self.flip_fraction(members) <= self.max_flip

    def union(self, g1: int, g2: int) -> None:
        a, b = sorted((self.find(g1), self.find(g2)))
        self.parent[b] = a


def _drop_short_runs(counts: np.ndarray, min_run: int) -> np.ndarray:
    """Counts with runs shorter than ``min_run`` stations (flicker) set to the previous run's."""
    counts = counts.copy()
    if min_run <= 1 or len(counts) == 0:
        return counts
    nz = np.flatnonzero(counts > 0)
    if not len(nz):
        return counts
    a, b = nz[0], nz[-1] + 1
    seg = counts[a:b]
    starts = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]])
    ends = np.r_[starts[1:], len(seg)]
    prev = None
    for s0, e0 in zip(starts, ends):
        if e0 - s0 < min_run:
            fill = prev if prev is not None else (seg[e0] if e0 < len(seg) else seg[s0])
            seg[s0:e0] = fill
        else:
            prev = seg[s0]
    counts[a:b] = seg
    return counts


def _place_planes(v, tri, topo: Topology, h, stations, counts, change, params: SegmentParams) -> list[float]:
    """Exact cut positions for the count changes between stations k and k + 1.

    A change happens at a vertex: for a hole, a notch or a concave outline, at a
    boundary vertex. Every boundary vertex between the two stations is tested (the cut
    counted just before and just after it); the first whose before/after counts match
    the change is the critical point, and the plane is put a hair (``delta``) past it
    on the side with more pieces, so that the pieces do not touch within a slab. If no
    boundary vertex fits (an interior event), the plane goes half-way between the
    stations.
    """
    if not len(change):
        return []
    step = float(stations[1] - stations[0]) if len(stations) > 1 else params.station_step
    delta = 1e-3 * step
    bhe = topo.boundary_he()
    bv = np.unique(bhe.ravel()) if len(bhe) else np.zeros(0, dtype=np.int64)
    bh = np.sort(h[bv])
    cands = []
    for k in change:
        lo, hi = np.searchsorted(bh, [stations[k], stations[k + 1]])
        cands.append(bh[lo:hi])
    allc = np.concatenate(cands) if cands else np.zeros(0)
    tests = np.unique(np.concatenate([allc - delta, allc + delta])) if len(allc) else np.zeros(0)
    tc = _cut_counts(v, tri, topo, h, tests, params.min_piece_length) if len(tests) else np.zeros(0, dtype=np.int64)
    planes = []
    for k, cand in zip(change, cands):
        before, after = counts[k], counts[k + 1]
        q = 0.5 * (stations[k] + stations[k + 1])
        for hc in cand:
            cb = tc[np.searchsorted(tests, hc - delta)]
            ca = tc[np.searchsorted(tests, hc + delta)]
            if cb == before and ca == after:
                q = hc + delta if after > before else hc - delta
                break
        planes.append(float(q))
    return planes


def _decompose_component(v, tri, params: SegmentParams, info: dict[str, Any], topo: Topology | None = None,
                         axis: int = 0):
    """Cells (list of triangle-index arrays into the returned (v, tri)) of one component,
    swept along its PCA axis ``axis`` (0: v1, the paper's; 1: v2, for a re-split)."""
    used = np.unique(tri.ravel())
    p = v[tri]
    av = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    c, axes, w = pca_frame(v[used], av.sum(axis=0))
    h = (v - c) @ axes[axis]
    h_lo, h_hi = float(h[used].min()), float(h[used].max())
    span = h_hi - h_lo
    step = max(params.station_step, span / params.max_stations)
    n_st = max(1, int(np.ceil(span / step)))
    stations = h_lo + (np.arange(n_st) + 0.5) * (span / n_st)
    topo = topo if topo is not None else Topology(tri, len(v))
    raw = _cut_counts(v, tri, topo, h, stations, params.min_piece_length)
    counts = _drop_short_runs(raw, int(round(params.min_feature / (span / n_st))) if span > 0 else 1)
    nz = np.flatnonzero(counts > 0)
    info.update(axis=[float(x) for x in axes[axis]], stations=int(n_st), station_step=float(span / n_st),
                max_pieces=int(counts.max()) if len(counts) else 0, max_raw_pieces=int(raw.max()) if len(raw) else 0)
    planes = []
    if len(nz):
        inner = counts[nz[0]:nz[-1] + 1]
        change = np.flatnonzero(inner[1:] != inner[:-1]) + nz[0]
        planes = _place_planes(v, tri, topo, h, stations, counts, change, params)
    info["critical_positions_mm"] = [float(x) for x in planes]
    if not planes:
        info.update(cells=1, reeb_merges=0, small_merges=0)
        return v, tri, [np.arange(len(tri))]
    planes = sorted(planes)
    for q in planes:
        v, tri, h = _split_along(v, tri, h, q)
    planes_a = np.asarray(planes)
    hc = h[tri].mean(axis=1)
    slab = np.searchsorted(planes_a, hc)
    topo = Topology(tri, len(v))
    hp, e_ids = topo.manifold_pairs()
    fp = hp // 3
    same = slab[fp[:, 0]] == slab[fp[:, 1]]
    g = coo_matrix((np.ones(int(same.sum())), (fp[same, 0], fp[same, 1])), shape=(len(tri), len(tri)))
    n_cells, cell = connected_components(g, directed=False)
    # deterministic cell numbering: by first triangle
    _, first = np.unique(cell, return_index=True)
    remap = np.empty(n_cells, dtype=np.int64)
    remap[np.argsort(first, kind="stable")] = np.arange(n_cells)
    cell = remap[cell]
    cell_slab = np.zeros(n_cells, dtype=np.int64)
    cell_slab[cell] = slab
    # borders across planes
    bp = fp[~same]
    be = topo.edges[e_ids[~same]]
    blen = np.linalg.norm(v[be[:, 0]] - v[be[:, 1]], axis=1)
    c1, c2 = cell[bp[:, 0]], cell[bp[:, 1]]
    lo_c, hi_c = np.minimum(c1, c2), np.maximum(c1, c2)
    key = lo_c * n_cells + hi_c
    uk, inv = np.unique(key, return_inverse=True)
    lens = np.bincount(inv, weights=blen)
    border = {(int(k // n_cells), int(k % n_cells)): float(L) for k, L in zip(uk, lens)}
    info["cells"] = int(n_cells)
    cells = _Cells(v, tri, cell, n_cells, params.max_flip_fraction)
    reeb = _reeb_merge(cells, cell_slab, border)
    small = _merge_small(cells, border, params.cell_area_threshold())
    if small:
        reeb += _reeb_merge(cells, cell_slab, border)
    info.update(reeb_merges=reeb, small_merges=small)
    grp = cells.groups()
    out = []
    for gid in np.unique(grp):
        out.append(np.flatnonzero(grp[cell] == gid))
    return v, tri, out


def _reeb_merge(cells: _Cells, cell_slab: np.ndarray, border: dict) -> int:
    """Merge groups that just continue each other across a critical plane."""
    merges = 0
    while True:
        grp = cells.groups()
        # neighbours across each plane j: left cell in slab j, right in slab j + 1
        right: dict[tuple[int, int], set] = {}
        left: dict[tuple[int, int], set] = {}
        for (a, b) in sorted(border):
            if cell_slab[a] > cell_slab[b]:
                a, b = b, a
            j = int(cell_slab[a])
            ga, gb = int(grp[a]), int(grp[b])
            if ga == gb:
                continue
            right.setdefault((ga, j), set()).add(gb)
            left.setdefault((gb, j), set()).add(ga)
        done = False
        for (ga, j) in sorted(right):
            rs = right[(ga, j)]
            if len(rs) != 1:
                continue
            gb = next(iter(rs))
            if left.get((gb, j)) != {ga}:
                continue
            if cells.union_ok(ga, gb):
                cells.union(ga, gb)
                merges += 1
                done = True
                break
        if not done:
            return merges


def _merge_small(cells: _Cells, border: dict, min_area: float, sliver_fraction: float = 0.1) -> int:
    """Merge groups below ``min_area`` into the neighbour sharing the longest border.

    The union must be a disc that projects one-to-one; a sliver (below
    ``sliver_fraction x min_area``, typically cut off in a folded or ragged region) that
    fits nowhere so is absorbed by the longest-border neighbour that already folds over
    and whose union with it is still a disc (a sliver cannot be planned alone, and a
    good segment is never spoilt by one).
    """
    merges = 0
    failed: set[int] = set()
    while True:
        grp = cells.groups()
        g_area: dict[int, float] = {}
        for c, a in enumerate(cells.area):
            g_area[int(grp[c])] = g_area.get(int(grp[c]), 0.0) + float(a)
        small = sorted((a, g) for g, a in g_area.items() if a < min_area and g not in failed)
        if not small:
            return merges
        area, g = small[0]
        nb: dict[int, float] = {}
        for (a, b), L in border.items():
            ga, gb = int(grp[a]), int(grp[b])
            if ga == gb:
                continue
            if ga == g:
                nb[gb] = nb.get(gb, 0.0) + L
            elif gb == g:
                nb[ga] = nb.get(ga, 0.0) + L
        order = [o for o, _L in sorted(nb.items(), key=lambda kv: (-kv[1], kv[0]))]
        target = next((o for o in order if cells.union_ok(g, o)), None)
        if target is None and area < sliver_fraction * min_area:
            # only into a neighbour that folds already: never spoil a good segment
            target = next((o for o in order if cells.flip_fraction(cells._members((o,))) > cells.max_flip
                           and cells.union_ok(g, o, topology_only=True)), None)
        if target is None:
            failed.add(g)
            continue
        cells.union(g, target)
        merges += 1


# --------------------------------------------------------------------------------------
# entry points


def _segment_from(vv, tt, sid, comp, params: SegmentParams, topo: Topology | None = None) -> Segment:
    """A :class:`Segment` of the compact mesh (vv, tt), with its preconditions checked."""
    chk = check_segment(vv, tt, params.max_flip_fraction, topo)
    p = vv[tt]
    av = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    c, axes, w = pca_frame(vv, av.sum(axis=0))
    local = (vv - c) @ axes.T
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vv), o3d.utility.Vector3iVector(tt.astype(np.int32)))
    m.compute_triangle_normals()
    m.compute_vertex_normals()
    extra = ("ok", "reason", "boundary_length", "area")
    return Segment(id=sid, mesh=m, area=float(chk.get("area", 0.0)), boundary_length=float(chk.get("boundary_length", 0.0)),
                   centroid=c, axes=axes, eigenvalues=w, extent=np.ptp(local, axis=0),
                   boundary_loops=int(chk.get("boundary_loops", 0)), ok=bool(chk["ok"]), reason=chk["reason"],
                   checks={k: val for k, val in chk.items() if k not in extra}, component=comp)


def _prepare(mesh: o3d.geometry.TriangleMesh, up) -> tuple[np.ndarray, np.ndarray, Topology, dict[str, Any]]:
    """(v, tri, topology, repair stats) of a manifold, consistently oriented copy of ``mesh``.

    A mesh that already is (as ``ndi-studio mesh`` writes them) is only turned to face
    ``up`` per component; any other goes through :func:`repair_mesh` (duplicates merged,
    defects removed, oriented), keeping every component and every hole.
    """
    v = np.asarray(mesh.vertices, dtype=float)
    tri = np.asarray(mesh.triangles, dtype=np.int64)
    if len(tri) and tri.min() >= 0 and tri.max() < len(v):
        used = np.zeros(len(v), dtype=bool)
        used[tri.ravel()] = True
        if used.all():
            topo = Topology(tri, len(v))
            bhe = topo.boundary_he()
            deg = np.bincount(bhe.ravel(), minlength=len(v)) if len(bhe) else np.zeros(len(v), dtype=np.int64)
            if np.all(topo.counts <= 2) and np.all(topo.consistent_pairs()) and not np.any(deg > 2):
                n_comp, labels = topo.components()
                score = np.bincount(labels, weights=(np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
                                                     @ np.asarray(up, dtype=float)), minlength=n_comp)
                down = (score < 0)[labels]
                if down.any():
                    tri = tri.copy()
                    tri[down] = tri[down][:, [0, 2, 1]]
                    topo = Topology(tri, len(v))
                return v, tri, topo, {"repaired": False, "triangles_flipped": int(down.sum())}
    fixed, st = repair_mesh(mesh, MeshParams(min_component_fraction=0.0, fill_gaps=False, up=up))
    v = np.asarray(fixed.vertices, dtype=float)
    tri = np.asarray(fixed.triangles, dtype=np.int64)
    d = st.to_dict()
    d["repaired"] = True
    return v, tri, Topology(tri, len(v)), d


def decompose(mesh: o3d.geometry.TriangleMesh, params: SegmentParams = SegmentParams()
              ) -> tuple[list[Segment], SegmentReport]:
    """Split a surface mesh (mm, base frame) into segments; see the module docstring."""
    t0 = time.perf_counter()
    if mesh is None or len(mesh.triangles) == 0:
        raise NdiError("the mesh has no faces: nothing to segment", "give a triangle mesh (`ndi-studio mesh` makes one)")
    v0 = np.asarray(mesh.vertices, dtype=float)
    if not np.isfinite(v0).all():
        raise NdiError("the mesh has NaN or infinite vertex coordinates", "re-export or re-mesh it")
    v, tri, topo, repair = _prepare(mesh, params.up)
    rep = SegmentReport(min_cell_area=params.cell_area_threshold(), min_segment_area=params.footprint_area(),
                        repair=repair)
    n_comp, labels = topo.components()
    segs: list[Segment] = []
    for comp in range(n_comp):
        if n_comp == 1:
            vc, tc, tp = v, tri, topo
        else:
            vc, tc = compact(v, tri[labels == comp])
            tp = Topology(tc, len(vc))
        info: dict[str, Any] = {"component": comp, "triangles": int(len(tc)),
                                "area_mm2": float(triangle_areas(vc, tc).sum())}
        pieces, notches = notch_cuts(vc, tc, params.notch_params())
        made = []
        if len(pieces) == 1:
            vs, ts, cells = _decompose_component(vc, tc, params, info, tp)
            if len(cells) == 1 and len(cells[0]) == len(ts) and ts is tc:
                made = [_segment_from(vc, tc, 0, comp, params, tp)]
            else:
                made = [_segment_from(*compact(vs, ts[cl]), 0, comp, params) for cl in cells]
        else:
            info["notch_cuts"] = notches
            info["pieces"] = []
            for pv, pt in pieces:
                sub: dict[str, Any] = {"triangles": int(len(pt)), "area_mm2": float(triangle_areas(pv, pt).sum())}
                vs, ts, cells = _decompose_component(pv, pt, params, sub)
                made += [_segment_from(*compact(vs, ts[cl]), 0, comp, params) for cl in cells]
                info["pieces"].append(sub)
            info.update(axis=[float(x) for x in piece_frame(vc, tc)[1][0]], cells=sum(x["cells"] for x in info["pieces"]),
                        critical_positions_mm=[x for sub in info["pieces"] for x in sub["critical_positions_mm"]])
        made = _resplit_failures(made, comp, params, rep)
        made = _absorb_slivers(made, comp, params, rep)
        # order along the component's sweep axis, then across
        ax = np.asarray(info["axis"])
        made.sort(key=lambda s: (round(float(s.centroid @ ax), 6), round(float(s.centroid[1]), 6),
                                 round(float(s.centroid[0]), 6)))
        info["segments"] = len(made)
        rep.components.append(info)
        segs.extend(made)
    for i, s in enumerate(segs):
        s.id = i
    rep.segments = len(segs)
    rep.failed = sum(not s.ok for s in segs)
    rep.seconds = time.perf_counter() - t0
    for s in segs:
        if not s.ok:
            log.warning("segment %d fails the planner's preconditions: %s", s.id, s.reason)
    return segs, rep


FALLBACK_PLANNER = "raster"


def _arrays(seg: Segment) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(seg.mesh.vertices, dtype=float), np.asarray(seg.mesh.triangles, dtype=np.int64)


def _resplit_failures(made: list[Segment], comp: int, params: SegmentParams, rep: SegmentReport) -> list[Segment]:
    """Split every segment that fails the preconditions further; what still fails (and
    is not closed) is marked for the fallback planner.

    A segment in several pieces is split into them; one with a hole, a fold-over or
    several loops is re-swept along its own PCA v2 (the first sweep ran along v1). The
    re-split is kept when it leaves less failing area than before.
    """
    out: list[Segment] = []
    for seg in made:
        if seg.ok:
            out.append(seg)
            continue
        why = seg.reason
        v, t = _arrays(seg)
        if seg.checks.get("components", 1) > 1:
            n, lab = Topology(t, len(v)).components()
            how = f"split into its {n} pieces"
            parts = [_segment_from(*compact(v, t[lab == k]), 0, comp, params) for k in range(n)]
        else:
            info: dict[str, Any] = {}
            vs, ts, cells = _decompose_component(v, t, params, info, axis=1)
            how = f"re-swept along its PCA v2 into {len(cells)} cell(s)"
            parts = [_segment_from(*compact(vs, ts[cl]), 0, comp, params) for cl in cells] if len(cells) > 1 else []
        bad_before = seg.area
        bad_after = sum(p.area for p in parts if not p.ok)
        entry = {"area_mm2": round(seg.area, 3), "centroid": [round(float(x), 3) for x in seg.centroid],
                 "reason": why, "how": how, "kept": bool(parts) and bad_after < bad_before - 1e-9}
        rep.split.append(entry)
        if not entry["kept"]:
            parts = [seg]
            entry["how"] = how + ": no better, not split"
        for p in parts:
            if p is not seg:
                p.split = f"{how}, because {why}"
            if not p.ok and p.checks.get("boundary_loops", 0) > 0:
                p.fallback = {"planner": FALLBACK_PLANNER, "reason": p.reason}
        out.extend(parts)
    return out


def _merge_pair(a: Segment, b: Segment, comp: int, params: SegmentParams) -> Segment:
    """The union of two segments sharing a seam (seam vertices coincide exactly)."""
    va, ta = _arrays(a)
    vb, tb = _arrays(b)
    allv = np.vstack([va, vb])
    uv, inv = np.unique(allv, axis=0, return_inverse=True)
    inv = inv.ravel()
    tt = np.vstack([inv[ta], inv[len(va) + tb]])
    return _segment_from(*compact(uv, tt), 0, comp, params)


def _seam_lengths(sl: Segment, others: list[Segment]) -> np.ndarray:
    """Length (mm) of the boundary of ``sl`` each of ``others`` shares."""
    v, t = _arrays(sl)
    bhe = Topology(t, len(v)).boundary_he()
    out = np.zeros(len(others))
    if not len(bhe):
        return out
    for i, o in enumerate(others):
        vo = _arrays(o)[0]
        lo, hi = vo.min(axis=0) - 1e-9, vo.max(axis=0) + 1e-9
        if np.any(v.min(axis=0) > hi) or np.any(v.max(axis=0) < lo):
            continue
        d, _ = cKDTree(vo).query(v, distance_upper_bound=1e-9)
        shared = np.isfinite(d)
        on = shared[bhe[:, 0]] & shared[bhe[:, 1]]
        out[i] = float(np.linalg.norm(v[bhe[on, 0]] - v[bhe[on, 1]], axis=1).sum())
    return out


def _absorb_slivers(made: list[Segment], comp: int, params: SegmentParams, rep: SegmentReport) -> list[Segment]:
    """No segment under one probe footprint (w x b) alone: each (smallest first) is
    merged into the neighbour sharing the longest seam, if the union still passes (or
    that neighbour failed already); else into the next; else it is dropped with a note.
    A component's only segment is kept whatever its size."""
    min_area = params.footprint_area()
    segs = list(made)
    while len(segs) > 1:
        small = sorted((s.area, i) for i, s in enumerate(segs) if s.area < min_area)
        if not small:
            break
        _, i = small[0]
        sl = segs[i]
        others = [s for j, s in enumerate(segs) if j != i]
        seam = _seam_lengths(sl, others)
        note = {"area_mm2": round(sl.area, 3), "centroid": [round(float(x), 3) for x in sl.centroid],
                "seam_mm": 0.0}
        target = None
        for j in np.lexsort((np.arange(len(others)), -seam)):
            if seam[j] <= 0:
                break
            merged = _merge_pair(others[j], sl, comp, params)
            if merged.ok or not others[j].ok:
                target, note["seam_mm"] = j, round(float(seam[j]), 3)
                break
        if target is None:
            note["reason"] = (f"sliver under one probe footprint ({params.probe_width:g} x {params.probe_breadth:g} = "
                              f"{min_area:g} mm²) with no neighbour it can join: dropped")
            rep.dropped.append(note)
            log.warning("segment of %.0f mm² at %s dropped: %s", sl.area, note["centroid"], note["reason"])
            segs = others
            continue
        nb = others[target]
        merged.split, merged.fallback = nb.split, (None if merged.ok else nb.fallback)
        if not merged.ok and merged.fallback is None and merged.checks.get("boundary_loops", 0) > 0 and \
                (nb.fallback is not None or sl.fallback is not None):
            merged.fallback = {"planner": FALLBACK_PLANNER, "reason": merged.reason}
        merged.merged_slivers = nb.merged_slivers + sl.merged_slivers + [note]
        others[target] = merged
        segs = others
    return segs


def segment_mesh(mesh: o3d.geometry.TriangleMesh, params: SegmentParams = SegmentParams()) -> list[Segment]:
    """The segments of ``mesh`` (see :func:`decompose` for the report too)."""
    return decompose(mesh, params)[0]
