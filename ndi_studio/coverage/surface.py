"""The surface the coverage model is evaluated on, precomputed once per mesh.

:class:`SurfaceModel` holds everything the judge needs about a triangle mesh and
that does not depend on the plan: per-triangle centroids (the model's surface
points), areas (the weights) and unit normals, a ``cKDTree`` on the centroids, an
Open3D ``RaycastingScene`` of the mesh, and the boundary edges (edges used by
exactly one triangle: the outer boundary and hole rims). Build it once and reuse it
for every pass you judge, e.g. in a refinement loop.

Units and frames: millimetres, in the frame of the mesh (the robot base frame for
plans). Per-triangle arrays follow the order of ``mesh.triangles`` exactly, so a
caller can colour its own mesh with them.

Vertices that coincide exactly are merged before the boundary edges are found (STL
files repeat every vertex per triangle); geometry is not otherwise changed.
Triangles of zero area get weight 0 and a zero normal and are left out of the
raycasting scene.
"""

from __future__ import annotations

import itertools

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from ..errors import NdiError
from ..geometry import boundary_edges as _boundary_edges, unique_rows


class SurfaceModel:
    """Plan-independent precomputation of a triangle mesh for the coverage model.

    Attributes (T triangles, V merged vertices, S boundary edges):
      vertices (V, 3) float64 mm; triangles (T, 3) int64 into ``vertices``;
      centroids (T, 3), normals (T, 3) unit (zero for degenerate triangles),
      areas (T,) mm²; total_area mm²; tree: cKDTree on centroids;
      scene: o3d.t.geometry.RaycastingScene of the non-degenerate triangles;
      scene_to_triangle (K,) maps scene primitive ids to triangle indices;
      boundary_edges (S, 2) vertex index pairs; boundary_segments (S, 2, 3) mm;
      support (T,) bool: triangles the water column may stand on.

    ``support`` (optional, (T,) bool): triangles that count as area to inspect but not
    as ground for the water column (the ray casts and the normal under the pose see
    only supported triangles) — a filled data gap, which may be a hole in the part.
    Default: every triangle supports.
    """

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray, support: np.ndarray | None = None):
        v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        if len(t) == 0:
            raise NdiError("the surface mesh has no triangles", "give a triangle mesh of the part surface")
        if len(v) == 0 or t.min() < 0 or t.max() >= len(v):
            raise NdiError("the surface mesh has triangle indices outside its vertex list",
                           "repair or re-export the mesh")
        if not np.isfinite(v).all():
            raise NdiError("the surface mesh has NaN or infinite vertex coordinates", "clean the mesh")
        # merge exactly coincident vertices (deterministic: np.unique sorts)
        uniq, inverse = unique_rows(v, return_inverse=True)
        self.vertices = uniq
        self.triangles = inverse.reshape(-1)[t]
        p0, p1, p2 = (self.vertices[self.triangles[:, k]] for k in range(3))
        cross = np.cross(p1 - p0, p2 - p0)
        norm = np.linalg.norm(cross, axis=1)
        self.areas = 0.5 * norm
        self.total_area = float(self.areas.sum())
        if not self.total_area > 0:
            raise NdiError("the surface mesh has no triangle with non-zero area",
                           "give a triangle mesh of the part surface")
        valid = norm > 0
        self.normals = np.zeros_like(cross)
        self.normals[valid] = cross[valid] / norm[valid, None]
        self.centroids = (p0 + p1 + p2) / 3.0
        self.tree = cKDTree(self.centroids)
        if support is None:
            self.support = np.ones(len(t), dtype=bool)
        else:
            self.support = np.asarray(support, dtype=bool).reshape(-1)
            if len(self.support) != len(t):
                raise ValueError(f"support has {len(self.support)} entries for {len(t)} triangles")
        ground = valid & self.support
        if not ground.any():
            raise NdiError("no triangle of the surface mesh can support the water column",
                           "give a mesh with measured surface")
        self.scene_to_triangle = np.flatnonzero(ground)
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor(self.vertices.astype(np.float32)),
            o3d.core.Tensor(self.triangles[ground].astype(np.uint32)),
        )
        self.boundary_edges = _boundary_edges(self.triangles)
        self.boundary_segments = self.vertices[self.boundary_edges]
        self._band_cache: dict[float, np.ndarray] = {}

    @classmethod
    def from_mesh(cls, mesh: o3d.geometry.TriangleMesh) -> "SurfaceModel":
        """Build from an Open3D legacy TriangleMesh (coordinates in mm)."""
        if not isinstance(mesh, o3d.geometry.TriangleMesh):
            raise TypeError(f"expected open3d.geometry.TriangleMesh, got {type(mesh).__name__}")
        return cls(np.asarray(mesh.vertices), np.asarray(mesh.triangles))

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    def to_mesh(self) -> o3d.geometry.TriangleMesh:
        """The (vertex-merged) surface as a legacy TriangleMesh, triangles in the same order."""
        m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(self.vertices),
                                      o3d.utility.Vector3iVector(self.triangles.astype(np.int32)))
        return m

    def boundary_distance_within(self, radius: float, which: np.ndarray | None = None) -> np.ndarray:
        """(T,) exact 3-D distance from each centroid to the nearest boundary edge,
        for centroids closer than ``radius``; ``inf`` for the others (and if the mesh
        has no boundary). Point-to-segment distance, not to vertices or midpoints.

        ``which`` (bool mask or indices): measure only those triangles (the others stay
        ``inf``), for a few triangles with a large radius.
        """
        T = self.n_triangles
        dist = np.full(T, np.inf)
        if which is None:
            cand = np.arange(T)
        else:
            w = np.asarray(which)
            cand = np.flatnonzero(w) if w.dtype == bool else np.unique(w.astype(np.int64))
        if len(self.boundary_segments) == 0 or radius <= 0:
            return dist
        pa, pb, mids, hmax = self._boundary_pieces(radius)
        # the nearest piece midpoint m of a centroid bounds its distance (≤ m), and the
        # piece at the true distance d has its midpoint within d + half ≤ m + hmax: so
        # only the centroids with m ≤ radius + hmax are candidates, each checked against
        # the few pieces within m + hmax (a thin band of pairs, not a ball per piece)
        m = np.full(T, np.inf)
        m[cand], _ = mids.query(self.centroids[cand], k=1, distance_upper_bound=radius + hmax, workers=-1)
        near = np.flatnonzero(np.isfinite(m))
        if len(near) == 0:
            return dist
        own, piece = flatten_rows(mids.query_ball_point(self.centroids[near], m[near] + hmax, workers=-1))
        tri = near[own]
        d = point_segment_distance(self.centroids[tri], pa[piece], pb[piece])
        np.minimum.at(dist, tri, d)
        dist[dist > radius] = np.inf
        return dist

    def boundary_within(self, radius: float) -> np.ndarray:
        """(T,) bool: centroids within ``radius`` mm (3-D) of a boundary edge — what
        ``isfinite(boundary_distance_within(radius))`` says, measured only where it is
        in doubt: a centroid whose nearest piece midpoint is within ``radius`` is in
        (the edge is at most as far as its midpoint), one whose nearest midpoint is
        beyond ``radius`` + the longest half piece is out, and only the thin shell
        between is measured to the segments (on a 1.4M-triangle surface 5.2 → 0.5 s)."""
        T = self.n_triangles
        if len(self.boundary_segments) == 0 or radius <= 0:
            return np.zeros(T, dtype=bool)
        pa, pb, mids, hmax = self._boundary_pieces(radius)
        m, _ = mids.query(self.centroids, k=1, distance_upper_bound=radius + hmax, workers=-1)
        inside = m <= radius
        shell = np.flatnonzero(np.isfinite(m) & ~inside)
        if len(shell):
            own, piece = flatten_rows(mids.query_ball_point(self.centroids[shell], m[shell] + hmax, workers=-1))
            d = np.full(len(shell), np.inf)
            np.minimum.at(d, own, point_segment_distance(self.centroids[shell[own]], pa[piece], pb[piece]))
            inside[shell[d <= radius]] = True
        return inside

    def _boundary_pieces(self, radius: float):
        """The boundary edges split into pieces of at most ``radius`` / 2 (so the
        candidate search radius, radius + half a piece, stays small; the min over an
        edge's pieces is the distance to the edge): (starts, ends, a cKDTree of their
        midpoints, the longest half piece + 1e-9), mm."""
        seg = self.boundary_segments
        a, b = seg[:, 0], seg[:, 1]
        length = np.linalg.norm(b - a, axis=1)
        n_piece = np.maximum(1, np.ceil(length / (0.5 * radius)).astype(np.int64))
        owner = np.repeat(np.arange(len(seg)), n_piece)
        k = np.arange(len(owner)) - np.repeat(np.cumsum(n_piece) - n_piece, n_piece)
        t0 = (k / n_piece[owner])[:, None]
        t1 = ((k + 1) / n_piece[owner])[:, None]
        pa = a[owner] + t0 * (b - a)[owner]
        pb = a[owner] + t1 * (b - a)[owner]
        mid = 0.5 * (pa + pb)
        half = 0.5 * np.linalg.norm(pb - pa, axis=1)
        return pa, pb, cKDTree(mid), float(half.max()) + 1e-9

    def edge_band(self, half_width: float) -> np.ndarray:
        """(T,) bool: centroids within ``half_width`` mm (3-D) of a boundary edge.

        The model's edge band uses half_width = scan_width / 2. Cached per width.
        """
        key = float(half_width)
        if key not in self._band_cache:
            band = self.boundary_within(key + 1e-9)
            band.setflags(write=False)
            self._band_cache[key] = band
        return self._band_cache[key]


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) Euclidean distance from points p (N,3) to segments a–b (N,3 each)."""
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    t = np.einsum("ij,ij->i", p - a, ab) / np.where(den > 0, den, 1.0)
    t = np.clip(np.where(den > 0, t, 0.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def flatten_rows(lists) -> tuple[np.ndarray, np.ndarray]:
    """Index lists (a ball query's object array) or int arrays → (owner, member) int64 arrays."""
    lens = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))
    owners = np.repeat(np.arange(len(lists), dtype=np.int64), lens)
    if lens.sum() and isinstance(lists[0], np.ndarray):
        return owners, np.concatenate(list(lists)).astype(np.int64, copy=False)
    members = np.fromiter(itertools.chain.from_iterable(lists), dtype=np.int64, count=int(lens.sum()))
    return owners, members