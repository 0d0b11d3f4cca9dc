"""The robot in the window's 3-D view: the program's targets as the post-processor
checks them, the robot drawn at a target's joint values, and the targets that fail.

:func:`preview_program` runs the post-processor's own check
(:class:`~ndi_studio.postproc.post.Verifier`, no RAPID written) and lays the robot
targets out in program order; :func:`robot_mesh` draws the arm and tool shapes of
:mod:`ndi_studio.postproc.link_shapes` as one vertex-coloured mesh (lighting baked
in, like the view's other meshes, see :func:`ndi_studio.gui.view.shade`);
:func:`failed_targets_cloud` marks the failing targets; :func:`robot_text` is the
panel text of one target. Plain Open3D geometry, no window code.

Units: mm, the robot base frame (wobj0); joint values radians inside, degrees in text.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Sequence

import numpy as np
import open3d as o3d

from ..config import CellConfig
from ..postproc.link_shapes import Capsule, world_capsules, z_axis_rotation
from ..postproc.post import Offence, Verifier, check_inputs
from ..postproc.robot_model import RobotModel
from ..postproc.targets import APPROACH, RETRACT
from ..types import Plan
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


@dataclass
class ProgramPreview:
    """The program's robot targets in program order (N rows, every pass: approach,
    its points, retract), as :class:`~ndi_studio.postproc.post.Verifier` solved them.

    position: (N, 3) TCP target, mm, base frame (rounded as RAPID writes it);
    q: (N, 6) joint values, rad (NaN where unsolved); confdata: (N, 4) int
    [cf1, cf4, cf6, cfx] (zeros where q is NaN); ok: (N,) True where the target and
    the move to it pass every blocking check; reason: (N,) why a target fails ("" when
    ok); note: (N,) non-blocking findings (axis speed: the controller slows down
    there), "" when none; label: (N,) e.g. "seg 3 pass 2 target 5 (scan)";
    segment, pass_index, index: (N,) the plan's segment id, pass number and point index
    (-1 approach, n retract).
    """

    position: np.ndarray
    q: np.ndarray
    confdata: np.ndarray
    ok: np.ndarray
    reason: list[str]
    label: list[str]
    segment: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    pass_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    note: list[str] = field(default_factory=list)
    #: the motions that would hit the part, the table or a fixture even lifted (one line each)
    collisions: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.position)

    @property
    def n_failed(self) -> int:
        """Number of targets that fail the checks."""
        return int(np.count_nonzero(~self.ok))

    def failed(self) -> np.ndarray:
        """Row numbers of the failing targets, in program order."""
        return np.nonzero(~self.ok)[0]

    def to_dict(self) -> dict:
        """Plain data (a saved session's ``results/robot_preview.json``): positions mm,
        joints rad rounded to 1e-9 (null where unsolved), the rest as they are."""
        q = np.round(np.asarray(self.q, dtype=float), 9)
        return {"position": np.round(self.position, 6).tolist(),
                "q": [[None if not np.isfinite(v) else float(v) for v in row] for row in q],
                "confdata": np.asarray(self.confdata, dtype=int).tolist(), "ok": [bool(v) for v in self.ok],
                "reason": list(self.reason), "label": list(self.label),
                "segment": np.asarray(self.segment, dtype=int).tolist(),
                "pass_index": np.asarray(self.pass_index, dtype=int).tolist(),
                "index": np.asarray(self.index, dtype=int).tolist(), "note": list(self.note),
                "collisions": list(self.collisions)}

    @classmethod
    def from_dict(cls, d: dict) -> "ProgramPreview":
        """The preview :meth:`to_dict` wrote; ValueError / KeyError / TypeError when it
        is not one (rows of different lengths, wrong shapes)."""
        q = np.array([[np.nan if v is None else float(v) for v in row] for row in d["q"]], dtype=float)
        pv = cls(position=np.asarray(d["position"], dtype=float).reshape(-1, 3), q=q.reshape(-1, 6),
                 confdata=np.asarray(d["confdata"], dtype=int).reshape(-1, 4),
                 ok=np.asarray(d["ok"], dtype=bool), reason=[str(x) for x in d["reason"]],
                 label=[str(x) for x in d["label"]], segment=np.asarray(d["segment"], dtype=int),
                 pass_index=np.asarray(d["pass_index"], dtype=int), index=np.asarray(d["index"], dtype=int),
                 note=[str(x) for x in d["note"]], collisions=[str(x) for x in d["collisions"]])
        n = len(pv.position)
        if any(len(x) != n for x in (pv.q, pv.confdata, pv.ok, pv.reason, pv.label, pv.segment, pv.pass_index,
                                     pv.index, pv.note)):
            raise ValueError("the preview's rows differ in length")
        return pv


def _by_target(offences: Sequence[Offence]) -> dict[tuple[int, int, int], str]:
    """(segment, pass, index) → the offences' text ("problems: reason", joined by "; ")."""
    out: dict[tuple[int, int, int], list[str]] = {}
    for o in offences:
        out.setdefault((o.segment, o.pass_index, o.index), []).append(f"{', '.join(o.problems)}: {o.reason}")
    return {k: "; ".join(v) for k, v in out.items()}


def _label(segment: int, pass_index: int, index: int, kind: int, scan: np.ndarray) -> str:
    if kind == APPROACH:
        what = "approach"
    elif kind == RETRACT:
        what = "retract"
    else:
        what = "scan" if bool(scan[index]) else "skip"
    return f"seg {segment} pass {pass_index} target {index} ({what})"


def preview_program(plan: Plan, cell: CellConfig, verifier: Verifier | None = None,
                    obstacles=None) -> ProgramPreview:
    """Check ``plan`` on the cell's robot exactly as ``ndi-studio post`` does (the same
    input checks, NdiError on a plan the post-processor refuses outright, e.g. another
    standoff; then :meth:`Verifier.verify`) and lay out every robot target. Writes
    nothing. ``verifier``: a :class:`Verifier` of ``cell`` to reuse (building one loads
    the robot model); ``obstacles``: the cell's, to check every motion for collision
    as the post-processor does (when every target passes)."""
    check_inputs(plan, cell)
    verifier = verifier or Verifier(cell)
    ver = verifier.verify(plan)
    collisions: list[str] = []
    if ver.ok and obstacles is not None:
        from ..postproc.cell_check import check_program

        check, _ = check_program(cell, verifier.solver, ver.solved, verifier.q_home, obstacles)
        collisions = [c.line() for c in check.collisions]
    blocking, speed = _by_target(ver.offences), _by_target(ver.speed_flags)
    passes = [p for seg in plan.segments for p in seg.passes]
    if len(passes) != len(ver.solved):
        raise RuntimeError(f"the verifier solved {len(ver.solved)} passes of {len(passes)}")
    pos, qs, conf, ok, reason, note, label, sid, pid, idx = [], [], [], [], [], [], [], [], [], []
    for p, sp in zip(passes, ver.solved):
        t = sp.targets
        finite = np.isfinite(sp.q).all(axis=1)
        pos.append(t.pos)
        qs.append(sp.q)
        conf.append(np.where(finite[:, None], sp.conf, 0))
        for row in range(len(t)):
            key = (t.segment, t.pass_index, int(t.index[row]))
            why = blocking.get(key, "" if finite[row] else "unsolved: no joint solution")
            ok.append(not why)
            reason.append(why)
            note.append(speed.get(key, ""))
            label.append(_label(t.segment, t.pass_index, int(t.index[row]), int(t.kind[row]), p.scan))
            sid.append(t.segment)
            pid.append(t.pass_index)
            idx.append(int(t.index[row]))
    return ProgramPreview(
        position=np.concatenate(pos) if pos else np.zeros((0, 3)),
        q=np.concatenate(qs) if qs else np.zeros((0, 6)),
        confdata=np.concatenate(conf).astype(int) if conf else np.zeros((0, 4), dtype=int),
        ok=np.array(ok, dtype=bool), reason=reason, label=label, segment=np.array(sid, dtype=int),
        pass_index=np.array(pid, dtype=int), index=np.array(idx, dtype=int), note=note, collisions=collisions)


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


def robot_mesh(robot: RobotModel, q: np.ndarray, shapes: Sequence[Capsule],
               resolution: int = MESH_RESOLUTION) -> o3d.geometry.TriangleMesh:
    """All ``shapes`` placed at joint values ``q`` (rad, finite) as ONE triangle mesh in
    the robot base frame, mm, vertex-coloured by part (:data:`PART_COLORS`, lighting
    baked in). ``resolution``: sides of a shape's cross-section. ValueError on a q with
    NaN (an unsolved target has no posture to draw)."""
    _, A, B, radii = world_capsules(robot, shapes, q)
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


def robot_layers(preview: ProgramPreview, robot: RobotModel, shapes: Sequence[Capsule], i: int,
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
