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

LABEL_PART, LABEL_FIXTURE, LABEL_TABLE = 0, 1, 2
_MISS = np.iinfo(np.uint32).max


@dataclass(frozen=True)
class ScanParams:
    """Scanner settings (mm). ``spacing``: ray grid pitch at the part's mid height;
    ``noise``: Gaussian sigma per axis; ``outlier_fraction``: share of points with a
    wrong depth; ``seed``: RNG seed; ``table``: add table and fixture.

    Artefacts (defaults off): ``dropouts``: discs of missing points ``(x, y, diameter)``
    mm, base frame; ``n_random_dropouts`` further discs of diameters uniform in
    ``dropout_diameters`` (mm) centred on random hits; ``steep_angle`` (degrees, 90 =
    off) and ``steep_keep`` (probability in [0, 1], 1 = off): thinning of part hits whose
    normal is steeper than ``steep_angle``."""

    spacing: float = 0.5
    noise: float = 0.05
    outlier_fraction: float = 0.001
    seed: int = 0
    table: bool = False
    #: further fixtures in the cell (clamps, locating posts): boxes (x0, y0, z0, x1, y1, z1) mm
    fixtures: tuple[tuple[float, float, float, float, float, float], ...] = ()
    camera_height: float = 1000.0
    table_margin: float = 90.0
    table_drop: float = 60.0
    part_thickness: float = 3.0
    max_rays: int = 20_000_000
    dropouts: tuple[tuple[float, float, float], ...] = ()
    n_random_dropouts: int = 0
    dropout_diameters: tuple[float, float] = (1.0, 10.0)
    steep_angle: float = 90.0
    steep_keep: float = 1.0

    def __post_init__(self) -> None:
        def bad(name, value, want):
            raise NdiError(f"scan parameter {name} = {value!r} is invalid", f"give {want}")

        for name in ("spacing", "noise", "outlier_fraction", "camera_height", "table_margin", "table_drop",
                     "part_thickness"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                bad(name, v, "a finite number")
        if self.spacing < 0.01:
            bad("spacing", self.spacing, "a spacing of at least 0.01 mm (0.5 is typical)")
        if self.noise < 0:
            bad("noise", self.noise, "a sigma of 0 mm or more (0.05 is typical)")
        if not 0.0 <= self.outlier_fraction <= 0.5:
            bad("outlier_fraction", self.outlier_fraction, "a fraction between 0 and 0.5 (0.001 is typical)")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            bad("seed", self.seed, "a non-negative integer")
        if self.camera_height < 100.0:
            bad("camera_height", self.camera_height, "at least 100 mm above the part")
        if self.table_margin < 0 or self.part_thickness < 0:
            bad("table_margin/part_thickness", (self.table_margin, self.part_thickness), "values of 0 mm or more")
        if self.table_drop <= self.part_thickness + 1.0:
            bad("table_drop", self.table_drop, "a drop more than part_thickness + 1 mm")
        drops = np.asarray(self.dropouts, dtype=float).reshape(-1, 3) if len(self.dropouts) else np.zeros((0, 3))
        if not np.all(np.isfinite(drops)) or np.any(drops[:, 2] <= 0):
            bad("dropouts", self.dropouts, "(x, y, diameter) triples, finite, diameter > 0 mm")
        if isinstance(self.n_random_dropouts, bool) or not isinstance(self.n_random_dropouts, (int, np.integer)) \
                or self.n_random_dropouts < 0:
            bad("n_random_dropouts", self.n_random_dropouts, "a non-negative integer")
        d = self.dropout_diameters
        if len(d) != 2 or not all(math.isfinite(x) for x in d) or not 0 < d[0] <= d[1]:
            bad("dropout_diameters", d, "(min, max) with 0 < min <= max, mm")
        if not math.isfinite(self.steep_angle) or not 0.0 <= self.steep_angle <= 90.0:
            bad("steep_angle", self.steep_angle, "an angle between 0 and 90 degrees (90 = off)")
        if not math.isfinite(self.steep_keep) or not 0.0 <= self.steep_keep <= 1.0:
            bad("steep_keep", self.steep_keep, "a probability between 0 and 1 (1 = off)")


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
