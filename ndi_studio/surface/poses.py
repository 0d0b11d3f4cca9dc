"""On-surface pass points and their poses (paper Sec. III-E, last paragraphs).

Units and frames: mm, robot base frame. A pose has its origin on the part surface,
x the direction of travel, z the surface normal out of the part towards the probe,
y = z × x (``shared/coverage-model.md``); quaternions are w first.

:class:`SurfaceQuery` casts rays along −v3 onto the segment mesh with Open3D's
``RaycastingScene`` (batched), from above the whole segment, so an interpolated pass
point lands on the surface below or above it. The normal at a hit is the
area-weighted normal of the hit triangle and its neighbours: the triangles whose
centroids lie within ``normal_radius_mm`` of the hit (a cKDTree ball query), each
weighted by its area and a smooth kernel (1 − (d/r)²) — symmetric, so it is exact on
a plane and second-order accurate on a curved surface, and wide enough to average
out scan noise. With a radius of 0 it is the area-weighted vertex normals (1-ring)
interpolated barycentrically. Triangle normals are oriented towards +v3 first, so
an inconsistently wound mesh still gives normals that point to the probe (a segment
is a graph over its (v1, v2) plane, so its normals all have a positive v3
component).
"""

from __future__ import annotations

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from ..geometry import frames_from_x_z, matrix_to_quat, normalize


class SurfaceQuery:
    """Ray casting along −v3 and smooth normals on one segment mesh (built once)."""

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray, v3: np.ndarray,
                 normal_radius_mm: float = 2.5):
        self.normal_radius_mm = float(normal_radius_mm)
        self.vertices = np.asarray(vertices, dtype=float)
        self.triangles = np.asarray(triangles, dtype=np.int64)
        self.v3 = normalize(np.asarray(v3, dtype=float))
        v, t = self.vertices, self.triangles
        cr = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])   # 2·area·n
        flip = cr @ self.v3 < 0
        cr[flip] *= -1.0
        self.face_normals = normalize(cr)
        self.face_areas = 0.5 * np.linalg.norm(cr, axis=1)
        vn = np.zeros_like(v)
        for k in range(3):
            vn[:, 0] += np.bincount(t[:, k], weights=cr[:, 0], minlength=len(v))
            vn[:, 1] += np.bincount(t[:, k], weights=cr[:, 1], minlength=len(v))
            vn[:, 2] += np.bincount(t[:, k], weights=cr[:, 2], minlength=len(v))
        self.vertex_normals = normalize(vn)
        self._area_normals = cr                       # 2 · area · unit normal, oriented
        self._tree = cKDTree(v[t].mean(axis=1)) if self.normal_radius_mm > 0 else None
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3d.core.Tensor(v.astype(np.float32)),
                                 o3d.core.Tensor(t.astype(np.uint32)))
        h = v @ self.v3
        self._top = float(h.max()) + 10.0
        self._depth = float(h.max() - h.min()) + 20.0

    def cast_down(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Hits of rays along −v3 through ``points`` (P, 3), starting above the segment.

        Returns hit points (P, 3) (NaN where missed), hit triangle ids (P,) (−1 where
        missed) and the hit mask (P,).
        """
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(p) == 0:
            return np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, bool)
        lift = self._top - p @ self.v3
        origins = p + lift[:, None] * self.v3
        rays = np.concatenate([origins, np.broadcast_to(-self.v3, p.shape)], axis=1).astype(np.float32)
        ans = self.scene.cast_rays(o3d.core.Tensor(rays))
        th = ans["t_hit"].numpy().astype(float)
        prim = ans["primitive_ids"].numpy().astype(np.int64)
        hit = np.isfinite(th)
        prim = np.where(hit, prim, -1)
        # recompute the hit point in float64 from the triangle's plane (the float32
        # ray distance alone would cost ~1e-4 mm at 300 mm)
        out = np.full(p.shape, np.nan)
        if hit.any():
            tri = self.triangles[prim[hit]]
            a = self.vertices[tri[:, 0]]
            n = self.face_normals[prim[hit]]
            o = origins[hit]
            denom = -(n @ self.v3)
            s = np.sum((a - o) * n, axis=1) / np.where(np.abs(denom) > 1e-12, denom, 1e-12)
            out[hit] = o - s[:, None] * self.v3
        return out, prim, hit

    def normals_at(self, points: np.ndarray, prim: np.ndarray) -> np.ndarray:
        """Smooth unit normals (P, 3) at on-surface points in the given triangles (the
        hit triangle and its neighbours, see the module docstring)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        if self._tree is not None and len(p):
            r = self.normal_radius_mm
            balls = self._tree.query_ball_point(p, r, workers=-1, return_sorted=True)
            cnt = np.array([len(b) for b in balls], dtype=np.int64)
            owner = np.repeat(np.arange(len(p)), cnt)
            tri = np.concatenate([np.asarray(b, dtype=np.int64) for b in balls]) if cnt.sum() else \
                np.zeros(0, np.int64)
            cen = self.vertices[self.triangles[tri]].mean(axis=1)
            d2 = np.sum((cen - p[owner]) ** 2, axis=1)
            w = np.maximum(1.0 - d2 / (r * r), 0.0)
            acc = np.zeros((len(p), 3))
            for k in range(3):
                acc[:, k] = np.bincount(owner, weights=w * self._area_normals[tri, k], minlength=len(p))
            acc += 1e-3 * self._area_normals[prim]      # the hit triangle, always present
            return normalize(acc)
        tri = self.triangles[prim]
        a, b, c = (self.vertices[tri[:, k]] for k in range(3))
        v0, v1, v2 = b - a, c - a, p - a
        d00 = np.sum(v0 * v0, axis=1)
        d01 = np.sum(v0 * v1, axis=1)
        d11 = np.sum(v1 * v1, axis=1)
        d20 = np.sum(v2 * v0, axis=1)
        d21 = np.sum(v2 * v1, axis=1)
        den = d00 * d11 - d01 * d01
        den = np.where(np.abs(den) > 1e-300, den, 1.0)
        wb = (d11 * d20 - d01 * d21) / den
        wc = (d00 * d21 - d01 * d20) / den
        wa = 1.0 - wb - wc
        w = np.clip(np.stack([wa, wb, wc], axis=1), 0.0, 1.0)
        w /= np.maximum(w.sum(axis=1, keepdims=True), 1e-300)
        n = np.einsum("pk,pkj->pj", w, self.vertex_normals[tri])
        return normalize(n)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """On-surface points (P, 3), normals (P, 3) and hit mask (P,) of ``points``
        projected along −v3 (NaN rows where the ray misses the segment)."""
        hitp, prim, hit = self.cast_down(points)
        nrm = np.full(hitp.shape, np.nan)
        if hit.any():
            nrm[hit] = self.normals_at(hitp[hit], prim[hit])
        return hitp, nrm, hit


def travel_directions(points: np.ndarray) -> np.ndarray:
    """(P, 3) unit travel directions from the neighbours: central differences inside,
    one-sided at the two ends (the paper's "average vector to the preceding and
    following point")."""
    p = np.asarray(points, dtype=float)
    if len(p) < 2:
        return np.tile([1.0, 0.0, 0.0], (len(p), 1))
    x = np.empty_like(p)
    x[1:-1] = normalize(p[1:-1] - p[:-2]) + normalize(p[2:] - p[1:-1])
    x[0] = p[1] - p[0]
    x[-1] = p[-1] - p[-2]
    return normalize(x)


def pose_frames(points: np.ndarray, normals: np.ndarray, x_dirs: np.ndarray | None = None) -> np.ndarray:
    """(P, 3, 3) right-handed frames, columns x (travel), y = z × x, z (normal).

    x is taken from the neighbours unless ``x_dirs`` is given, then made orthogonal to
    z (z is kept exactly).
    """
    x = travel_directions(points) if x_dirs is None else np.asarray(x_dirs, dtype=float)
    return frames_from_x_z(x, normals)


def pose_quats(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(P, 4) unit quaternions, w first, of :func:`pose_frames`."""
    return matrix_to_quat(pose_frames(points, normals))
