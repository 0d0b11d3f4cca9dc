"""What the window's 3-D view draws: plain Open3D geometry made from the session's
results — meshes shaded with the light baked into vertex colours, decimated for a
software renderer, the passes as lines and points (the session's layers: :mod:`.layers`). Colours from :mod:`ndi_studio.palette`. Units mm, robot base frame."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import open3d as o3d

from ..palette import CONTROL_POLYGON, EDGE_CURVE, PASS_POINT, PLANNER_CORNER, SCAN_LINE, SKIP_POINT, TRANSIT_LINE
from ..types import Plan


@dataclass
class Layer:
    """One piece of the 3-D view: ``kind`` "mesh" | "lines" | "points"; ``size``: line
    width or point size in pixels; ``group``: the view switch it belongs to; ``key``:
    changes when the content does (an unchanged layer need not be uploaded again)."""

    name: str
    geometry: Any
    kind: str
    group: str
    size: float = 1.0
    key: str = ""


VIEW_TRIANGLES = 25000     # triangles drawn per mesh at most (see for_view)


VIEW_POINTS = 30000        # scan points drawn at most


LIGHT = np.array([0.3, 0.4, 1.0]) / np.linalg.norm([0.3, 0.4, 1.0])


def shade(mesh: o3d.geometry.TriangleMesh, color) -> o3d.geometry.TriangleMesh:
    """Paint ``mesh`` ``color`` (RGB 0..1) with simple diffuse lighting baked into the
    vertex colours (60 % ambient + 40 % |n · light|, light from above and in front),
    so the view can draw it with an unlit shader — cheap on a software renderer — and
    still show the shape. A surface facing straight up keeps 96 % of its colour."""
    if not mesh.has_vertex_normals():
        mesh.compute_vertex_normals()
    n = np.asarray(mesh.vertex_normals)
    k = 0.6 + 0.4 * np.abs(n @ LIGHT)
    mesh.vertex_colors = o3d.utility.Vector3dVector(np.clip(k[:, None] * np.asarray(color, dtype=float)[None], 0, 1))
    return mesh


def for_view(mesh: o3d.geometry.TriangleMesh, max_triangles: int = VIEW_TRIANGLES) -> o3d.geometry.TriangleMesh:
    """A copy of ``mesh`` for drawing with at most ``max_triangles``: as is when small
    enough, else simplified by vertex clustering (voxel from the area per allowed
    triangle, coarsened until the count fits) — a software renderer draws large buffers
    slowly. Display only: every figure is computed on the full mesh."""
    m = o3d.geometry.TriangleMesh(mesh.vertices, mesh.triangles)
    n = len(m.triangles)
    if n <= max_triangles:
        return m
    voxel = float(np.sqrt(2.0 * m.get_surface_area() / max_triangles))
    for _ in range(8):
        d = m.simplify_vertex_clustering(voxel, o3d.geometry.SimplificationContraction.Average)
        d.remove_degenerate_triangles()
        d.remove_unreferenced_vertices()
        if len(d.triangles) <= max_triangles:
            break
        voxel *= 1.05 * float(np.sqrt(len(d.triangles) / max_triangles))
    return d


def painted(mesh: o3d.geometry.TriangleMesh, color, max_triangles: int = VIEW_TRIANGLES) -> o3d.geometry.TriangleMesh:
    """A display copy of ``mesh`` (at most ``max_triangles``) shaded ``color``."""
    m = for_view(mesh, max_triangles)
    m.compute_vertex_normals()
    return shade(m, color)


def pass_geometry(plan: Plan, lift: float = 0.5):
    """(inspecting moves LineSet, other moves LineSet, pass points, skip-ahead points):
    the plan's poses lifted ``lift`` mm along each pose's z (off the surface). A move
    inspects when both its ends have ``scan`` true; moves between passes never do."""
    pts, scan_flags, pass_start = [], [], []
    n = 0
    for p in plan.passes():
        if not len(p):
            continue
        pts.append(p.points + lift * p.rotations()[:, :, 2])
        scan_flags.append(p.scan)
        pass_start.append(n)
        n += len(p)
    P = np.concatenate(pts) if pts else np.zeros((0, 3))
    S = np.concatenate(scan_flags) if scan_flags else np.zeros(0, bool)
    if n > 1:
        a = np.arange(n - 1)
        same_pass = ~np.isin(a + 1, np.asarray(pass_start))
        inspecting = same_pass & S[:-1] & S[1:]
        lines = np.stack([a, a + 1], axis=1)
    else:
        lines, inspecting = np.zeros((0, 2), np.int64), np.zeros(0, bool)

    def lineset(mask, color):
        ls = o3d.geometry.LineSet(o3d.utility.Vector3dVector(P), o3d.utility.Vector2iVector(lines[mask].astype(np.int32)))
        ls.paint_uniform_color(color)
        return ls

    def cloud(mask, color):
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P[mask]))
        pc.paint_uniform_color(color)
        return pc

    return (lineset(inspecting, SCAN_LINE), lineset(~inspecting, TRANSIT_LINE), cloud(S, PASS_POINT),
            cloud(~S, SKIP_POINT))


def decision_geometry(plan: Plan, lift: float = 1.0, samples: int = 120):
    """(planner corners PointCloud, Bézier edges LineSet, control polygons LineSet,
    control points PointCloud): what the edge-fit planner decided for each segment, from
    its diagnostics (:class:`~ndi_studio.edgefit.diagnostics.EdgeFitDiagnostics`), lifted
    ``lift`` mm along +z; segments planned otherwise add nothing."""
    from ..job.planners import edge_fit_decisions

    up = np.array([0.0, 0.0, lift])
    corners, curves, polys, ctrls = [], [], [], []
    for seg_corners, seg_curves, seg_ctrls in edge_fit_decisions(plan, samples):
        corners.append(seg_corners + up)
        curves.extend(c + up for c in seg_curves)
        polys.extend(c + up for c in seg_ctrls)
        ctrls.extend(c + up for c in seg_ctrls)

    def polylines(chains, color):
        pts = np.concatenate(chains) if chains else np.zeros((0, 3))
        idx, n = [], 0
        for c in chains:
            idx.append(np.stack([np.arange(n, n + len(c) - 1), np.arange(n + 1, n + len(c))], axis=1))
            n += len(c)
        lines = np.concatenate(idx) if idx else np.zeros((0, 2), np.int64)
        ls = o3d.geometry.LineSet(o3d.utility.Vector3dVector(pts), o3d.utility.Vector2iVector(lines.astype(np.int32)))
        ls.paint_uniform_color(color)
        return ls

    def cloud(chains, color):
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.concatenate(chains) if chains else np.zeros((0, 3))))
        pc.paint_uniform_color(color)
        return pc

    return (cloud(corners, PLANNER_CORNER), polylines(curves, EDGE_CURVE), polylines(polys, CONTROL_POLYGON),
            cloud(ctrls, CONTROL_POLYGON))


def view_ray(camera, x: float, y: float, width: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """(origin, unit direction) in the scene frame of the ray through view pixel (x, y)
    (from the view's top-left), from the camera's view and projection matrices."""
    V = np.asarray(camera.get_view_matrix(), dtype=float)
    P = np.asarray(camera.get_projection_matrix(), dtype=float)
    ndc = np.array([2.0 * (x + 0.5) / width - 1.0, 1.0 - 2.0 * (y + 0.5) / height, 0.0, 1.0])
    p = np.linalg.solve(P, ndc)                     # a point on the ray, camera frame
    d = p[:3] / p[3] if abs(p[3]) > 1e-12 else p[:3]
    if d[2] > 0:                                    # the camera looks along its -z
        d = -d
    Vi = np.linalg.inv(V)
    dw = Vi[:3, :3] @ d
    return Vi[:3, 3].copy(), dw / np.linalg.norm(dw)


def bounds_moved(framed, bounds, tol: float = 0.1) -> bool:
    """Whether ``bounds`` (lo, hi) differ from the ``framed`` ones by more than ``tol`` of
    the framed diagonal (then the view frames them anew)."""
    if framed is None:
        return True
    diag = max(float(np.linalg.norm(framed[1] - framed[0])), 1e-9)
    return max(float(np.abs(bounds[0] - framed[0]).max()), float(np.abs(bounds[1] - framed[1]).max())) > tol * diag
