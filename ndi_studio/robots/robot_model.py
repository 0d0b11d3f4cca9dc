"""Robot model for post-processing: a Pinocchio arm with the probe tool frame.

The arm comes from its registry entry (:mod:`ndi_studio.robots`): a URDF in
``ndi_studio/data`` (ABB calibration position at zero angles, ABB axis signs, frame
``tool0`` = ABB's tool0 with z out of the flange). The probe tool of the cell file is added on top of ``tool0``: a frame ``tcp`` at the
TCP offset and orientation (``[tool] tcp_xyz``, ``tcp_quat``), and the tool's mass at
its centre of gravity appended to the last link. The TCP is the on-surface point
(probe face plus water-column standoff).

Units at this module's surface: millimetres and radians (Pinocchio itself works in
metres). Rotations are 3×3 matrices whose columns are the frame's axes in the base
frame; quaternions are w first.

Plan poses (z out of the part) become tool poses (z into the part) by a 180° turn
about the pose's own x axis: :func:`plan_to_tool_rotation`.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import NdiError
from ..geometry import quat_to_matrix
from .registry import robot_spec
from .spec import RobotSpec

# 180° about x: (x, y, z) -> (x, -y, -z)
_FLIP_X = np.diag([1.0, -1.0, -1.0])


def plan_to_tool_rotation(r_pose: np.ndarray) -> np.ndarray:
    """(…, 3, 3) plan-pose rotations → tool rotations (180° turn about the pose's x)."""
    return np.asarray(r_pose, dtype=float) @ _FLIP_X


@dataclass(frozen=True)
class ToolFrame:
    """The probe tool relative to ABB's tool0 (the flange frame, z out of the flange).

    xyz: TCP position, mm. quat: TCP orientation, w first (normalised here).
    mass_kg, cog_xyz: load for the tooldata and the model (mm, tool0 frame).
    """

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    mass_kg: float = 0.0
    cog_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def from_config(cls, tool) -> "ToolFrame":
        """From a cell's ``[tool]`` (:class:`~ndi_studio.config.ToolConfig`: ``tcp_xyz``,
        ``tcp_quat``, ``mass_kg``, ``cog_xyz``)."""
        q = np.asarray(tool.tcp_quat, dtype=float)
        q = q / np.linalg.norm(q)
        return cls(tuple(float(v) for v in tool.tcp_xyz), tuple(float(v) for v in q),
                   float(tool.mass_kg), tuple(float(v) for v in tool.cog_xyz))

    def rotation(self) -> np.ndarray:
        return quat_to_matrix(np.asarray(self.quat, dtype=float))

    def se3(self) -> pin.SE3:
        """Placement of the TCP in tool0, metres."""
        return pin.SE3(self.rotation(), np.asarray(self.xyz, dtype=float) / 1000.0)


def data_path(name: str) -> Path:
    """Path of a file shipped in ``ndi_studio/data``."""
    return Path(str(resources.files("ndi_studio").joinpath("data", name)))


def example_robot_urdf(relative: str) -> Path:
    """A URDF shipped by the ``example-robot-data`` wheel, e.g.
    ``ur_description/urdf/ur5_robot.urdf``; NdiError if the package is missing."""
    for entry in sys.path:
        p = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots" / relative
        if p.is_file():
            return p
    raise NdiError(f"example-robot-data model {relative} not found",
                   "install the example-robot-data package (pip install example-robot-data)")


class RobotModel:
    """A serial arm loaded with Pinocchio plus a TCP frame.

    ``tip_frame`` is the frame the tool is mounted on (ABB: ``tool0``). Joint values
    are radians in the model's own sign and zero convention (for ABB's robots ABB's).
    ``spec``: the registry entry the model was built from (None for a bare URDF: no
    link shapes then). One instance owns its Pinocchio data: use one instance per thread.
    """

    def __init__(self, model: pin.Model, tip_frame: str, tool: ToolFrame | None = None,
                 name: str = "robot", wrist_joint: int = 4, spec: RobotSpec | None = None):
        self.name = name
        self.spec = spec
        self.model = model
        if not model.existFrame(tip_frame):
            raise NdiError(f"robot model {name} has no frame {tip_frame!r}")
        self.tip_frame = tip_frame
        self.tool = tool or ToolFrame()
        tip_id = model.getFrameId(tip_frame)
        tip = model.frames[tip_id]
        parent_joint = tip.parentJoint
        tcp_in_joint = tip.placement * self.tool.se3()
        self.tcp_frame = model.addFrame(
            pin.Frame("tcp", parent_joint, tip_id, tcp_in_joint, pin.FrameType.OP_FRAME))
        if self.tool.mass_kg > 0:
            cog = tip.placement.act(np.asarray(self.tool.cog_xyz, dtype=float) / 1000.0)
            model.appendBodyToJoint(parent_joint, pin.Inertia(self.tool.mass_kg, np.zeros(3), np.zeros((3, 3))),
                                    pin.SE3(np.eye(3), cog))
        self.data = model.createData()
        self.nq = model.nq
        self.lower = np.array(model.lowerPositionLimit, dtype=float)
        self.upper = np.array(model.upperPositionLimit, dtype=float)
        self.velocity = np.array(model.velocityLimit, dtype=float)
        self.joint_names = [str(n) for n in list(model.names)[1:]]
        self.wrist_joint = wrist_joint  # index of the joint whose zero is the wrist singularity

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_urdf(cls, path: str | Path, tip_frame: str, tool: ToolFrame | None = None,
                  name: str | None = None, wrist_joint: int = 4) -> "RobotModel":
        path = Path(path)
        if not path.is_file():
            raise NdiError(f"robot model {path} does not exist")
        try:
            model = pin.buildModelFromUrdf(str(path))
        except Exception as e:  # Pinocchio raises plain RuntimeError/ValueError
            raise NdiError(f"cannot load robot model {path}: {e}") from None
        return cls(model, tip_frame, tool, name or path.stem, wrist_joint)

    @classmethod
    def from_spec(cls, spec: RobotSpec | str, tool=None) -> "RobotModel":
        """The robot of a registry entry (or its ``[robot] model`` key) with the given
        probe tool."""
        if isinstance(spec, str):
            spec = robot_spec(spec)
        if tool is not None and not isinstance(tool, ToolFrame):      # a cell's [tool]
            tool = ToolFrame.from_config(tool)
        robot = cls.from_urdf(data_path(spec.urdf), spec.tip_frame, tool, spec.model, wrist_joint=spec.wrist_joint)
        robot.spec = spec
        return robot

    @classmethod
    def irb120(cls, tool=None) -> "RobotModel":
        """The ABB IRB-120 (registry entry ``irb120``) with the given probe tool."""
        return cls.from_spec("irb120", tool)

    # ----------------------------------------------------------------- kinematics
    def fk(self, q: np.ndarray, frame: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Pose of the TCP (or ``frame``) at joint values ``q`` (rad): (R 3×3, p mm)."""
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        m = pin.updateFramePlacement(self.model, self.data, self.tcp_frame if frame is None else frame)
        return np.array(m.rotation), np.array(m.translation) * 1000.0

    def fk_batch(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP poses for (N, nq) joint values: (N, 3, 3) rotations, (N, 3) mm."""
        qs = np.asarray(qs, dtype=float).reshape(-1, self.nq)
        rs = np.empty((len(qs), 3, 3))
        ps = np.empty((len(qs), 3))
        model, data, fid = self.model, self.data, self.tcp_frame
        for i, q in enumerate(qs):
            pin.forwardKinematics(model, data, q)
            m = pin.updateFramePlacement(model, data, fid)
            rs[i] = m.rotation
            ps[i] = m.translation
        return rs, ps * 1000.0

    def joint_origins(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World placements of every joint frame at ``q``: (nq, 3, 3) rotations, (nq, 3) mm."""
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        rs = np.array([np.array(self.data.oMi[j].rotation) for j in range(1, self.model.njoints)])
        ps = np.array([np.array(self.data.oMi[j].translation) for j in range(1, self.model.njoints)])
        return rs, ps * 1000.0

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        return np.all((q >= self.lower - tol) & (q <= self.upper + tol), axis=-1)

    def wrap_into_limits(self, q: np.ndarray) -> np.ndarray:
        """Shift each joint by whole turns to bring it inside its limits where possible
        (towards zero otherwise); works on (…, nq)."""
        q = np.array(q, dtype=float)
        two_pi = 2 * np.pi
        for j in range(self.nq):
            v = q[..., j]
            k_lo = np.ceil((self.lower[j] - v) / two_pi - 1e-12)
            k_hi = np.floor((self.upper[j] - v) / two_pi + 1e-12)
            k0 = np.round(-v / two_pi)  # turn count nearest zero
            k = np.where(k_lo <= k_hi, np.clip(k0, k_lo, k_hi), 0.0)
            q[..., j] = v + k * two_pi
        return q


def robot_for_cell(cell) -> RobotModel:
    """The robot of a cell's ``[robot] model`` (its registry entry) with the cell's
    probe tool (``cell``: a :class:`~ndi_studio.config.CellConfig`); NdiError for an
    unknown model or a tool mass the robot may not carry."""
    spec = robot_spec(cell.robot.model)
    if cell.tool.mass_kg <= 0:
        raise NdiError(f"[tool] mass_kg = {cell.tool.mass_kg} must be positive for an ABB tooldata",
                       "give the probe's mass in kg")
    if cell.tool.mass_kg > spec.payload_kg:
        raise NdiError(f"[tool] mass_kg = {cell.tool.mass_kg:g} is more than the {spec.title}'s "
                       f"payload of {spec.payload_kg:g} kg",
                       "check the probe's mass, or choose a robot that carries it in [robot] model")
    return RobotModel.from_spec(spec, ToolFrame.from_config(cell.tool))
