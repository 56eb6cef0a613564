<?xml version="1.0"?>
<!-- namo-bt robot: Jackal-like differential-drive base (radius 0.30 m) with a prismatic lift.
     base_link origin: centre of the footprint on the floor (z = 0), REP-103 (x forward, y left).
     The collision cylinder starts 2 cm above the floor; the base is moved by a fixed constraint
     of bounded force (sim/robot.py), the wheels are visual only. -->
<robot name="namo_robot">
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="yellow"><color rgba="0.95 0.75 0.1 1"/></material>
  <material name="grey"><color rgba="0.5 0.5 0.55 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.15"/>
      <mass value="20.0"/>
      <inertia ixx="0.55" iyy="0.55" izz="0.9" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.15"/>
      <geometry><cylinder radius="0.30" length="0.22"/></geometry>
      <material name="dark"/>
    </visual>
    <visual>
      <origin xyz="0.16 0.22 0.09" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.09" length="0.05"/></geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="0.16 -0.22 0.09" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.09" length="0.05"/></geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="-0.16 0.22 0.09" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.09" length="0.05"/></geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="-0.16 -0.22 0.09" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.09" length="0.05"/></geometry>
      <material name="grey"/>
    </visual>
    <!-- camera mast (camera at x = 0.31, z = camera.mount_height) -->
    <visual>
      <origin xyz="0.26 0 0.33"/>
      <geometry><box size="0.04 0.04 0.14"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.145"/>
      <geometry><cylinder radius="0.30" length="0.25"/></geometry>
    </collision>
  </link>
  <link name="lift_link">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><box size="0.03 0.40 0.05"/></geometry>
      <material name="yellow"/>
    </visual>
  </link>
  <joint name="lift_joint" type="prismatic">
    <parent link="base_link"/>
    <child link="lift_link"/>
    <origin xyz="0.32 0 0.06"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.25" effort="2000" velocity="0.5"/>
  </joint>
</robot>
