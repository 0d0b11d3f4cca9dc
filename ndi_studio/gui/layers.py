"""The 3-D view's content for a session: level-of-detail layers made once per change.

What the window draws is a display copy, never the data the figures come from:
meshes are decimated so the whole scene holds at most :data:`SCENE_TRIANGLES`
triangles (a software renderer draws large buffers slowly), the segments are one merged
mesh (one upload, each segment its colour), the scan map one decimated mesh split by
coverage class (the classes share every vertex, so thin multi-pass bands show as
bands, not as cracks between separately simplified classes), and lines and points
are merged per kind. Units mm, robot base frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from ..palette import CORNER_POINT, EDGE_PICK, FAILED_COLOR, MESH_COLOR, SCAN_COLOR, SEGMENT_COLORS, triangle_colors
from .view import LIGHT, VIEW_POINTS, Layer, decision_geometry, for_view, painted, pass_geometry

#: triangles in the whole scene at most (segments + scan map; the scan or mesh alone
#: before segmenting)
SCENE_TRIANGLES = 100_000
SELECTED_COLOR = (1.0, 0.85, 0.0)


def merged_segments(segments, budget: int = SCENE_TRIANGLES // 2) -> o3d.geometry.TriangleMesh:
    """Every segment in one mesh, each decimated to its share of ``budget`` triangles
    (by area) and painted its colour (failed ones grey), light baked in."""
    total = sum(max(float(s.area), 1e-9) for s in segments) or 1.0
    out = o3d.geometry.TriangleMesh()
    for s in segments:
        color = SEGMENT_COLORS[int(s.id) % len(SEGMENT_COLORS)] if s.ok else FAILED_COLOR
        share = max(200, int(budget * max(float(s.area), 1e-9) / total))
        m = o3d.geometry.TriangleMesh(s.mesh.vertices, s.mesh.triangles)
        out += painted(m, color, share) if len(m.triangles) else m
    return out


SCANMAP_CLASSES = (("uninspected", 0), ("once", 1), ("several", 2))


def scanmap_classes(mesh: o3d.geometry.TriangleMesh, pass_count: np.ndarray,
                    budget: int = SCENE_TRIANGLES // 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (V, 3) mm, triangles (T, 3), class per triangle (T,): 0 never inspected,
    1 by one pass, 2 by several) of the scan map's display mesh: the part mesh itself
    when it has at most ``budget`` triangles, else one decimated copy whose triangles
    take the class of the part triangle nearest their centroid. One decimation for all
    classes: they share every vertex, so no crack opens between them."""
    v = np.asarray(mesh.vertices, dtype=float)
    t = np.asarray(mesh.triangles, dtype=np.int64)
    count = np.asarray(pass_count)
    if len(count) != len(t):
        raise ValueError(f"{len(count)} pass counts for {len(t)} triangles")
    if len(t) > budget:
        d = for_view(mesh, budget)
        dv, dt = np.asarray(d.vertices, dtype=float), np.asarray(d.triangles, dtype=np.int64)
        _, near = cKDTree(v[t].mean(axis=1)).query(dv[dt].mean(axis=1), workers=-1)
        v, t, count = dv, dt, count[near]
    return v, t, np.minimum(count, 2)


def scanmap_meshes(mesh: o3d.geometry.TriangleMesh, pass_count: np.ndarray,
                   budget: int = SCENE_TRIANGLES // 2) -> list[tuple[str, o3d.geometry.TriangleMesh]]:
    """The scan map for the view (:func:`scanmap_classes`) as one compact mesh per class
    present, each its colour (:func:`ndi_studio.palette.triangle_colors`) with the light
    baked in by the shared vertex normals (per class, not one mesh with unshared
    vertices: a third of the vertices to upload and draw)."""
    v, t, cls = scanmap_classes(mesh, pass_count, budget)
    full = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(t.astype(np.int32)))
    full.compute_vertex_normals()
    n = np.asarray(full.vertex_normals)
    out = []
    for name, k in SCANMAP_CLASSES:
        sel = cls == k
        if not sel.any():
            continue
        used, inv = np.unique(t[sel].ravel(), return_inverse=True)
        m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v[used]),
                                      o3d.utility.Vector3iVector(inv.reshape(-1, 3).astype(np.int32)))
        shade_k = 0.6 + 0.4 * np.abs(n[used] @ LIGHT)
        m.vertex_colors = o3d.utility.Vector3dVector(np.clip(shade_k[:, None] * triangle_colors(np.array([k]))[0],
                                                             0, 1))
        out.append((name, m))
    return out


def outline(mesh: o3d.geometry.TriangleMesh, color=SELECTED_COLOR, lift: float = 0.8) -> o3d.geometry.LineSet:
    """The boundary edges (used by one triangle) of ``mesh`` as a LineSet, lifted
    ``lift`` mm along +z."""
    t = np.asarray(mesh.triangles, dtype=np.int64)
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    b = uniq[counts == 1]
    ls = o3d.geometry.LineSet(o3d.utility.Vector3dVector(np.asarray(mesh.vertices) + [0.0, 0.0, lift]),
                              o3d.utility.Vector2iVector(b.astype(np.int32)))
    ls.paint_uniform_color(color)
    return ls


def session_layers(s: Any, selected: int | None = None) -> list[Layer]:
    """The view's layers for session ``s`` (:class:`~ndi_studio.gui.session.Session`);
    ``selected``: a segment id whose outline is drawn highlighted."""
    out: list[Layer] = []
    if s.scan is not None and s.part is None:
        if s.scan.is_mesh:
            out.append(Layer("scan", painted(s.scan.to_mesh(), SCAN_COLOR), "mesh", "scan", key=s.key("scan")))
        else:
            step = max(1, int(np.ceil(s.scan.n_points / VIEW_POINTS)))   # display only
            pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(s.scan.points[::step]))
            pc.paint_uniform_color(SCAN_COLOR)
            out.append(Layer("scan", pc, "points", "scan", 2.0, s.key("scan")))
    if s.part is not None and not s.segments:
        out.append(Layer("mesh", painted(s.part.mesh, MESH_COLOR, SCENE_TRIANGLES), "mesh", "mesh",
                         key=s.key("mesh")))
    if s.segments:
        out.append(Layer("segments", merged_segments(s.segments), "mesh", "segments", key=s.key("segment")))
        chosen = [g for g in s.segments if selected is not None and int(g.id) == int(selected)]
        if chosen:
            out.append(Layer("selected_segment", outline(chosen[0].mesh), "lines", "selection", 4.0,
                             f"{s.key('segment')}:{int(selected)}"))
    if s.coverage is not None and s.part is not None:
        for name, m in scanmap_meshes(s.part.mesh, s.coverage.tri_pass_count):
            out.append(Layer(f"scanmap_{name}", m, "mesh", "scanmap", key=s.key("plan")))
    if s.plan is not None:
        scan, transit, points, skips = pass_geometry(s.plan, lift=0.6)
        k = s.key("plan")
        out += [Layer("passes_scan", scan, "lines", "passes", 2.0, k),
                Layer("passes_transit", transit, "lines", "passes", 1.0, k),
                Layer("pass_points", points, "points", "passes", 3.0, k),
                Layer("skip_points", skips, "points", "passes", 7.0, k)]
        corners, edges, polys, ctrls = decision_geometry(s.plan)
        out += [Layer("planner_corners", corners, "points", "decisions", 9.0, k),
                Layer("bezier_edges", edges, "lines", "decisions", 3.0, k),
                Layer("control_polygons", polys, "lines", "decisions", 1.0, k),
                Layer("control_points", ctrls, "points", "decisions", 5.0, k)]
    if s.preview is not None and s.robot_model is not None and len(s.preview):
        from .robot_view import robot_layers

        out += robot_layers(s.preview, s.robot_model[0], s.robot_model[1], s.robot_index, group="robot")
    pts = s.decisions.corner_points()
    if len(pts):
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        pc.paint_uniform_color(CORNER_POINT)
        out.append(Layer("corners", pc, "points", "decisions", 10.0, s.key("corners")))
    picks = s.decisions.edge_pick_points()
    if len(picks):
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(picks))
        pc.paint_uniform_color(EDGE_PICK)
        out.append(Layer("edge_picks", pc, "points", "decisions", 10.0, s.key("corners")))
    return out


class SegmentPicker:
    """Ray casts at the segments (Open3D RaycastingScene, built once per segmentation)."""

    def __init__(self, segments):
        self.scene = o3d.t.geometry.RaycastingScene()
        self.ids = {}
        for s in segments:
            gid = self.scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(s.mesh))
            self.ids[int(gid)] = int(s.id)

    def cast(self, origin, direction) -> tuple[int, np.ndarray] | None:
        """(segment id, hit point mm) of the ray from ``origin`` along ``direction``, or None."""
        d = np.asarray(direction, dtype=float).reshape(3)
        d = d / (np.linalg.norm(d) or 1.0)
        ray = np.concatenate([np.asarray(origin, dtype=float).reshape(3), d])[None].astype(np.float32)
        hit = self.scene.cast_rays(o3d.core.Tensor(ray))
        t = float(hit["t_hit"].numpy()[0])
        if not np.isfinite(t):
            return None
        return self.ids[int(hit["geometry_ids"].numpy()[0])], ray[0, :3].astype(float) + t * d
