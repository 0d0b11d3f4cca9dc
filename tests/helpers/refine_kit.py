"""Small synthetic surfaces and hand-made passes for the refinement and baseline tests
(mm, base frame; the surfaces face +z)."""

from __future__ import annotations

import numpy as np
import open3d as o3d
from scipy.spatial import Delaunay

from ndi_studio.geometry import frames_from_x_z, matrix_to_quat
from ndi_studio.types import Pass


def grid_mesh(x0, x1, y0, y1, h=1.0, z=lambda x, y: np.zeros_like(x), keep=None) -> o3d.geometry.TriangleMesh:
    """A height field z(x, y) over a rectangle, triangulated on an h grid; ``keep``
    (x, y) -> bool drops triangles whose centroid is outside."""
    nx = int(round((x1 - x0) / h)) + 1
    ny = int(round((y1 - y0) / h)) + 1
    xx, yy = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny))
    xy = np.column_stack([xx.ravel(), yy.ravel()])
    tri = Delaunay(xy).simplices
    if keep is not None:
        c = xy[tri].mean(axis=1)
        tri = tri[keep(c[:, 0], c[:, 1])]
    used = np.unique(tri)
    remap = np.full(len(xy), -1)
    remap[used] = np.arange(len(used))
    xy, tri = xy[used], remap[tri]
    v = np.column_stack([xy, z(xy[:, 0], xy[:, 1])])
    n = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    tri[n[:, 2] < 0] = tri[n[:, 2] < 0][:, ::-1]
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(tri.astype(np.int32)))


def trapezoid(length=160.0, wide=120.0, narrow=50.0, h=1.0) -> o3d.geometry.TriangleMesh:
    """A flat taper along x: width ``wide`` at x = 0 down to ``narrow`` at x = length."""
    def keep(x, y):
        half = 0.5 * (wide + (narrow - wide) * x / length)
        return np.abs(y) <= half
    return grid_mesh(0.0, length, -wide / 2, wide / 2, h, keep=keep)


def line_pass(x0, x1, y, z=0.0, d=10.0, zfun=None) -> Pass:
    """A straight pass along +x at height z (or zfun(x, y)), points d apart (the last
    step shorter), poses x = +x, z = +z (or the height field's normal)."""
    n = int(np.floor((x1 - x0) / d + 1e-9))
    xs = np.append(x0 + d * np.arange(n + 1), x1) if x0 + d * n < x1 - 1e-9 else x0 + d * np.arange(n + 1)
    ys = np.full(len(xs), float(y))
    zs = np.full(len(xs), float(z)) if zfun is None else zfun(xs, ys)
    pts = np.column_stack([xs, ys, zs])
    nz = np.tile([0.0, 0.0, 1.0], (len(xs), 1))
    q = matrix_to_quat(frames_from_x_z(np.tile([1.0, 0.0, 0.0], (len(xs), 1)), nz))
    return Pass(pts, q, np.ones(len(xs), dtype=bool))


def polyline_pass(points: np.ndarray) -> Pass:
    """A pass through given points on a flat z-plane, x along the travel, z = +z."""
    pts = np.asarray(points, dtype=float)
    x = np.gradient(pts, axis=0)
    q = matrix_to_quat(frames_from_x_z(x, np.tile([0.0, 0.0, 1.0], (len(pts), 1))))
    return Pass(pts, q, np.ones(len(pts), dtype=bool))
