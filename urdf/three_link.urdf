<?xml version="1.0"?>
<!--
  Planar three-link (3R) arm of the armfuzzy thesis reproduction (thesis Table 3.2).

  Conventions (SPEC section 1):
  * The arm moves in the world x-z plane (world z up). The fixed joint "arm_plane" rotates the
    joint frames by +90 deg about world x, so every joint frame has local x along the link,
    local y in the arm plane ("up" at q = 0) and local z = -world y: joint axes are local z.
  * Joint angles are relative (q2 from link 1, q3 from link 2), counter-clockwise positive when
    the arm is viewed from -y (x to the right, z up); q = 0 is the arm stretched along +x.
  * Gravity is Pinocchio's default (0, 0, -9.81): it pulls the arm "down" in its plane.
  * Each link: length 1 m, mass 10 kg, centre of mass 0.5 m from its joint, and
    I = 125 kg m^2 about the CoM normal to the arm plane. 125 is the value the thesis prints
    (a uniform 1 m, 10 kg rod would have 0.83); it is kept so the thesis can be reproduced.
    ixx (about the link's long axis) and iyy only matter out of plane; they are chosen
    physically consistent (triangle inequality) and play no role in planar motion.
  * Limits: effort="10000" (N m) on every joint is a placeholder, not an actuator rating.
    The thesis models no actuator and its reproduction runs unsaturated: its own runs exceed
    this value (SMC peaks near 15 kN m under Disturbance I, CTC far more in pick-and-place).
    armfuzzy tells this arm apart (RobotModel.is_thesis_arm) and does not saturate it by
    default. velocity="100" rad/s and the +-2 pi position range are placeholders too.
-->
<robot name="three_link">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="link1_blue"><color rgba="0.16 0.42 0.78 1"/></material>
  <material name="link2_orange"><color rgba="0.93 0.55 0.14 1"/></material>
  <material name="link3_green"><color rgba="0.20 0.63 0.33 1"/></material>
  <material name="joint_black"><color rgba="0.1 0.1 0.1 1"/></material>
  <material name="tool_red"><color rgba="0.85 0.15 0.15 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><box size="0.3 0.3 0.3"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="arm_plane" type="fixed">
    <parent link="base_link"/>
    <child link="shoulder"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
  </joint>
  <link name="shoulder"/>

  <joint name="joint1" type="revolute">
    <parent link="shoulder"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="10000" velocity="100"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="125" iyz="0" izz="125"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><box size="1.0 0.08 0.08"/></geometry>
      <material name="link1_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.12"/></geometry>
      <material name="joint_black"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="10000" velocity="100"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="125" iyz="0" izz="125"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><box size="1.0 0.07 0.07"/></geometry>
      <material name="link2_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.11"/></geometry>
      <material name="joint_black"/>
    </visual>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="10000" velocity="100"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="125" iyz="0" izz="125"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><box size="1.0 0.06 0.06"/></geometry>
      <material name="link3_green"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.10"/></geometry>
      <material name="joint_black"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="tool_red"/>
    </visual>
  </link>
</robot>
