<?xml version="1.0"?>
<!--
  The planar 3-link arm of launch.toml's `arm3-joint` scenario, for cross-checking the 3D
  dynamics (common/src/model/arm3d.rs) against the planar chain (common/src/model/chain.rs).

  - Lengths 0.5, 0.4, 0.3 m; masses 2, 1.5, 1 kg; uniform rods: centre of mass at mid-length,
    inertia m L^2 / 12 about the joint axis (iyy) and about z (izz). A thin rod has no inertia
    about its own axis, which URDF loaders (and ours) reject as not positive definite: ixx is
    that of a solid rod of radius 0.02 m, m r^2 / 2; it does not enter the planar motion.
  - Torque limits 60, 40, 20 N m; no velocity limit (URDF 1.2: omitted means unlimited).
  - Frames: the arm moves in the vertical x-z plane of the base, joint axes along -y, so that
    q1 is measured from +x towards +z (up) and q2, q3 are relative, as in chain.rs; gravity is
    the default 9.81 m/s^2 along -z. The planar model's (x, y) is this file's (x, z).
  - The tool frame is at the end of link 3 (chain.rs's tool = last length).
-->
<robot name="planar3" version="1.2">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.041666666666666664" iyz="0" izz="0.041666666666666664"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.020000000000000004" iyz="0" izz="0.020000000000000004"/>
    </inertial>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0075" iyz="0" izz="0.0075"/>
    </inertial>
  </link>
  <link name="tool"/>
  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="60.0"/>
  </joint>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="40.0"/>
  </joint>
  <joint name="joint3" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="20.0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
  </joint>
</robot>
