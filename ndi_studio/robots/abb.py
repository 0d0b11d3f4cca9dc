"""The ABB robots of the registry.

* ``irb120`` — IRB 120-3/0.58: the URDF ``data/irb120.urdf`` written from ABB's product
  specification (see the file's header).
* ``irb1200_5_90`` — IRB 1200-5/0.9: ``data/irb1200_5_90.urdf``, kinematics, joint
  limits and maximum speeds taken from ROS-Industrial's ``abb_irb1200_support``
  (``urdf/irb1200_5_90_macro.xacro``), kinematics only.

Link radii are estimates of the castings' half-widths, rounded up so the capsules
enclose the arm (not published figures): measure the robot before relying on a few
millimetres of clearance. Lengths mm, masses kg.
"""

from __future__ import annotations

from .spec import LinkShape, RobotSpec

IRB120 = RobotSpec(
    model="irb120",
    title="ABB IRB 120-3/0.58",
    urdf="irb120.urdf",
    source="ABB product specification IRB 120 (dimensions, axis ranges, speeds)",
    tip_frame="tool0",
    wrist_joint=4,
    payload_kg=3.0,
    reach_mm=580.0,
    joint_offsets_mm=((0.0, 0.0, 0.0), (0.0, 0.0, 290.0), (0.0, 0.0, 270.0), (0.0, 0.0, 70.0),
                      (302.0, 0.0, 0.0), (72.0, 0.0, 0.0)),
    # base: half its 180 × 180 mm footprint; upper arm ~120 mm across, forearm ~100, wrist ~80
    links=(LinkShape("base", 0, 90.0, "base"), LinkShape("upper_arm", 2, 60.0),
           LinkShape("elbow", 3, 50.0), LinkShape("forearm", 4, 50.0),
           LinkShape("wrist", 5, 40.0, "wrist")),
)

IRB1200_5_90 = RobotSpec(
    model="irb1200_5_90",
    title="ABB IRB 1200-5/0.9",
    urdf="irb1200_5_90.urdf",
    source="ROS-Industrial abb_irb1200_support, urdf/irb1200_5_90_macro.xacro",
    tip_frame="tool0",
    wrist_joint=4,
    payload_kg=5.0,
    reach_mm=901.0,
    joint_offsets_mm=((0.0, 0.0, 399.1), (0.0, 0.0, 0.0), (0.0, 0.0, 448.0), (0.0, 0.0, 42.0),
                      (451.0, 0.0, 0.0), (82.0, 0.0, 0.0)),
    # base: half its 210 × 210 mm footprint, rounded up; upper arm ~140 mm across,
    # elbow housing ~120, forearm ~110, wrist ~90
    links=(LinkShape("base", 0, 110.0, "base"), LinkShape("upper_arm", 2, 70.0),
           LinkShape("elbow", 3, 60.0), LinkShape("forearm", 4, 55.0),
           LinkShape("wrist", 5, 45.0, "wrist")),
)
