"""The robots a cell may have: one registry entry per ``[robot] model``.

An entry (:class:`~ndi_studio.robots.spec.RobotSpec`) holds what every step needs to
know of the arm — its URDF (kinematics, joint limits, maximum speeds), the frame the
tool is mounted on, the wrist joint, the payload, the published reach, the link shapes
for collision and drawing, and the confdata rule — so that a second robot is one new
entry in :mod:`~ndi_studio.robots.abb`, not a change in the post-processor.

The arm itself lives here too: its Pinocchio model with the probe tool
(``robot_model``), the closed-form IK of the ABB six-axis structure (``analytic``),
whole passes in one configuration (``ik``), the per-sample checks — limits,
singularities, reach, axis speed, FK (``checks``) — ABB confdata (``confdata``) and the
arm and tool as capsules (``link_shapes``). Units mm and radians at every surface.
"""

from .registry import model_names, robot_spec
from .spec import LinkShape, RobotSpec

__all__ = ["LinkShape", "RobotSpec", "model_names", "robot_spec"]
