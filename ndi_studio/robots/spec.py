"""What the registry knows of one robot model (:class:`RobotSpec`).

Units: millimetres, kilograms, degrees in text. Frames: each link shape is fixed in the
local frame of the Pinocchio joint it moves with (0 = the robot base frame, 1..6 = axes
1..6), as in :mod:`ndi_studio.robots.link_shapes`.
"""

from __future__ import annotations

from dataclasses import dataclass

#: confdata rules the post-processor implements: ABB's [cf1, cf4, cf6, cfx] for a
#: six-axis serial arm with a spherical wrist (:mod:`ndi_studio.robots.confdata`)
CONFDATA_RULES = ("abb_serial_6",)


@dataclass(frozen=True)
class LinkShape:
    """One capsule of the arm: ``name``; ``joint``: the Pinocchio joint it moves with
    (0: the base, fixed; it then runs from the floor up to axis 2); ``radius_mm``;
    ``part``: its drawing class (``base``, ``arm`` or ``wrist``). A moving link runs
    from its joint's origin to the next joint's origin."""

    name: str
    joint: int
    radius_mm: float
    part: str = "arm"


@dataclass(frozen=True)
class RobotSpec:
    """One robot model of the registry.

    model: the ``[robot] model`` key; title: the maker's name of the variant;
    urdf: file name in ``ndi_studio/data`` (kinematics, limits, speeds); source: where
    the URDF's figures come from; tip_frame: the frame the tool is mounted on (ABB's
    tool0); wrist_joint: 0-based index of the joint whose zero is the wrist singularity;
    payload_kg: the largest tool mass the maker allows; reach_mm: the published reach
    (axis 2 → wrist centre at full stretch), checked against the URDF;
    joint_offsets_mm: each joint's origin in its parent joint's frame at zero angles
    (axes 1..6), checked against the URDF so the link shapes fit the model they move
    with; links: the arm's shapes in chain order; confdata: one of
    :data:`CONFDATA_RULES`.
    """

    model: str
    title: str
    urdf: str
    source: str
    tip_frame: str
    wrist_joint: int
    payload_kg: float
    reach_mm: float
    joint_offsets_mm: tuple[tuple[float, float, float], ...]
    links: tuple[LinkShape, ...]
    confdata: str = "abb_serial_6"

    def __post_init__(self) -> None:
        if self.confdata not in CONFDATA_RULES:
            raise ValueError(f"{self.model}: confdata rule {self.confdata!r} is not one of {CONFDATA_RULES}")
        if len(self.joint_offsets_mm) != 6:
            raise ValueError(f"{self.model}: joint_offsets_mm must give the 6 axes' origins")
        if not self.links or self.links[0].joint != 0:
            raise ValueError(f"{self.model}: the first link shape must be the base (joint 0)")
