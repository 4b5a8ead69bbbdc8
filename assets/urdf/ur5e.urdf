<?xml version="1.0"?>
<!--
  Universal Robots UR5e, flattened by hand for this project (no meshes, no xacro).

  Sources:
  - Kinematics: UR's DH parameters (universal-robots.com, "DH parameters for calculations
    of kinematics and dynamics"): d1 = 0.1625, a2 = -0.425, a3 = -0.3922, d4 = 0.1333,
    d5 = 0.0997, d6 = 0.0996 m, alpha = (pi/2, 0, 0, pi/2, -pi/2, 0), as written out per joint
    in ros-industrial/universal_robot ur_description/config/ur5e/default_kinematics.yaml.
  - Masses, centres of mass, inertia rotations and tensors: UniversalRobots/
    Universal_Robots_ROS2_Description config/ur5e/physical_parameters.yaml (masses 3.761,
    8.058, 2.846, 1.37, 1.3, 0.365 kg; centres of mass from UR's DH page, re-expressed in these
    link frames; tensors about the centre of mass in the rotated inertial frame). base_mass
    4.0 kg with a 0.06 m x 0.05 m cylinder's inertia, as there ("this mass might be incorrect");
    the base is fixed and does not enter the dynamics.
  - Limits: same repository, config/ur5e/joint_limits.yaml (from the UR5e user manual and UR's
    "max. joint torques" article): effort 150, 150, 150, 28, 28, 28 N m; velocity 180 deg/s
    = pi rad/s on every joint; position +-2 pi, elbow +-pi (ur_description's own choice).
    Acceleration limits are not published and are left out.

  Assumptions / differences from ur_description:
  - base_link here is UR's "Base" frame (DH frame 0). ur_description's REP-103 base_link is
    rotated by pi about z from it (its base_link_inertia link); that rotation is left out.
  - Link frames are ur_description's (joint i's axis is z of link i's frame at its origin);
    the calibration residues of default_kinematics.yaml (~2e-11 m) are rounded to zero, and
    wrist_3's rpy (pi/2, pi, pi) is written as the same rotation (-pi/2, 0, 0).
  - tool0 is the flange, DH frame 6 (no tool), joined by a fixed joint; no friction, damping,
    gear or motor inertia (URDF has none for this arm).
-->
<robot name="ur5e">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0044333333333333" ixy="0" ixz="0" iyy="0.0044333333333333" iyz="0" izz="0.0072"/>
    </inertial>
  </link>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0.0 -0.00193 -0.02561" rpy="1.570796326794897 0 0"/>
      <mass value="3.761"/>
      <inertia ixx="0.00700210" ixy="0.00000073" ixz="-0.00001053" iyy="0.00648091" iyz="0.00049994" izz="0.00657286"/>
    </inertial>
  </link>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.2125 0.0 0.11336" rpy="0 0 0"/>
      <mass value="8.058"/>
      <inertia ixx="0.01505885" ixy="-0.00005400" ixz="0.00000563" iyy="0.33388086" iyz="-0.00000181" izz="0.33247207"/>
    </inertial>
  </link>
  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.2422 0.0 0.0265" rpy="0 0 0"/>
      <mass value="2.846"/>
      <inertia ixx="0.00399632" ixy="-0.00001365" ixz="0.00137272" iyy="0.07879254" iyz="-0.00000660" izz="0.07848510"/>
    </inertial>
  </link>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0.0 -0.01634 -0.0018" rpy="1.570796326794897 0 0"/>
      <mass value="1.37"/>
      <inertia ixx="0.00165491" ixy="-0.00000282" ixz="-0.00000438" iyy="0.00135962" iyz="0.00010157" izz="0.00126279"/>
    </inertial>
  </link>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0.0 0.01634 -0.0018" rpy="-1.570796326794897 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.00135617" ixy="-0.00000274" ixz="0.00000444" iyy="0.00127827" iyz="-0.00005048" izz="0.00096614"/>
    </inertial>
  </link>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0.0 0.0 -0.001159" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.00018694" ixy="0.00000006" ixz="-0.00000017" iyy="0.00018908" iyz="-0.00000092" izz="0.00025756"/>
    </inertial>
  </link>
  <link name="tool0"/>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1625" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.570796326794897 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0.1333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.0997 0" rpy="1.570796326794897 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.0996 0" rpy="-1.570796326794897 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
