"""Meshing: normals, ball pivoting, mesh repair and a quality report.

Paper, Sec. III-A: "the point cloud is formed into a triangulated mesh using the
ball-pivoting method [12]". Units mm, robot base frame (the import step's output).

1. **Spacing** — the mean point spacing from the density of the k nearest neighbours,
   ``s = r_k sqrt(pi / k)`` (median over the cloud): right for grids and for random
   samplings alike (the plain nearest-neighbour distance under-reads random ones).
2. **Normals** — PCA of the k nearest neighbours, oriented towards ``up`` (+z of the
   base: the camera side; every inspected surface faces the probe). Each point is then
   moved along its normal onto its neighbours' plane (``denoise``), which removes most
   of the scanner noise without moving the outline.
3. **Ball pivoting** (Open3D) with radii ``radius_factors x s``.
4. **Repair** (:func:`repair_mesh`, also used for mesh inputs): merge duplicated
   vertices, drop duplicated / degenerate / zero-area triangles, remove non-manifold
   edges and the fans of non-manifold vertices, drop components smaller than
   ``min_component_fraction`` of the largest, orient every component consistently
   with its normals up, fill the data gaps: a boundary loop inside the part (not a
   component's longest loop, its outline) less than ``w / 2`` across (w the probe's
   scan width, ``MeshParams.scan_width``) is triangulated following the fitted
   local surface (:func:`fill_loop`); a larger loop is a real hole and is kept. The
   filled regions and those ball pivoting bridged with long triangles, when inside
   the part, are listed as ``filled_gaps`` (centre, area, diameter) in the report:
   the surface there was not measured.
5. **Report** (:class:`MeshReport`): points used, boundary loops, non-manifold edges
   removed, holes filled, area, timings.

The topology helpers here (edges, face adjacency, components, boundary loops) are
shared with cleaning and segmentation. All of it is vectorised numpy / scipy; the
results are deterministic for a given input.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from ..errors import NdiError
from .mesh_params import UP, MeshParams
from .repair import RepairStats, repair_mesh
from ..surface.topology import Topology, triangle_areas

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------
# topology helpers (triangles as (T, 3) int arrays over n_vertices vertices)


# --------------------------------------------------------------------------------------
# spacing and normals


def measure_spacing(points: np.ndarray, k: int = 8, max_queries: int = 20000) -> float:
    """Mean point spacing (mm) from the k-nearest-neighbour density: median(r_k) sqrt(pi/k)."""
    points = np.asarray(points, dtype=float)
    if len(points) <= k:
        raise NdiError(f"too few points ({len(points)}) to measure the point spacing")
    step = max(1, len(points) // max_queries)
    q = points[::step]
    d, _ = cKDTree(points).query(q, k=k + 1, workers=-1)
    s = float(np.median(d[:, k]) * np.sqrt(np.pi / k))
    if not np.isfinite(s) or s <= 0:
        raise NdiError("the points coincide: cannot measure the point spacing", "check the scan")
    return s


def local_planes(points: np.ndarray, k: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """(centroids, unit normals), each (N, 3): the least-squares plane of every point's
    k nearest neighbours (itself included), by a batched 3 x 3 eigen-decomposition.
    Normals are not oriented."""
    points = np.asarray(points, dtype=float)
    k = int(min(k, len(points)))
    _, idx = cKDTree(points).query(points, k=k, workers=-1)
    return planes_from_neighbors(points, idx)


def planes_from_neighbors(points: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centroids, unit normals) of the planes through the neighbour sets ``idx`` (N, k).
    Large sets are done in one chunk per core, in threads (numpy's gathers, sums and
    eigen-decompositions run outside the interpreter lock; each row is its own
    computation, so the result is the same: 155,000 points 0.8 → 0.25 s on 2 cores)."""
    idx = np.asarray(idx).reshape(len(idx), -1)
    n_chunks = min(os.cpu_count() or 1, 4, len(idx) // PARALLEL_ROWS)
    if n_chunks >= 2:
        from concurrent.futures import ThreadPoolExecutor

        cuts = np.linspace(0, len(idx), n_chunks + 1).astype(int)
        with ThreadPoolExecutor(n_chunks, thread_name_prefix="ndi-planes") as ex:
            parts = list(ex.map(lambda ab: _planes(points, idx[ab[0]:ab[1]]), zip(cuts[:-1], cuts[1:])))
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    return _planes(points, idx)


#: neighbour sets per thread below which :func:`planes_from_neighbors` runs in one
PARALLEL_ROWS = 20_000


def _planes(points: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # gather per axis ((N, k) arrays): much faster than one (N, k, 3) gather
    xs = [points[:, a][idx] for a in range(3)]
    cen = np.column_stack([x.mean(axis=1) for x in xs])
    ds = [x - cen[:, a:a + 1] for a, x in enumerate(xs)]
    cov = np.empty((len(idx), 3, 3))
    for a in range(3):
        for b in range(a, 3):
            cov[:, a, b] = cov[:, b, a] = np.einsum("ij,ij->i", ds[a], ds[b])
    _, vec = np.linalg.eigh(cov)
    return cen, np.ascontiguousarray(vec[:, :, 0])


def estimate_normals(points: np.ndarray, k: int = 16, up=UP) -> np.ndarray:
    """(N, 3) unit normals by PCA of the k nearest neighbours, oriented so n . up >= 0."""
    _, n = local_planes(points, k)
    n[n @ np.asarray(up, dtype=float) < 0] *= -1.0
    return n


# --------------------------------------------------------------------------------------
# parameters and reports


@dataclass
class MeshReport:
    """Quality of a mesh (and, for a meshed scan, of the meshing)."""

    points_in: int = 0
    points_used: int = 0
    spacing: float = 0.0
    radii: list[float] = field(default_factory=list)
    bpa_triangles: int = 0
    vertices: int = 0
    triangles: int = 0
    components: int = 0
    boundary_loops: int = 0
    boundary_length: float = 0.0
    area: float = 0.0
    edge_manifold: bool = True
    vertex_manifold: bool = True
    oriented: bool = True
    repair: RepairStats = field(default_factory=RepairStats)
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def filled_gaps(self) -> list[dict[str, Any]]:
        """The data gaps filled in the mesh: {centre [x, y, z] mm, area mm², diameter_mm}."""
        return self.repair.filled_gaps

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["repair"] = self.repair.to_dict()
        d["filled_gaps"] = self.repair.filled_gaps
        return d

    def summary(self) -> str:
        r = self.repair
        used = f"{self.points_used} of {self.points_in} points used, " if self.points_in else ""
        return (f"mesh: {used}{self.vertices} vertices, {self.triangles} triangles, area {self.area:.1f} mm², "
                f"{self.components} component(s), {self.boundary_loops} boundary loop(s); removed "
                f"{r.non_manifold_edges} non-manifold edge(s) ({r.non_manifold_edge_triangles_removed} triangles), "
                f"{r.non_manifold_vertices} non-manifold vertex fan(s), {r.degenerate_triangles_removed} degenerate "
                f"and {r.duplicated_triangles_removed} duplicated triangles, {r.small_components_removed} small "
                f"component(s); filled {r.holes_filled} hole(s) under {r.max_gap_diameter:g} mm across "
                f"({r.pinholes_filled} pinhole(s) of the meshing, {r.pinhole_area:.1f} mm² in all); "
                + gaps_line(r.filled_gaps))


def gaps_line(gaps: list[dict[str, Any]], listed: int = 3) -> str:
    """One line for the data gaps: their count, total area and the largest ones."""
    if not gaps:
        return "no data gap"
    big = sorted(gaps, key=lambda g: (-g["area"], g["centre"]))
    where = ", ".join(f"{g['diameter_mm']:.1f} mm at ({g['centre'][0]:.0f}, {g['centre'][1]:.0f}, "
                      f"{g['centre'][2]:.0f})" for g in big[:listed])
    more = f" and {len(gaps) - listed} more" if len(gaps) > listed else ""
    return (f"{len(gaps)} data gap(s) filled, not measured ({sum(g['area'] for g in gaps):.0f} mm² in all; "
            f"largest {where}{more}; listed in filled_gaps)")


# --------------------------------------------------------------------------------------
# repair


def mesh_quality(mesh: o3d.geometry.TriangleMesh, report: MeshReport | None = None) -> MeshReport:
    """Fill the topology and size figures of ``report`` from ``mesh``."""
    r = report if report is not None else MeshReport()
    v = np.asarray(mesh.vertices, dtype=float)
    tri = np.asarray(mesh.triangles, dtype=np.int64)
    r.vertices, r.triangles = int(len(v)), int(len(tri))
    if len(tri) == 0:
        return r
    topo = Topology(tri, len(v))
    r.area = float(triangle_areas(v, tri).sum())
    r.components = topo.components()[0]
    r.boundary_loops, simple = topo.boundary_loop_count()
    he = topo.boundary_he()
    r.boundary_length = float(np.linalg.norm(v[he[:, 0]] - v[he[:, 1]], axis=1).sum()) if len(he) else 0.0
    r.edge_manifold = bool(np.all(topo.counts <= 2))
    r.vertex_manifold = bool(len(topo.non_manifold_vertices()[0]) == 0)
    r.oriented = bool(np.all(topo.consistent_pairs()))
    return r


# --------------------------------------------------------------------------------------
# ball pivoting


def mesh_points(cloud, params: MeshParams = MeshParams()) -> tuple[o3d.geometry.TriangleMesh, MeshReport]:
    """Mesh a point cloud (Open3D PointCloud or (N, 3) array, mm) by ball pivoting + repair."""
    pts = np.asarray(cloud.points if hasattr(cloud, "points") else cloud, dtype=float).reshape(-1, 3)
    from .importer import MIN_POINTS

    if len(pts) < MIN_POINTS:
        raise NdiError(f"only {len(pts)} points to mesh; at least {MIN_POINTS} are needed",
                       "check the cleaning step (ROI, table removal) did not remove the part")
    if not np.isfinite(pts).all():
        raise NdiError("the point cloud has NaN or infinite coordinates", "re-import the scan")
    rep = MeshReport(points_in=int(len(pts)))
    t0 = time.perf_counter()
    s = params.spacing if params.spacing else measure_spacing(pts)
    rep.spacing = float(s)
    cen, normals = local_planes(pts, params.normal_neighbors)
    normals[normals @ np.asarray(params.up, dtype=float) < 0] *= -1.0
    if params.denoise:
        pts = pts - np.einsum("ij,ij->i", pts - cen, normals)[:, None] * normals
    t1 = time.perf_counter()
    rep.seconds["normals"] = t1 - t0
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pc.normals = o3d.utility.Vector3dVector(normals)
    radii = [float(f * s) for f in params.radius_factors]
    rep.radii = radii
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        raw = o3d.geometry.TriangleMesh.create_from_point_cloud_ball_pivoting(pc, o3d.utility.DoubleVector(radii))
    t2 = time.perf_counter()
    rep.seconds["ball_pivoting"] = t2 - t1
    rep.bpa_triangles = int(len(raw.triangles))
    if len(raw.triangles) == 0:
        raise NdiError(f"ball pivoting made no triangles from {len(pts)} points (spacing {s:.3g} mm)",
                       "the points may not sample a surface; check units and cleaning")
    mesh, rep.repair = repair_mesh(raw, params, spacing=s, vertex_normals=np.asarray(raw.vertex_normals)
                                   if raw.has_vertex_normals() else None, bridged=True)
    t3 = time.perf_counter()
    rep.seconds["repair"] = t3 - t2
    mesh_quality(mesh, rep)
    # points used: input points that are mesh vertices (fill-hole centroids are new)
    rep.points_used = int(rep.vertices - rep.repair.hole_vertices_added)
    rep.seconds["quality"] = time.perf_counter() - t3
    log.info(rep.summary())
    return mesh, rep
