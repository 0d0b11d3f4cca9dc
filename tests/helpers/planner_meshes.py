"""Synthetic segment meshes for the planner tests: ``panel(outline, height, h)`` triangulates a planar outline (closed polygon in the base x-y plane, mm) at ~h mm and lifts it by ``height(x, y)``."""

from __future__ import annotations

import math

import numpy as np
import open3d as o3d
from matplotlib.path import Path as MplPath
from scipy.spatial import Delaunay


def rectangle(w: float, h: float, cx: float = 0.0, cy: float = 0.0) -> np.ndarray:
    return np.array([[cx - w / 2, cy - h / 2], [cx + w / 2, cy - h / 2], [cx + w / 2, cy + h / 2],
                     [cx - w / 2, cy + h / 2]])


def rounded_rectangle(w: float, h: float, r: float, cx: float = 0.0, cy: float = 0.0,
                      per_corner: int = 16) -> np.ndarray:
    """A w × h rectangle whose corners are rounded to radius r (counter-clockwise)."""
    out = []
    for (sx, sy), a0 in (((1, -1), -math.pi / 2), ((1, 1), 0.0), ((-1, 1), math.pi / 2), ((-1, -1), math.pi)):
        ccx, ccy = cx + sx * (w / 2 - r), cy + sy * (h / 2 - r)
        t = a0 + np.linspace(0.0, math.pi / 2, per_corner + 1)
        out.append(np.column_stack([ccx + r * np.cos(t), ccy + r * np.sin(t)]))
    return np.vstack(out)


def ellipse(a: float, b: float, n: int = 400, cx: float = 0.0, cy: float = 0.0) -> np.ndarray:
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([cx + a * np.cos(t), cy + b * np.sin(t)])


def panel(outline: np.ndarray, height=None, h: float = 1.0, noise: float = 0.0, seed: int = 0,
          flip: bool = False) -> o3d.geometry.TriangleMesh:
    """Triangulated outline lifted by ``height(x, y) -> z`` (default z = 0)."""
    rng = np.random.default_rng(seed)
    bnd = densify_outline(np.asarray(outline, float), h)
    lo, hi = bnd.min(axis=0), bnd.max(axis=0)
    xs = np.arange(lo[0], hi[0] + h, h)
    ys = np.arange(lo[1], hi[1] + h * 0.866, h * 0.866)
    gx, gy = np.meshgrid(xs, ys)
    gx = gx + (np.arange(len(ys))[:, None] % 2) * 0.5 * h
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    path = MplPath(np.asarray(outline, float))
    inside = path.contains_points(grid)
    grid = grid[inside]
    from scipy.spatial import cKDTree

    d, _ = cKDTree(bnd).query(grid)
    grid = grid[d > 0.5 * h]
    pts = np.vstack([bnd, grid])
    if noise:
        pts[len(bnd):] += rng.normal(scale=noise, size=(len(pts) - len(bnd), 2))
    tri = Delaunay(pts).simplices
    cen = pts[tri].mean(axis=1)
    tri = tri[path.contains_points(cen)]
    z = np.zeros(len(pts)) if height is None else height(pts[:, 0], pts[:, 1])
    v = np.column_stack([pts, z])
    # orient up
    n = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    down = n[:, 2] < 0
    tri[down] = tri[down][:, ::-1]
    if flip:
        tri = tri[:, ::-1]
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(tri.astype(np.int32)))
    return m


def cylinder_height(R: float, z0: float = 0.0):
    """Cylinder about an axis along x at height z0 − R (crest at z0): z(y)."""
    return lambda x, y: z0 - R + np.sqrt(np.maximum(R * R - y * y, 0.0))


def densify_outline(poly: np.ndarray, h: float) -> np.ndarray:
    out = []
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        k = max(1, int(math.ceil(np.linalg.norm(b - a) / h)))
        out.append(a + np.linspace(0, 1, k, endpoint=False)[:, None] * (b - a))
    return np.vstack(out)
