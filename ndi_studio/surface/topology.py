"""Topology helpers of a triangle mesh (triangles as (T, 3) int arrays over n vertices):
edges, face adjacency, components, boundary loops, areas and normals; shared by
meshing, cleaning and segmentation. Units mm, mm²."""

from __future__ import annotations

from typing import Sequence

import numpy as np
import open3d as o3d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..errors import NdiError


class Topology:
    """Edge structure of a triangle array, computed once (vectorised).

    Half-edge ``h = 3 t + k`` runs from ``tri[t, k]`` to ``tri[t, (k + 1) % 3]``.
    ``edges`` (E, 2) are the unique undirected edges (sorted pairs), ``he_edge`` (3T,)
    the edge of each half-edge, ``counts`` (E,) the triangles on each edge.
    """

    def __init__(self, tri: np.ndarray, n_vertices: int):
        tri = np.ascontiguousarray(tri, dtype=np.int64).reshape(-1, 3)
        self.tri, self.nv = tri, int(n_vertices)
        he = tri[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        self.he = he
        key = np.minimum(he[:, 0], he[:, 1]) * np.int64(self.nv) + np.maximum(he[:, 0], he[:, 1])
        order = np.argsort(key, kind="stable")
        sk = key[order]
        start = np.ones(len(sk), dtype=bool)
        start[1:] = sk[1:] != sk[:-1]
        eid = np.cumsum(start) - 1
        self.he_edge = np.empty(len(he), dtype=np.int64)
        self.he_edge[order] = eid
        self.counts = np.bincount(eid, minlength=int(eid[-1]) + 1 if len(eid) else 0)
        uk = sk[start]
        self.edges = np.column_stack([uk // self.nv, uk % self.nv])
        self._order, self._starts = order, np.flatnonzero(start)

    @property
    def n_triangles(self) -> int:
        return len(self.tri)

    def manifold_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """(half-edge pairs (P, 2), edge ids (P,)) of the edges shared by exactly two triangles."""
        e = np.flatnonzero(self.counts == 2)
        s = self._starts[e]
        return np.column_stack([self._order[s], self._order[s + 1]]), e

    def face_pairs(self) -> np.ndarray:
        return self.manifold_pairs()[0] // 3

    def boundary_he(self) -> np.ndarray:
        """Directed boundary half-edges (B, 2)."""
        return self.he[self.counts[self.he_edge] == 1]

    def components(self) -> tuple[int, np.ndarray]:
        """(n, labels (T,)) of edge-connected components, numbered by first triangle."""
        n_tri = len(self.tri)
        if n_tri == 0:
            return 0, np.zeros(0, dtype=np.int64)
        fp = self.face_pairs()
        g = coo_matrix((np.ones(len(fp)), (fp[:, 0], fp[:, 1])), shape=(n_tri, n_tri))
        n, labels = connected_components(g, directed=False)
        return int(n), relabel_by_first(labels)

    def consistent_pairs(self) -> np.ndarray:
        """(P,) bool: the two triangles of each manifold edge traverse it in opposite directions."""
        hp, _ = self.manifold_pairs()
        return self.he[hp[:, 0], 0] == self.he[hp[:, 1], 1]

    def corner_fans(self) -> tuple[int, np.ndarray]:
        """(n_fans, fan label of each corner (3T,)): corners joined across manifold edges."""
        hp, _ = self.manifold_pairs()
        tri, he = self.tri, self.he
        links = []
        for end in (0, 1):  # the edge's start and end vertex as seen from the first half-edge
            x = he[hp[:, 0], end]
            h1, h2 = hp[:, 0], hp[:, 1]
            c1 = h1 if end == 0 else 3 * (h1 // 3) + (h1 % 3 + 1) % 3
            c2 = np.where(tri.ravel()[h2] == x, h2, 3 * (h2 // 3) + (h2 % 3 + 1) % 3)
            links.append(np.column_stack([c1, c2]))
        lk = np.vstack(links)
        n = 3 * len(tri)
        g = coo_matrix((np.ones(len(lk)), (lk[:, 0], lk[:, 1])), shape=(n, n))
        n_fans, labels = connected_components(g, directed=False)
        return int(n_fans), labels

    def non_manifold_vertices(self) -> tuple[np.ndarray, np.ndarray]:
        """(vertex ids with more than one fan, fan label of each corner)."""
        n_fans, labels = self.corner_fans()
        fan_vertex = np.zeros(n_fans, dtype=np.int64)
        fan_vertex[labels] = self.tri.ravel()
        per_vertex = np.bincount(fan_vertex, minlength=self.nv)
        return np.flatnonzero(per_vertex > 1), labels

    def boundary_loop_count(self) -> tuple[int, bool]:
        """(number of boundary loops, every boundary vertex on exactly two boundary edges)."""
        he = self.boundary_he()
        if len(he) == 0:
            return 0, True
        verts, inv = np.unique(he.ravel(), return_inverse=True)
        inv = inv.reshape(-1, 2)
        g = coo_matrix((np.ones(len(he)), (inv[:, 0], inv[:, 1])), shape=(len(verts), len(verts)))
        n, _ = connected_components(g, directed=False)
        deg = np.bincount(inv.ravel(), minlength=len(verts))
        return int(n), bool(np.all(deg == 2))

    def boundary_loops(self) -> list[np.ndarray]:
        """Ordered boundary loops (vertex index arrays), in the direction of their half-edges.

        Meant for repaired meshes (manifold, consistently oriented). At a vertex with
        two outgoing boundary edges the walk takes the first, so a loop may come out
        as an open chain there.
        """
        he = self.boundary_he()
        if len(he) == 0:
            return []
        he = he[np.argsort(he[:, 0], kind="stable")]
        first = np.ones(len(he), dtype=bool)
        first[1:] = he[1:, 0] != he[:-1, 0]
        nxt = np.full(self.nv, -1, dtype=np.int64)
        nxt[he[first, 0]] = he[first, 1]
        visited = np.zeros(self.nv, dtype=bool)
        loops = []
        for start in he[first, 0].tolist():
            if visited[start]:
                continue
            loop = []
            v = start
            while v >= 0 and not visited[v]:
                visited[v] = True
                loop.append(v)
                v = int(nxt[v])
            if len(loop) >= 2:
                loops.append(np.asarray(loop, dtype=np.int64))
        return loops


def relabel_by_first(labels: np.ndarray) -> np.ndarray:
    """Renumber labels 0.. in order of first appearance (deterministic, input order)."""
    uniq, first = np.unique(labels, return_index=True)
    order = np.argsort(first, kind="stable")
    remap = np.empty(len(uniq), dtype=np.int64)
    remap[order] = np.arange(len(uniq))
    return remap[np.searchsorted(uniq, labels)]


def triangle_components(tri: np.ndarray, n_vertices: int) -> tuple[int, np.ndarray]:
    """(n, labels (T,)) of edge-connected triangle components."""
    return Topology(tri, n_vertices).components()


def triangle_areas(v: np.ndarray, tri: np.ndarray) -> np.ndarray:
    p = v[tri]
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


def triangle_normals(v: np.ndarray, tri: np.ndarray) -> np.ndarray:
    p = v[tri]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def loop_length(v: np.ndarray, loop: np.ndarray) -> float:
    p = v[loop]
    return float(np.linalg.norm(p - np.roll(p, -1, axis=0), axis=1).sum())


def compact(v: np.ndarray, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop unreferenced vertices (keeping order); returns (vertices, reindexed triangles)."""
    used = np.zeros(len(v), dtype=bool)
    used[np.asarray(tri).ravel()] = True
    remap = np.cumsum(used) - 1
    return v[used], remap[tri]


def mesh_arrays(mesh) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(mesh, o3d.geometry.TriangleMesh):
        return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.triangles, dtype=np.int64)
    if isinstance(mesh, o3d.t.geometry.TriangleMesh):
        return mesh.vertex.positions.numpy().astype(float), mesh.triangle.indices.numpy().astype(np.int64)
    raise NdiError(f"a segment must be an Open3D TriangleMesh, got {type(mesh).__name__}",
                   "read it with ndi_studio.meshio.read_triangle_mesh")


def union_arrays(meshes: Sequence) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, triangles, segment index of each triangle) of all segments together,
    side by side (seam vertices are not merged): the surface a footprint over a seam
    meets, where the water column holds on the neighbouring segment."""
    vs, ts, owner, off = [], [], [], 0
    for k, m in enumerate(meshes):
        v, t = mesh_arrays(m)
        vs.append(v)
        ts.append(t + off)
        owner.append(np.full(len(t), k, dtype=np.int64))
        off += len(v)
    return np.concatenate(vs), np.concatenate(ts), np.concatenate(owner)
