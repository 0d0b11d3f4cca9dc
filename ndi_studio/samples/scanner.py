"""A simulated structured-light scanner above the cell.

The scanner is a pinhole camera ``camera_height`` mm above the part's highest point,
looking straight down. Its rays pass through a regular grid of ``spacing`` mm on the
horizontal reference plane at the part's mid height (the grid is anchored at multiples
of ``spacing`` in the base frame); Open3D's ``RaycastingScene`` finds the first surface
each ray meets, so occlusion (the part hiding the table and fixture) and the sparser
sampling of steep faces come out naturally. A hit on the part is mapped through the
triangle's barycentric coordinates to the part's analytic surface, so noise-free points
lie exactly on the true surface.

Then, seeded from ``numpy.random.default_rng(seed)``:

* every point gets isotropic Gaussian noise of ``noise`` mm per axis, so the distance
  from a point to the surface is Gaussian with sigma ``noise`` whatever its slope;
* a fraction ``outlier_fraction`` of the points (chosen without replacement) are moved
  along their camera ray by 4-40 mm (either way), as a wrong depth decode does.

Optional capture artefacts (all off by default, so a default scan is unchanged), drawn
from a separate stream ``default_rng([seed, 1])`` so they never shift the noise:

* ``dropouts``: specular spots, discs of missing points: ``(x, y, diameter)`` in the base
  frame; every ray whose noise-free hit lies within ``diameter / 2`` of ``(x, y)``
  (horizontal distance) returns nothing; ``n_random_dropouts`` more spots of diameters
  drawn in ``dropout_diameters``, centred on randomly chosen hits;
* ``steep_angle`` / ``steep_keep``: on the part, hits whose analytic normal is more than
  ``steep_angle`` degrees from +z are kept with probability ``steep_keep`` (0: a missing
  band on the steepest faces, 0 < keep < 1: a thinned band).

``table=True`` adds the rest of a real capture: a table plane ``table_drop`` mm below
the part's lowest point, extending ``table_margin`` mm beyond the part on every side,
and a fixture bar the part sits on (top ``part_thickness`` under the part's lowest
point, half the part's length long and sticking out 15 mm on both sides across it).

Units mm, robot base frame (IRB-120: z up, x forward). Output: points only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from ..errors import NdiError
from .parts import SamplePart
from .scan_params import LABEL_FIXTURE, LABEL_PART, LABEL_TABLE, ScanParams  # noqa: F401 (part of this module's face)

_MISS = np.iinfo(np.uint32).max


@dataclass
class SimulatedScan:
    """Scan points (N, 3) mm, with what each ray hit (``labels``: LABEL_PART,
    LABEL_FIXTURE or LABEL_TABLE) and which points are outliers (``outlier``)."""

    points: np.ndarray
    labels: np.ndarray
    outlier: np.ndarray
    camera: np.ndarray

    def to_point_cloud(self) -> o3d.geometry.PointCloud:
        return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(self.points))


def _tensor_mesh(vertices: np.ndarray, triangles: np.ndarray) -> o3d.t.geometry.TriangleMesh:
    m = o3d.t.geometry.TriangleMesh()
    m.vertex.positions = o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32))
    m.triangle.indices = o3d.core.Tensor(np.ascontiguousarray(triangles, dtype=np.int32))
    return m


def _box(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    box = o3d.geometry.TriangleMesh.create_box(*(hi - lo))
    box.translate(lo)
    return np.asarray(box.vertices).copy(), np.asarray(box.triangles).copy()


def cell_scene(part: SamplePart, params: ScanParams) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """The scanned geometry: [(label, vertices, triangles)], part first (mm, base frame)."""
    items = [(LABEL_PART, part.vertices, part.triangles)]
    if params.table:
        lo, hi = part.bounds()
        z_table = lo[2] - params.table_drop
        t_lo = np.array([lo[0] - params.table_margin, lo[1] - params.table_margin, z_table])
        t_hi = np.array([hi[0] + params.table_margin, hi[1] + params.table_margin, z_table])
        tv = np.array([[t_lo[0], t_lo[1], z_table], [t_hi[0], t_lo[1], z_table],
                       [t_hi[0], t_hi[1], z_table], [t_lo[0], t_hi[1], z_table]])
        tt = np.array([[0, 1, 2], [0, 2, 3]])
        # fixture bar: half the part's length along its longer side, sticking out 15 mm across
        centre, ext = 0.5 * (lo + hi), hi - lo
        long_axis = 0 if ext[0] >= ext[1] else 1
        half = np.empty(2)
        half[long_axis] = 0.25 * ext[long_axis]
        half[1 - long_axis] = 0.5 * ext[1 - long_axis] + 15.0
        f_lo = np.array([centre[0] - half[0], centre[1] - half[1], z_table])
        f_hi = np.array([centre[0] + half[0], centre[1] + half[1], lo[2] - params.part_thickness])
        fv, ft = _box(f_lo, f_hi)
        items += [(LABEL_FIXTURE, fv, ft), (LABEL_TABLE, tv, tt)]
    for box in params.fixtures:
        items.append((LABEL_FIXTURE, *_box(np.asarray(box[:3], dtype=float), np.asarray(box[3:], dtype=float))))
    return items


def simulate_scan(part: SamplePart, params: ScanParams = ScanParams()) -> SimulatedScan:
    """Scan ``part`` from above; the points with their labels and outlier flags."""
    items = cell_scene(part, params)
    scene = o3d.t.geometry.RaycastingScene()
    ids = [scene.add_triangles(_tensor_mesh(v, t)) for _, v, t in items]
    all_v = np.vstack([v for _, v, _ in items])
    lo, hi = all_v.min(axis=0), all_v.max(axis=0)
    plo, phi = part.bounds()
    cam = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), phi[2] + params.camera_height])
    z_ref = 0.5 * (plo[2] + phi[2])
    # grid extent: the scene's bounding box corners seen from the camera, on the reference plane
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    proj = cam[None, :2] + (corners[:, :2] - cam[None, :2]) * ((cam[2] - z_ref) / (cam[2] - corners[:, 2]))[:, None]
    sp = float(params.spacing)
    i0, i1 = np.floor(proj.min(axis=0) / sp).astype(np.int64) - 1, np.ceil(proj.max(axis=0) / sp).astype(np.int64) + 1
    n_rays = int((i1[0] - i0[0] + 1) * (i1[1] - i0[1] + 1))
    if n_rays > params.max_rays:
        raise NdiError(f"a scan at {sp:g} mm spacing needs {n_rays:,} rays (limit {params.max_rays:,})",
                       "use a coarser --spacing")
    gy, gx = np.meshgrid(np.arange(i0[1], i1[1] + 1) * sp, np.arange(i0[0], i1[0] + 1) * sp, indexing="ij")
    targets = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z_ref)])
    dirs = targets - cam[None, :]
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    rays = np.hstack([np.broadcast_to(cam, dirs.shape), dirs]).astype(np.float32)
    hit = scene.cast_rays(o3d.core.Tensor(rays))
    gid = hit["geometry_ids"].numpy()
    prim = hit["primitive_ids"].numpy().astype(np.int64)
    buv = hit["primitive_uvs"].numpy().astype(np.float64)
    ok = gid != _MISS
    gid, prim, buv, dirs = gid[ok], prim[ok], buv[ok], dirs[ok]
    bary = np.column_stack([1.0 - buv[:, 0] - buv[:, 1], buv[:, 0], buv[:, 1]])
    points = np.empty((len(gid), 3))
    labels = np.empty(len(gid), dtype=np.int8)
    part_uv = np.zeros((0, 2))
    for (label, v, t), g in zip(items, ids):
        sel = gid == g
        corner_idx = np.asarray(t)[prim[sel]]
        if label == LABEL_PART:  # exact: interpolate the parameters, evaluate the analytic surface
            uv = np.einsum("nk,nkd->nd", bary[sel], part.uv[corner_idx])
            points[sel] = part.point_at(uv)
            part_uv = uv
        else:
            points[sel] = np.einsum("nk,nkd->nd", bary[sel], np.asarray(v, float)[corner_idx])
        labels[sel] = label

    keep = _artefact_mask(points, labels, part, part_uv, params)
    if keep is not None:
        points, labels, dirs = points[keep], labels[keep], dirs[keep]

    rng = np.random.default_rng(params.seed)
    n = len(points)
    if params.noise > 0:
        points += rng.normal(0.0, params.noise, size=(n, 3))
    n_out = int(round(params.outlier_fraction * n))
    outlier = np.zeros(n, dtype=bool)
    if n_out:
        idx = np.sort(rng.choice(n, size=n_out, replace=False))
        offset = rng.uniform(4.0, 40.0, size=n_out) * rng.choice(np.array([-1.0, 1.0]), size=n_out)
        points[idx] += offset[:, None] * dirs[idx]
        outlier[idx] = True
    return SimulatedScan(points, labels, outlier, cam)


def _artefact_mask(points: np.ndarray, labels: np.ndarray, part: SamplePart, part_uv: np.ndarray,
                   params: ScanParams) -> np.ndarray | None:
    """Which noise-free hits survive the dropouts and steep-face thinning; None if all do."""
    steep = params.steep_angle < 90.0 and params.steep_keep < 1.0
    if not params.dropouts and not params.n_random_dropouts and not steep:
        return None
    art = np.random.default_rng([params.seed, 1])
    keep = np.ones(len(points), dtype=bool)
    drops = [np.asarray(params.dropouts, dtype=float).reshape(-1, 3)]
    if params.n_random_dropouts and len(points):
        k = int(params.n_random_dropouts)
        centres = points[art.integers(0, len(points), size=k), :2]
        diam = art.uniform(params.dropout_diameters[0], params.dropout_diameters[1], size=k)
        drops.append(np.column_stack([centres, diam]))
    drops = np.vstack(drops)
    if len(drops) and len(points):
        tree = cKDTree(points[:, :2])
        for x, y, d in drops:
            keep[np.asarray(tree.query_ball_point([x, y], 0.5 * d), dtype=np.intp)] = False
    if steep:
        on_part = np.flatnonzero(labels == LABEL_PART)  # part_uv is in this order
        nz = part.normal_at(part_uv)[:, 2] if len(on_part) else np.zeros(0)
        is_steep = nz < math.cos(math.radians(params.steep_angle))
        drop = is_steep & (art.random(len(on_part)) >= params.steep_keep)
        keep[on_part[drop]] = False
    return keep


def scan_part(part: SamplePart, params: ScanParams = ScanParams()) -> o3d.geometry.PointCloud:
    """Simulated scan of ``part`` as an Open3D point cloud (points only, mm, base frame)."""
    return simulate_scan(part, params).to_point_cloud()
