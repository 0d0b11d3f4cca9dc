<?xml version="1.0"?>
<!--
  ABB IRB 1200-5/0.9, kinematic model for NDI Studio. Joint origins, axes, position
  limits and maximum speeds are those of ROS-Industrial's abb_irb1200_support
  (urdf/irb1200_5_90_macro.xacro, macro abb_irb1200_5_90, prefix ""), expanded by hand;
  the inertial, visual and collision elements (meshes) are left out: NDI Studio adds
  the tool load from the cell file and uses its own link shapes for collision.
    joint 1 axis at the base, its frame 399.1 mm up; joint 2 on it (no shoulder offset),
    joint 3 448 mm above joint 2, joint 4 42 mm above joint 3 running forward (x),
    wrist centre (joint 5) 451 mm forward of joint 4's origin, flange 82 mm beyond it.
  Axes z, y, y, x, y, x; zero angles are the ABB calibration position (upper arm
  vertical, forearm horizontal pointing +x); signs follow ABB's axis directions.
  tool0 = flange turned 90 deg about y (z out of the flange), so at zero angles tool0
  sits at x = 451 + 82 = 533 mm, z = 399.1 + 448 + 42 = 889.1 mm.
  Limits (deg): +-170, -100/+130, -200/+70, +-270, +-130, +-360; maximum speeds
  (rad/s) as in the xacro. Lengths in metres, angles in radians.
-->
<robot name="abb_irb1200_5_90">
  <link name="base_link"/>
  <link name="link_1"/>
  <link name="link_2"/>
  <link name="link_3"/>
  <link name="link_4"/>
  <link name="link_5"/>
  <link name="link_6"/>
  <link name="base"/>
  <link name="flange"/>
  <link name="tool0"/>

  <joint name="joint_1" type="revolute">
    <origin xyz="0 0 0.3991" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <limit effort="1000" lower="-2.967" upper="2.967" velocity="5.027"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <limit effort="1000" lower="-1.745" upper="2.269" velocity="4.189"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <origin xyz="0 0 0.448" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <limit effort="1000" lower="-3.491" upper="1.222" velocity="5.236"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <origin xyz="0 0 0.042" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <limit effort="1000" lower="-4.712" upper="4.712" velocity="6.981"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <origin xyz="0.451 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <limit effort="1000" lower="-2.269" upper="2.269" velocity="7.069"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <origin xyz="0.082 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <limit effort="1000" lower="-6.283" upper="6.283" velocity="10.472"/>
  </joint>
  <joint name="base_link-base" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="base"/>
  </joint>
  <joint name="joint_6-flange" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_6"/>
    <child link="flange"/>
  </joint>
  <joint name="link_6-tool0" type="fixed">
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
    <parent link="flange"/>
    <child link="tool0"/>
  </joint>
</robot>
