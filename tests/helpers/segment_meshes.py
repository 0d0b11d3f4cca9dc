"""Grid meshes with parts cut away, for the segmentation tests."""

from __future__ import annotations

import numpy as np
import open3d as o3d
from scipy.spatial import Delaunay

from ndi_studio.surface.topology import triangle_areas


def keep_grid_mesh(keep, nx=101, ny=61, h=1.0, z=None):
    """Triangulated grid over [0, nx-1] x [0, ny-1] (mm); triangles whose centroid
    satisfies keep(x, y) are kept; z(x, y) lifts it."""
    x, y = np.meshgrid(np.arange(nx) * h, np.arange(ny) * h)
    pts = np.column_stack([x.ravel(), y.ravel()])
    tri = Delaunay(pts).simplices
    c = pts[tri].mean(axis=1)
    tri = tri[keep(c[:, 0], c[:, 1])]
    zz = np.zeros(len(pts)) if z is None else z(pts[:, 0], pts[:, 1])
    v = np.column_stack([pts, zz])
    p = v[tri]
    up = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2] < 0
    tri[up] = tri[up][:, [0, 2, 1]]
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(tri))
    m.remove_unreferenced_vertices()
    return m


def mesh_area(m):
    return float(triangle_areas(np.asarray(m.vertices), np.asarray(m.triangles)).sum())
