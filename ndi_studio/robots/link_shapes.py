"""The robot's links and the probe tool as simple convex shapes: capsules for the
arm, flat-ended cylinders for the base, the probe body and its water column.

They serve the window's drawing of the robot (:mod:`ndi_studio.gui.robot_view`) and a
collision check (Pinocchio + coal, :func:`geometry_model`). Every shape is a segment
``a`` → ``b`` with a radius, fixed in the local frame of the Pinocchio joint it moves
with, so its pose at joint values ``q`` comes from Pinocchio's ``data.oMi``.

Units and frames: millimetres and radians at this module's surface (Pinocchio works in
metres; the conversion is done here). ``parent_joint`` is a Pinocchio joint index:
0 is the universe (the robot base frame, fixed), 1..6 are axes 1..6 of the arm.
World positions are in the robot base frame (wobj0), mm.

The arm's shapes come from the robot's registry entry
(:attr:`~ndi_studio.robots.spec.RobotSpec.links`; for the IRB-120 base 90, upper arm
60, elbow 50, forearm 50, wrist 40 mm radius): the base a flat-ended cylinder from the
floor (z = 0) up to axis 2, each moving link a capsule from its joint's origin to the
next joint's origin. The entry's joint offsets are checked against the model's
(:func:`arm_shapes` refuses a URDF that differs), so the shapes fit the arm they move
with. The radii are estimates rounded up so the shapes enclose the castings — not
published figures: measure the robot before relying on a few millimetres of clearance.

The tool (see :class:`~ndi_studio.robots.robot_model.ToolFrame`): the TCP is the
on-surface point, ``[tool] tcp_xyz`` in tool0 (default cell: 160 mm out of the
flange), and it includes the water column of ``[probe] standoff`` (default 10 mm). So
the probe face is ``standoff`` back from the TCP along the tool's z: the probe body is
a cylinder from the flange centre to the probe face, of radius ``[tool] body_radius``
(:data:`DEFAULT_TOOL_RADIUS_MM` when not given), and the water column a cylinder from
the probe face to the TCP enclosing the probe's footprint (``scan_width`` ×
``breadth``, default 32 × 10 mm: radius 16.8 mm).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from ..geometry import z_axis_rotation
from ..types import ProbeSpec
from .robot_model import RobotModel, robot_for_cell

#: Radius of the probe body of the default cell (the linear phased-array probe in its
#: holder, Ø 44 mm), mm. The cell file has no key for it: pass another to the functions.
DEFAULT_TOOL_RADIUS_MM = 22.0

PARTS = ("base", "arm", "wrist", "tool", "water")


def _vec3(v: Any, what: str) -> np.ndarray:
    a = np.array(v, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.isfinite(a).all():
        raise ValueError(f"{what} must be 3 finite numbers, got {v!r}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Capsule:
    """A capsule: all points within ``radius`` of the segment ``a`` → ``b``.

    name: what it is ("upper_arm", "probe", …); parent_joint: the Pinocchio joint it
    moves with (0 = the fixed base frame, 1..6 = axes 1..6); a, b: (3,) segment end
    points in that joint's local frame, mm (stored read-only); radius: mm; part: the
    drawing class, one of :data:`PARTS`. Compared by identity (arrays inside).
    """

    name: str
    parent_joint: int
    a: np.ndarray
    b: np.ndarray
    radius: float
    part: str = "arm"

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _vec3(self.a, f"{self.name}: a"))
        object.__setattr__(self, "b", _vec3(self.b, f"{self.name}: b"))
        object.__setattr__(self, "radius", float(self.radius))
        object.__setattr__(self, "parent_joint", int(self.parent_joint))
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"{self.name}: radius must be positive, got {self.radius!r}")
        if self.parent_joint < 0:
            raise ValueError(f"{self.name}: parent_joint must be >= 0, got {self.parent_joint}")
        if self.part not in PARTS:
            raise ValueError(f"{self.name}: part must be one of {PARTS}, got {self.part!r}")

    #: whether the ends are flat discs (a cylinder) rather than hemispheres
    flat_ends = False

    @property
    def length(self) -> float:
        """Length of the segment a → b, mm (a capsule is ``2 radius`` longer)."""
        return float(np.linalg.norm(self.b - self.a))

    def inflated(self, margin_mm: float) -> "Capsule":
        """The same shape with ``margin_mm`` added to its radius (a capsule then grows
        by the margin in every direction, a cylinder only sideways)."""
        return replace(self, radius=self.radius + float(margin_mm))

    def placement(self) -> pin.SE3:
        """Placement in the parent joint's frame of a z-axis shape centred on the
        segment (coal's convention), metres."""
        d = self.b - self.a
        return pin.SE3(z_axis_rotation(d), (self.a + self.b) / 2000.0)

    def coal_geometry(self):
        """The coal shape (metres): ``coal.Capsule`` / ``coal.Cylinder`` along z."""
        import coal

        cls = coal.Cylinder if self.flat_ends else coal.Capsule
        return cls(self.radius / 1000.0, self.length / 1000.0)


@dataclass(frozen=True, eq=False)
class Cylinder(Capsule):
    """A cylinder with flat ends: all points within ``radius`` of the axis a → b and
    between the end discs at a and b (same fields and units as :class:`Capsule`).
    Where a capsule is needed (e.g. :func:`world_capsules`), the capsule of the same
    radius encloses it."""

    flat_ends = True


def _joint_offsets_mm(robot: RobotModel) -> np.ndarray:
    """(njoints - 1, 3) translation of each joint's placement in its parent joint, mm."""
    return np.array([np.array(robot.model.jointPlacements[j].translation) * 1000.0
                     for j in range(1, robot.model.njoints)])


def _checked_offsets(robot: RobotModel) -> np.ndarray:
    """The model's joint offsets of axes 1..6 (mm, each in its parent joint's frame),
    after checking they are its registry entry's and that every joint frame is parallel
    to its parent's (ValueError otherwise)."""
    spec = robot.spec
    if spec is None:
        raise ValueError(f"robot {robot.name} has no registry entry: its link shapes are unknown")
    model = robot.model
    if model.njoints != 7 or robot.nq != 6:
        raise ValueError(f"robot {robot.name} has {robot.nq} axes: the link shapes are for 6 axes")
    offsets = _joint_offsets_mm(robot)
    rotations = [np.array(model.jointPlacements[j].rotation) for j in range(1, model.njoints)]
    if (np.abs(offsets - np.array(spec.joint_offsets_mm)).max() > 1.0
            or any(np.abs(r - np.eye(3)).max() > 1e-9 for r in rotations)):
        raise ValueError(f"robot {robot.name} is not the {spec.title} of data/{spec.urdf} "
                         f"(joint offsets {np.round(offsets, 1).tolist()} mm)")
    return offsets


def arm_shapes(robot: RobotModel) -> list[Capsule]:
    """The arm's shapes (its registry entry's ``links``), each from its joint's origin
    to the next joint's origin in its joint's local frame, mm (the base from the floor
    up to axis 2, which lies on axis 1: joints 1 and 2 have no sideways offset)."""
    offsets = _checked_offsets(robot)
    if np.abs(offsets[:2, :2]).max() > 1e-6:
        raise ValueError(f"robot {robot.name}: axis 2 is not on axis 1, the base shape does not fit")
    shapes: list[Capsule] = []
    for link in robot.spec.links:
        if link.joint == 0:
            shapes.append(Cylinder(link.name, 0, np.zeros(3), offsets[0] + offsets[1], link.radius_mm, link.part))
        else:
            shapes.append(Capsule(link.name, link.joint, np.zeros(3), offsets[link.joint], link.radius_mm, link.part))
    return shapes


def tool_shapes(robot: RobotModel, probe: Any = None,
                tool_radius_mm: float = DEFAULT_TOOL_RADIUS_MM) -> list[Capsule]:
    """The probe body and the water column as cylinders on the joint tool0 is fixed to.

    probe: anything with ``standoff``, ``scan_width`` and ``breadth`` in mm (the cell's
    ``[probe]``, a :class:`~ndi_studio.types.ProbeSpec`); None: the default cell's.
    The water column runs from the probe face to the TCP (``robot.tcp_frame``), the
    probe body from the flange centre (tool0's origin) to the probe face; the face is
    ``standoff`` back from the TCP along the TCP's z (into the part). ValueError when
    the standoff is not shorter than the flange → TCP distance.
    """
    probe = ProbeSpec() if probe is None else probe
    model = robot.model
    tip = model.frames[model.getFrameId(robot.tip_frame)]
    tcp = model.frames[robot.tcp_frame]
    if tcp.parentJoint != tip.parentJoint:
        raise ValueError("the TCP and the flange frame must move with the same joint")
    flange = np.array(tip.placement.translation) * 1000.0
    tcp_pos = np.array(tcp.placement.translation) * 1000.0
    tool_z = np.array(tcp.placement.rotation)[:, 2]
    standoff = float(probe.standoff)
    if not standoff < np.linalg.norm(tcp_pos - flange):
        raise ValueError(f"the standoff ({standoff:g} mm) must be shorter than the flange → TCP distance "
                         f"({np.linalg.norm(tcp_pos - flange):.1f} mm): check [tool] tcp_xyz")
    face = tcp_pos - standoff * tool_z
    water_radius = 0.5 * float(np.hypot(probe.scan_width, probe.breadth))
    j = int(tip.parentJoint)
    return [Cylinder("probe", j, flange, face, tool_radius_mm, "tool"),
            Cylinder("water", j, face, tcp_pos, water_radius, "water")]


def robot_shapes(robot: RobotModel, tool_radius_mm: float = DEFAULT_TOOL_RADIUS_MM, margin_mm: float = 0.0,
                 probe: Any = None) -> list[Capsule]:
    """The arm (:func:`arm_shapes`) and its probe tool (:func:`tool_shapes`) in
    chain order base → upper arm → elbow → forearm → wrist → probe → water, every radius
    grown by ``margin_mm`` (mm, ≥ 0; for a clearance check). Segment end points are in
    each shape's joint frame, mm; consecutive shapes meet at the joint origins, the
    probe at the flange, the water column ends at the TCP."""
    if margin_mm < 0:
        raise ValueError(f"margin_mm must not be negative, got {margin_mm}")
    shapes = arm_shapes(robot) + tool_shapes(robot, probe, tool_radius_mm)
    return [s.inflated(margin_mm) for s in shapes] if margin_mm else shapes


def shapes_for_cell(cell, robot: RobotModel | None = None, tool_radius_mm: float | None = None,
                    margin_mm: float = 0.0) -> list[Capsule]:
    """:func:`robot_shapes` for a :class:`~ndi_studio.config.CellConfig`: its robot (or
    ``robot``), its ``[probe]`` and its probe body (``[tool] body_radius``, unless
    ``tool_radius_mm`` is given)."""
    if robot is None:
        robot = robot_for_cell(cell)
    radius = cell.tool.body_radius if tool_radius_mm is None else tool_radius_mm
    return robot_shapes(robot, radius, margin_mm, probe=cell.probe)


def joint_placements(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World placements of every Pinocchio joint at ``q`` (rad), the universe (0)
    included: (njoints, 3, 3) rotations and (njoints, 3) origins in mm, base frame."""
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.shape != (robot.nq,) or not np.isfinite(q).all():
        raise ValueError(f"q must be {robot.nq} finite joint values (rad), got {q.tolist()}")
    pin.forwardKinematics(robot.model, robot.data, q)
    oMi = robot.data.oMi
    rs = np.array([np.array(oMi[j].rotation) for j in range(robot.model.njoints)])
    ps = np.array([np.array(oMi[j].translation) for j in range(robot.model.njoints)]) * 1000.0
    return rs, ps


def world_capsules(robot: RobotModel, shapes: Sequence[Capsule], q: np.ndarray
                   ) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """The shapes placed at joint values ``q`` (rad): (names, A (K, 3), B (K, 3),
    radii (K,)), segment end points in the robot base frame, mm. A cylinder comes out
    as its segment and radius (the capsule of that radius encloses it)."""
    rs, ps = joint_placements(robot, q)
    if not shapes:
        return [], np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    idx = np.array([s.parent_joint for s in shapes], dtype=int)
    if idx.max() >= len(rs):
        raise ValueError(f"a shape's parent_joint ({idx.max()}) is not a joint of {robot.name}")
    a = np.array([s.a for s in shapes])
    b = np.array([s.b for s in shapes])
    r, p = rs[idx], ps[idx]
    A = np.einsum("kij,kj->ki", r, a) + p
    B = np.einsum("kij,kj->ki", r, b) + p
    return [s.name for s in shapes], A, B, np.array([s.radius for s in shapes])


def geometry_model(robot: RobotModel, shapes: Sequence[Capsule]) -> pin.GeometryModel:
    """A Pinocchio collision model (coal shapes, metres) of ``shapes``: one
    GeometryObject per shape, named as the shape, on its parent joint. No collision
    pairs are added (adjacent links overlap at their joints by construction)."""
    gm = pin.GeometryModel()
    for s in shapes:
        gm.addGeometryObject(pin.GeometryObject(s.name, s.parent_joint, s.placement(), s.coal_geometry()))
    return gm
