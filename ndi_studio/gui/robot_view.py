"""The robot in the window's 3-D view: the robot drawn at a target's joint values, and
the targets that fail.

The check itself is the pipeline's (:func:`ndi_studio.job.robot_check.preview_program`:
the post-processor's own check, no RAPID written; re-exported here for the window);
:func:`robot_mesh` draws the arm and tool shapes
(:func:`ndi_studio.job.robot_check.robot_for_view`) as one vertex-coloured mesh (lighting baked
in, like the view's other meshes, see :func:`ndi_studio.gui.view.shade`);
:func:`failed_targets_cloud` marks the failing targets; :func:`robot_text` is the
panel text of one target. Plain Open3D geometry, no window code.

Units: mm, the robot base frame (wobj0); joint values radians inside, degrees in text.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Sequence

import numpy as np
import open3d as o3d

from ..geometry import z_axis_rotation
from ..job.robot_check import ProgramPreview, capsules_at, preview_program
from .view import Layer, shade

#: Colours (RGB 0..1) of the robot's parts: ABB orange arm, grey base and wrist, dark
#: probe, light-blue water column.
PART_COLORS = MappingProxyType({
    "base": (0.45, 0.47, 0.50),
    "arm": (0.93, 0.45, 0.10),
    "wrist": (0.62, 0.64, 0.67),
    "tool": (0.16, 0.16, 0.18),
    "water": (0.60, 0.80, 0.97),
})

#: Colour of the targets that fail the robot check: a crimson apart from the scan
#: map's red and the corners' magenta (:mod:`ndi_studio.palette`).
FAILED_TARGET_COLOR = (1.0, 0.0, 0.35)

#: Sides of the drawn capsules' cross-section (a capsule is then ~250 triangles).
MESH_RESOLUTION = 16


def _capsule_piece(a: np.ndarray, b: np.ndarray, radius: float, flat: bool, resolution: int
                   ) -> o3d.geometry.TriangleMesh:
    """A capsule (two spheres and a cylinder) or a closed cylinder from a to b, mm."""
    d = b - a
    length = float(np.linalg.norm(d))
    mesh = o3d.geometry.TriangleMesh()
    if length > 1e-9:
        cyl = o3d.geometry.TriangleMesh.create_cylinder(radius, length, resolution=resolution, split=1)
        cyl.rotate(z_axis_rotation(d), center=np.zeros(3))
        cyl.translate((a + b) / 2.0)
        mesh += cyl
    if not flat or length <= 1e-9:
        for end in (a, b) if length > 1e-9 else (a,):
            ball = o3d.geometry.TriangleMesh.create_sphere(radius, resolution=max(4, resolution // 2))
            ball.translate(end)
            mesh += ball
    return mesh


def robot_mesh(robot, q: np.ndarray, shapes: Sequence,
               resolution: int = MESH_RESOLUTION) -> o3d.geometry.TriangleMesh:
    """All ``shapes`` placed at joint values ``q`` (rad, finite) as ONE triangle mesh in
    the robot base frame, mm, vertex-coloured by part (:data:`PART_COLORS`, lighting
    baked in). ``resolution``: sides of a shape's cross-section. ValueError on a q with
    NaN (an unsolved target has no posture to draw)."""
    A, B, radii = capsules_at(robot, shapes, q)
    out = o3d.geometry.TriangleMesh()
    for s, a, b, r in zip(shapes, A, B, radii):
        piece = _capsule_piece(a, b, float(r), s.flat_ends, resolution)
        piece.compute_vertex_normals()
        out += shade(piece, PART_COLORS.get(s.part, PART_COLORS["arm"]))
    return out


def failed_targets_cloud(preview: ProgramPreview) -> o3d.geometry.PointCloud:
    """The failing targets' TCP positions (mm, base frame) painted
    :data:`FAILED_TARGET_COLOR`; empty when every target passes."""
    pts = np.asarray(preview.position, dtype=float)[~np.asarray(preview.ok, dtype=bool)]
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts.reshape(-1, 3)))
    pc.paint_uniform_color(FAILED_TARGET_COLOR)
    return pc


def robot_text(preview: ProgramPreview, i: int) -> str:
    """A few lines on target ``i`` (program order): its label, TCP position, the six
    joint values in degrees, confdata [cf1, cf4, cf6, cfx], and why it fails (or a
    non-blocking note)."""
    n = len(preview)
    if not -n <= i < n:
        raise IndexError(f"target {i} of {n}")
    x, y, z = preview.position[i]
    lines = [preview.label[i], f"TCP ({x:.1f}, {y:.1f}, {z:.1f}) mm"]
    q = preview.q[i]
    if np.isfinite(q).all():
        lines.append("axes " + " ".join(f"{v:.1f}" for v in np.degrees(q)) + " deg")
        lines.append("confdata [" + ", ".join(str(int(c)) for c in preview.confdata[i]) + "]")
    else:
        lines.append("axes: no joint solution")
    if preview.ok[i]:
        lines.append("ok")
    else:
        lines.append(f"FAILS: {preview.reason[i]}")
    if preview.note and preview.note[i]:
        lines.append(f"note: {preview.note[i]}")
    return "\n".join(lines)


def robot_layers(preview: ProgramPreview, robot, shapes: Sequence, i: int,
                 group: str = "robot", point_size: float = 8.0) -> list[Layer]:
    """View layers for target ``i``: the robot at its posture (omitted when unsolved)
    and the failing targets (omitted when none)."""
    layers = []
    q = preview.q[i]
    if np.isfinite(q).all():
        key = "robot:" + ",".join(f"{v:.6f}" for v in q)
        layers.append(Layer("robot", robot_mesh(robot, q, shapes), "mesh", group, key=key))
    if preview.n_failed:
        key = f"failed:{preview.n_failed}:{np.round(preview.position[~preview.ok], 3).sum():.3f}"
        layers.append(Layer("robot failed targets", failed_targets_cloud(preview), "points", group,
                            size=point_size, key=key))
    return layers
