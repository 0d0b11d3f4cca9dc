"""Mesh repair (also used for mesh inputs): duplicated and degenerate triangles, non-
manifold edges and vertices, small components, consistent orientation with normals up,
and the data gaps filled (a boundary loop inside the part less than w / 2 across,
triangulated on the fitted local surface) and reported. Units mm, robot base frame."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import open3d as o3d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from ..errors import NdiError
from .mesh_params import UP, MeshParams
from ..surface.topology import Topology, compact, loop_length, relabel_by_first, triangle_areas


@dataclass
class RepairStats:
    """What :func:`repair_mesh` changed."""

    duplicated_vertices_merged: int = 0
    duplicated_triangles_removed: int = 0
    degenerate_triangles_removed: int = 0
    non_manifold_edges: int = 0
    non_manifold_edge_triangles_removed: int = 0
    non_manifold_vertices: int = 0
    non_manifold_vertex_triangles_removed: int = 0
    small_components_removed: int = 0
    small_component_triangles_removed: int = 0
    triangles_flipped: int = 0
    fold_triangles_removed: int = 0
    holes_filled: int = 0
    hole_triangles_added: int = 0
    hole_vertices_added: int = 0
    max_gap_diameter: float = 0.0
    filled_gaps: list = field(default_factory=list)
    #: pinholes filled: unmeasured patches inside the part too small to be a data gap
    #: (measured points all round, within MeshParams.gap_empty_factor spacings), and
    #: their total area, mm²
    pinholes_filled: int = 0
    pinhole_area: float = 0.0
    #: (K, 3) mm, centroids of the triangles that fill data gaps (no scan point there):
    #: the planner may cross them, but the refinement's judge does not count on surface
    #: there (it may be a hole). Bridged triangles (long ones over sparse points) are
    #: not in it: the points around them measured the surface. Not in to_dict (an
    #: array; the report lists the gaps already).
    unmeasured_centroids: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        return {k: v for k, v in asdict(self).items() if k != "unmeasured_centroids"}


def _mesh(v: np.ndarray, tri: np.ndarray) -> o3d.geometry.TriangleMesh:
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(v, dtype=float)),
                                     o3d.utility.Vector3iVector(np.asarray(tri, dtype=np.int32)))


def _defects(v: np.ndarray, tri: np.ndarray, topo: Topology, st: "RepairStats", exact: bool) -> np.ndarray:
    """(T,) bool: triangles to drop so the mesh becomes manifold and fold-free.

    - a non-manifold edge (more than two triangles) keeps its two largest triangles;
    - a fold (two triangles running the same way along their shared edge: they overlap)
      loses both triangles;
    - a non-manifold vertex (several fans of triangles meeting at one vertex) keeps its
      fan of largest area. Candidates are the vertices on more than two boundary edges;
      with ``exact`` the fans of every vertex are computed (also finds a closed fan
      touching another fan).
    """
    drop = np.zeros(len(tri), dtype=bool)
    area = triangle_areas(v, tri)
    nm = np.flatnonzero(topo.counts > 2)
    if len(nm):
        st.non_manifold_edges += int(len(nm))
        he_tri = np.arange(len(topo.he_edge)) // 3
        sel = np.isin(topo.he_edge, nm)
        e_sel, t_sel = topo.he_edge[sel], he_tri[sel]
        order = np.lexsort((-area[t_sel], e_sel))  # grouped by edge, larger triangles first
        e_sel, t_sel = e_sel[order], t_sel[order]
        rank = np.arange(len(e_sel)) - np.searchsorted(e_sel, e_sel)
        extra = np.unique(t_sel[rank >= 2])
        st.non_manifold_edge_triangles_removed += int(len(extra))
        drop[extra] = True
    hp, _ = topo.manifold_pairs()
    fold = topo.he[hp[:, 0], 0] != topo.he[hp[:, 1], 1]
    if fold.any():
        ft = np.unique((hp[fold] // 3).ravel())
        st.fold_triangles_removed += int((~drop[ft]).sum())
        drop[ft] = True
    bhe = topo.boundary_he()
    deg = np.bincount(bhe.ravel(), minlength=len(v)) if len(bhe) else np.zeros(len(v), dtype=np.int64)
    if exact or np.any(deg > 2):
        nmv, fans = topo.non_manifold_vertices()
        if len(nmv):
            st.non_manifold_vertices += int(len(nmv))
            corner_v = topo.tri.ravel()
            bad = np.isin(corner_v, nmv)
            c_idx = np.flatnonzero(bad)
            fan_area = np.bincount(fans[c_idx], weights=np.repeat(area, 3)[c_idx], minlength=int(fans.max()) + 1)
            order = np.lexsort((fans[c_idx], -fan_area[fans[c_idx]], corner_v[c_idx]))
            cs = c_idx[order]
            first = np.ones(len(cs), dtype=bool)
            first[1:] = corner_v[cs[1:]] != corner_v[cs[:-1]]
            best = np.full(len(v), -1, dtype=np.int64)
            best[corner_v[cs[first]]] = fans[cs[first]]
            minor = np.unique(c_idx[fans[c_idx] != best[corner_v[c_idx]]] // 3)
            st.non_manifold_vertex_triangles_removed += int((~drop[minor]).sum())
            drop[minor] = True
    return drop


def _make_manifold(v, tri, st: "RepairStats", rounds: int = 6, flags: np.ndarray | None = None):
    """Drop defect triangles (see :func:`_defects`) until none are left; the last round is
    exact. Returns (triangles, topology), and the kept entries of the per-triangle
    ``flags`` third when given."""
    topo = Topology(tri, len(v))
    for r in range(rounds):
        drop = _defects(v, tri, topo, st, exact=(r > 0))
        if not drop.any():
            if r > 0:
                break
            drop = _defects(v, tri, topo, st, exact=True)
            if not drop.any():
                break
        tri = tri[~drop]
        if flags is not None:
            flags = flags[~drop]
        if len(tri) == 0:
            raise NdiError("nothing is left of the mesh after removing non-manifold pieces",
                           "the input is not a surface mesh")
        topo = Topology(tri, len(v))
    return (tri, topo) if flags is None else (tri, topo, flags)


def orient_up(v: np.ndarray, tri: np.ndarray, up=UP, vertex_normals: np.ndarray | None = None
              ) -> tuple[np.ndarray, int]:
    """Orient triangles consistently, facing ``up``; returns (triangles, number flipped).

    With ``vertex_normals`` (oriented point normals, as for a meshed scan) each
    triangle is turned to agree with the sum of its vertex normals. Without, the
    orientation is propagated over a breadth-first spanning tree of the face graph
    (parity to the root by pointer jumping, vectorised) and each component is then
    turned so its area-weighted normal points along ``up``. Edges still inconsistent
    afterwards are folds (overlapping triangles); see :func:`repair_mesh`.
    """
    tri = np.asarray(tri, dtype=np.int64).copy()
    up = np.asarray(up, dtype=float)
    p = v[tri]
    cr = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    if vertex_normals is not None:
        ref = np.asarray(vertex_normals, dtype=float)[tri].sum(axis=1)
        flip = np.einsum("ij,ij->i", cr, ref) < 0
        tri[flip] = tri[flip][:, [0, 2, 1]]
        return tri, int(flip.sum())
    flip = np.zeros(len(tri), dtype=bool)
    topo = Topology(tri, len(v))
    hp, _ = topo.manifold_pairs()
    if len(hp):
        inconsistent = topo.he[hp[:, 0], 0] != topo.he[hp[:, 1], 1]
        if inconsistent.any():
            fp = hp // 3
            n_tri = len(tri)
            # keep one pair per triangle couple (two triangles can share two edges in a fold)
            key = np.minimum(fp[:, 0], fp[:, 1]) * n_tri + np.maximum(fp[:, 0], fp[:, 1])
            _, first = np.unique(key, return_index=True)
            fp, inconsistent = fp[first], inconsistent[first]
            g = coo_matrix((inconsistent.astype(np.int8) + 1, (fp[:, 0], fp[:, 1])), shape=(n_tri, n_tri)).tocsr()
            g = (g + g.T).tocsr()
            _, labels = connected_components(g, directed=False)
            roots = np.unique(relabel_by_first(labels), return_index=True)[1]
            pred = np.arange(n_tri)
            for r in roots:
                _, pr = breadth_first_order(g, int(r), directed=False, return_predecessors=True)
                sel = pr >= 0
                pred[sel] = pr[sel]
            nodes = np.flatnonzero(pred != np.arange(n_tri))
            par = np.zeros(n_tri, dtype=np.int8)
            par[nodes] = (np.asarray(g[nodes, pred[nodes]]).ravel() - 1).astype(np.int8)
            anc = pred.copy()
            while True:
                par = par ^ par[anc]
                nxt = anc[anc]
                if np.array_equal(nxt, anc):
                    break
                anc = nxt
            flip = par.astype(bool)
            tri[flip] = tri[flip][:, [0, 2, 1]]
            cr[flip] *= -1.0
            topo = Topology(tri, len(v))
    n_comp, labels = topo.components()
    score = np.bincount(labels, weights=cr @ up, minlength=n_comp)
    down = (score < 0)[labels]
    tri[down] = tri[down][:, [0, 2, 1]]
    return tri, int((flip ^ down).sum())


def loop_diameter(p: np.ndarray, limit: float = np.inf) -> float:
    """Largest distance between two of the points ``p`` (M, 3); ``limit`` or more is
    returned as soon as the bounding box shows it is reached (no pairwise work)."""
    if len(p) < 2:
        return 0.0
    box = float(np.ptp(p, axis=0).max())
    if box >= limit:
        return box
    d = p[:, None, :] - p[None, :, :]
    return float(np.sqrt(np.einsum("ijk,ijk->ij", d, d).max()))


def _inside_polygon(q: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(N,) bool: 2-D points q inside the closed polygon poly (M, 2), even-odd rule."""
    a, b = poly, np.roll(poly, -1, axis=0)
    ya, yb = a[None, :, 1], b[None, :, 1]
    y = q[:, 1:2]
    straddle = (ya > y) != (yb > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[None, :, 0] + (y - ya) * (b[None, :, 0] - a[None, :, 0]) / (yb - ya)
    return (straddle & (q[:, :1] < xc)).sum(axis=1) % 2 == 1


def _dist_to_polygon(q: np.ndarray, poly: np.ndarray) -> np.ndarray:
    a, b = poly[None], np.roll(poly, -1, axis=0)[None]
    ab = b - a
    t = np.clip(np.einsum("ijk,ijk->ij", q[:, None] - a, ab) / np.maximum(np.einsum("ijk,ijk->ij", ab, ab), 1e-300),
                0.0, 1.0)
    d = q[:, None] - (a + t[..., None] * ab)
    return np.sqrt(np.einsum("ijk,ijk->ij", d, d).min(axis=1))


def _simple_polygon(poly: np.ndarray) -> bool:
    m = len(poly)
    a0, a1 = poly, np.roll(poly, -1, axis=0)
    i, j = np.triu_indices(m, 2)
    keep = ~((i == 0) & (j == m - 1))
    i, j = i[keep], j[keep]

    def orient(p, q, r):
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])
    d1, d2 = orient(a0[j], a1[j], a0[i]), orient(a0[j], a1[j], a1[i])
    d3, d4 = orient(a0[i], a1[i], a0[j]), orient(a0[i], a1[i], a1[j])
    return not bool(np.any((d1 * d2 < 0) & (d3 * d4 < 0)))


def _loop_frame(v: np.ndarray, tri: np.ndarray, lp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(origin, frame rows e1 e2 normal, the surrounding vertices (V,) bool) of a hole's
    loop: the normal is the area-weighted normal of the triangles on the loop vertices
    and one ring more."""
    P = v[lp]
    # surrounding mesh: triangles on the loop vertices, then one ring more
    on = np.zeros(len(v), dtype=bool)
    on[lp] = True
    near_t = on[tri].any(axis=1)
    ring = np.zeros(len(v), dtype=bool)
    ring[tri[near_t].ravel()] = True
    near_t2 = ring[tri].any(axis=1)
    sup = np.zeros(len(v), dtype=bool)
    sup[tri[near_t2].ravel()] = True
    pn = v[tri[near_t2]]
    nrm = np.cross(pn[:, 1] - pn[:, 0], pn[:, 2] - pn[:, 0]).sum(axis=0)
    if np.linalg.norm(nrm) < 1e-12:
        nrm = np.linalg.svd(P - P.mean(axis=0))[2][2]
    nrm = nrm / np.linalg.norm(nrm)
    o = P.mean(axis=0)
    e1 = P[np.argmax(np.linalg.norm(P - o, axis=1))] - o
    e1 = e1 - (e1 @ nrm) * nrm
    e1 = e1 / max(np.linalg.norm(e1), 1e-300)
    e2 = np.cross(nrm, e1)
    frame = np.vstack([e1, e2, nrm])
    return o, frame, sup


def _disc_triangles(pts2: np.ndarray, q: np.ndarray, n: int, n_grid: int) -> np.ndarray | None:
    """The Delaunay triangles of the loop ``q`` (n, 2) and its grid points (inside the
    loop, oriented to run each loop edge backwards) if they form a disc; else None."""
    from scipy.spatial import Delaunay, QhullError

    fan = None
    try:
        dl = Delaunay(pts2).simplices.astype(np.int64)
    except QhullError:  # degenerate (collinear) input: the fan below
        dl = np.zeros((0, 3), dtype=np.int64)
    if len(dl):
        c = pts2[dl].mean(axis=1)
        dl = dl[_inside_polygon(c, q)]
    if len(dl) == n + 2 * n_grid - 2:
        # orient counter-clockwise in 2-D, then check the loop edges and the disc
        a2 = pts2[dl]
        ccw = ((a2[:, 1, 0] - a2[:, 0, 0]) * (a2[:, 2, 1] - a2[:, 0, 1])
               - (a2[:, 1, 1] - a2[:, 0, 1]) * (a2[:, 2, 0] - a2[:, 0, 0])) > 0
        dl[~ccw] = dl[~ccw][:, [0, 2, 1]]
        topo = Topology(dl, len(pts2))
        bhe = topo.boundary_he()
        ring_fwd = np.column_stack([np.arange(n), (np.arange(n) + 1) % n])
        fk = set(map(tuple, bhe.tolist()))
        if np.all(topo.counts <= 2) and len(bhe) == n:
            if all((int(b), int(a)) in fk for a, b in ring_fwd):
                fan = dl  # already runs each loop edge backwards
            elif all((int(a), int(b)) in fk for a, b in ring_fwd):
                fan = dl[:, [0, 2, 1]]
    return fan


def fill_loop(v: np.ndarray, tri: np.ndarray, loop: np.ndarray, spacing: float, vertex_tris=None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Triangulate the hole bounded by ``loop`` (vertex ids, in the direction of the mesh's
    boundary half-edges) so that it follows the surface; returns (new vertices (K, 3),
    new triangles over the old and new vertices, ids from ``len(v)`` for the new).

    The loop and the mesh around it (the triangles touching the loop and their
    neighbours) give a local frame (normal: their area-weighted normal); the loop is
    projected onto its plane, points on a grid of ``spacing`` pitch are placed inside
    (at least 0.6 spacing from the loop) and lifted onto a quadratic fitted to the
    surrounding vertices, and loop plus grid are Delaunay-triangulated, keeping the
    triangles inside the loop. If that is not a valid disc (a loop whose projection
    crosses itself), the loop is fanned around its centroid instead. Deterministic.
    """
    lp = np.asarray(loop, dtype=np.int64)
    n = len(lp)
    if n == 3:
        return np.zeros((0, 3)), np.array([[lp[2], lp[1], lp[0]]], dtype=np.int64)
    P = v[lp]
    o, frame, sup = _loop_frame(v, tri, lp)
    nrm = frame[2]
    q = (P - o) @ frame[:2].T
    fan = None
    ok2d = _simple_polygon(q)
    if ok2d:
        lo, hi = q.min(axis=0), q.max(axis=0)
        gx = np.arange(lo[0] + 0.5 * spacing, hi[0], spacing)
        gy = np.arange(lo[1] + 0.5 * spacing, hi[1], spacing)
        g = np.column_stack([a.ravel() for a in np.meshgrid(gx, gy)]) if len(gx) and len(gy) else np.zeros((0, 2))
        if len(g):
            g = g[_inside_polygon(g, q)]
        if len(g):
            g = g[_dist_to_polygon(g, q) >= 0.6 * spacing]
        # heights: quadratic (or plane) through the surrounding vertices, in the local frame
        S = (v[sup] - o) @ frame.T
        x, y = S[:, 0], S[:, 1]
        A = np.column_stack([np.ones_like(x), x, y, x * x, x * y, y * y]) if len(S) >= 12 else \
            np.column_stack([np.ones_like(x), x, y])
        coef = np.linalg.lstsq(A, S[:, 2], rcond=None)[0]
        gxv, gyv = g[:, 0], g[:, 1]
        B = (np.column_stack([np.ones_like(gxv), gxv, gyv, gxv * gxv, gxv * gyv, gyv * gyv])[:, :len(coef)])
        new_v = o + g @ frame[:2] + (B @ coef)[:, None] * nrm
        pts2 = np.vstack([q, g])
        fan = _disc_triangles(pts2, q, n, len(g))
        if fan is not None:
            ids = np.concatenate([lp, len(v) + np.arange(len(g))])
            return new_v, ids[fan]
    # fallback: a fan around the loop centroid
    return o[None, :], np.column_stack([np.roll(lp, -1), lp, np.full(n, len(v))])  # (b, a, centre)


def _fill_gaps(v: np.ndarray, tri: np.ndarray, max_diameter: float, spacing: float, topo: Topology | None = None):
    """Fill the boundary loops inside the part (never a component's longest: its
    outline) less than ``max_diameter`` across; returns (vertices, triangles, holes
    filled, triangles added, vertices added). The added triangles are the last ones."""
    if max_diameter <= 0 or len(tri) == 0:
        return v, tri, 0, 0, 0
    topo = topo if topo is not None else Topology(tri, len(v))
    loops = topo.boundary_loops()
    if not loops:
        return v, tri, 0, 0, 0
    n_comp, labels = topo.components()
    vert_comp = np.full(len(v), -1, dtype=np.int64)
    vert_comp[tri.ravel()] = np.repeat(labels, 3)
    lengths = np.array([loop_length(v, lp) for lp in loops])
    comp_of_loop = np.array([vert_comp[lp[0]] for lp in loops])
    longest = np.full(n_comp, -1)
    for i in np.argsort(-lengths, kind="stable"):
        if longest[comp_of_loop[i]] < 0:
            longest[comp_of_loop[i]] = i
    new_v, new_t = [], []
    nv = len(v)
    filled = 0
    for i, lp in enumerate(loops):
        if i == longest[comp_of_loop[i]] or len(lp) < 3:
            continue
        if lengths[i] >= np.pi * max_diameter * 4 or loop_diameter(v[lp], max_diameter) >= max_diameter:
            continue  # a real hole (the perimeter test only saves work on long ragged loops)
        filled += 1
        base = nv + sum(len(x) for x in new_v)
        vv = np.vstack([v, *new_v]) if new_v else v
        add_v, add_t = fill_loop(vv, tri, lp, spacing)
        new_v.append(add_v)
        new_t.append(add_t)
        assert base == len(vv)
    if not filled:
        return v, tri, 0, 0, 0
    v2 = np.vstack([v, *new_v])
    t_add = np.vstack(new_t)
    return v2, np.vstack([tri, t_add]), filled, len(t_add), len(v2) - nv


def _far_points(v: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Per triangle the points farthest from its corners: the centroid, the edge
    midpoints and the circumcentre where it lies inside (a triangle ball pivoting
    stretched over a hole has its circumcentre in the hole's middle)."""
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    ab, ac = b - a, c - a
    n = np.cross(ab, ac)
    nn = np.einsum("ij,ij->i", n, n)
    ok = nn > 1e-18
    cc = a + (np.cross(n, ab) * np.einsum("ij,ij->i", ac, ac)[:, None]
              + np.cross(ac, n) * np.einsum("ij,ij->i", ab, ab)[:, None]) / (2.0 * np.where(ok, nn, 1.0))[:, None]
    # barycentric test: inside when every sub-triangle has the normal's orientation
    inside = ok.copy()
    for p, q in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(q - p, cc - p), n) >= 0
    pts = [(a + b + c) / 3.0, (a + b) / 2.0, (b + c) / 2.0, (c + a) / 2.0, cc[inside]]
    return np.concatenate(pts)


def _gap_records(v: np.ndarray, tri: np.ndarray, unmeasured: np.ndarray, measured: np.ndarray, spacing: float,
                 params: MeshParams, st: RepairStats) -> list[dict[str, Any]]:
    """The clusters of ``unmeasured`` triangles that lie inside the part (no vertex on
    the boundary) where the scanner did not measure — some point of the cluster lies
    over ``params.gap_empty_factor × spacing`` from every ``measured`` vertex ((V,)
    bool), or the cluster covers over ``params.gap_area_factor × spacing²`` — as
    {centre, area, diameter_mm}, sorted by centre (deterministic). The smaller ones are
    pinholes of the meshing: counted in ``st``, not listed."""
    from scipy.spatial import cKDTree

    idx = np.flatnonzero(unmeasured)
    if not len(idx) or not measured.any():
        return []
    tree = cKDTree(v[measured])
    topo = Topology(tri, len(v))
    bhe = topo.boundary_he()
    on_b = np.zeros(len(v), dtype=bool)
    on_b[bhe.ravel()] = True
    sub = tri[idx]
    n, lab = Topology(sub, len(v)).components()
    area = triangle_areas(v, sub)
    cen = v[sub].mean(axis=1)
    out = []
    for k in range(n):
        sel = lab == k
        vid = np.unique(sub[sel].ravel())
        if on_b[vid].any():
            continue
        d = loop_diameter(v[vid])
        a = float(area[sel].sum())
        empty = float(tree.query(_far_points(v, sub[sel]), workers=-1)[0].max())
        if empty < params.gap_empty_factor * spacing and a < params.gap_area_factor * spacing ** 2:
            st.pinholes_filled += 1
            st.pinhole_area += a
            continue
        c = (cen[sel] * area[sel, None]).sum(axis=0) / max(a, 1e-300)
        out.append({"centre": [round(float(x), 3) for x in c], "area": round(a, 3), "diameter_mm": round(d, 3)})
    out.sort(key=lambda g: tuple(g["centre"]))
    return out


def _fill_data_gaps(v: np.ndarray, tri: np.ndarray, topo: Topology, max_d: float, s: float, st: RepairStats):
    """(vertices, triangles, filled (T,) bool): the data gaps under ``max_d`` across
    filled, twice (a fill can expose a defect whose removal leaves a new small hole)."""
    filled = np.zeros(len(tri), dtype=bool)
    for _ in range(2):
        n0 = len(tri)
        v, tri, nf, nt, nvv = _fill_gaps(v, tri, max_d, s, topo)
        filled = np.concatenate([filled, np.ones(len(tri) - n0, dtype=bool)])
        st.holes_filled += nf
        st.hole_triangles_added += nt
        st.hole_vertices_added += nvv
        if not nf:
            break
        before = len(tri)
        tri, topo, filled = _make_manifold(v, tri, st, flags=filled)
        if len(tri) == before:
            break
    return v, tri, filled


def repair_mesh(mesh: o3d.geometry.TriangleMesh, params: MeshParams = MeshParams(),
                spacing: float | None = None, vertex_normals: np.ndarray | None = None, bridged: bool = False
                ) -> tuple[o3d.geometry.TriangleMesh, RepairStats]:
    """Clean a triangle mesh for planning (see the module docstring); returns a new mesh.

    ``bridged``: the mesh was ball-pivoted from points ``spacing`` apart, so triangles
    much longer than that span unmeasured ground (reported with the filled gaps).

    ``vertex_normals`` (V, 3), oriented, if known (a meshed scan's point normals): used
    to orient each triangle; otherwise orientation is propagated over the mesh.
    """
    st = RepairStats()
    up = np.asarray(params.up, dtype=float)
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices)),
                                  o3d.utility.Vector3iVector(np.asarray(mesh.triangles)))
    nv0 = len(m.vertices)
    if vertex_normals is not None:
        m.vertex_normals = o3d.utility.Vector3dVector(np.asarray(vertex_normals, dtype=float))
    m.remove_duplicated_vertices()
    st.duplicated_vertices_merged = nv0 - len(m.vertices)
    vn = np.asarray(m.vertex_normals).copy() if vertex_normals is not None else None
    nt0 = len(m.triangles)
    m.remove_duplicated_triangles()
    st.duplicated_triangles_removed = nt0 - len(m.triangles)
    v = np.asarray(m.vertices, dtype=float).copy()
    tri = np.asarray(m.triangles, dtype=np.int64).copy()
    if len(tri) == 0:
        raise NdiError("the mesh has no faces", "give a triangle mesh or a point cloud with enough points")
    # degenerate: repeated index or (near-)zero area
    area = triangle_areas(v, tri)
    ref = float(np.median(area[area > 0])) if np.any(area > 0) else 0.0
    bad = (tri[:, 0] == tri[:, 1]) | (tri[:, 1] == tri[:, 2]) | (tri[:, 2] == tri[:, 0]) | (area <= 1e-9 * ref)
    st.degenerate_triangles_removed = int(bad.sum())
    tri = tri[~bad]
    if len(tri) == 0:
        raise NdiError("every triangle of the mesh is degenerate (zero area)", "check the mesh export")
    used = np.zeros(len(v), dtype=bool)
    used[tri.ravel()] = True
    if vn is not None:
        vn = vn[used]
    v, tri = compact(v, tri)
    tri, st.triangles_flipped = orient_up(v, tri, up, vn)
    tri, topo = _make_manifold(v, tri, st)
    # small components
    n_comp, labels = topo.components()
    comp_area = np.bincount(labels, weights=triangle_areas(v, tri), minlength=n_comp)
    small = comp_area < params.min_component_fraction * comp_area.max()
    if small.any():
        drop = small[labels]
        st.small_components_removed = int(small.sum())
        st.small_component_triangles_removed = int(drop.sum())
        tri = tri[~drop]
        topo = Topology(tri, len(v))
    # data gaps (twice: a fill can expose a defect whose removal leaves a new small hole)
    s = spacing if spacing is not None else float(np.median(np.linalg.norm(v[tri[:, 0]] - v[tri[:, 1]], axis=1)))
    max_d = params.max_gap_diameter()
    st.max_gap_diameter = float(max_d)
    n_measured = len(v)
    v, tri, filled = _fill_data_gaps(v, tri, topo, max_d, s, st)
    used = np.zeros(len(v), dtype=bool)
    used[tri.ravel()] = True
    measured = (np.arange(len(v)) < n_measured)[used]        # the vertices that are points, not fill
    v, tri = compact(v, tri)
    unmeasured = filled
    if bridged:
        p = v[tri]
        longest = np.max(np.linalg.norm(p - np.roll(p, -1, axis=1), axis=2), axis=1)
        unmeasured = unmeasured | (longest > params.bridge_factor * s)
    st.filled_gaps = _gap_records(v, tri, unmeasured, measured, s, params, st) if max_d > 0 else []
    st.pinhole_area = round(st.pinhole_area, 3)
    st.unmeasured_centroids = v[tri[filled]].mean(axis=1) if filled.any() else np.zeros((0, 3))
    out = _mesh(v, tri)
    out.compute_triangle_normals()
    out.compute_vertex_normals()
    return out, st
