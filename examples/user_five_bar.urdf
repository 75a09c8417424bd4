<?xml version="1.0"?>
<!--
  A five-bar pen plotter written by hand, for rrr-pin's kind = "urdf" (docs/urdf.md).

  Two motors on a frame, 0.4 m apart, drive a left and a right arm (upper arm 0.8 m,
  forearm 0.9 m from elbow to wrist); each forearm carries a 2.2 kg weight on a carriage
  sliding along it (the internal joints); the two wrists hold a pen carried by a passive
  x-y gantry (two slides), where the loops close. All motion is in the frame's xy plane.
  Masses [kg], centres of mass and inertias about them [kg m^2] are this plotter's own.
-->
<robot name="pen_plotter">
  <material name="steel"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="arm"><color rgba="0.2 0.45 0.8 1"/></material>
  <material name="forearm"><color rgba="0.6 0.62 0.66 1"/></material>
  <material name="weight"><color rgba="0.9 0.35 0.1 1"/></material>
  <material name="pen"><color rgba="0.15 0.65 0.35 1"/></material>

  <link name="frame">
    <visual>
      <origin xyz="0.2 0 -0.04"/>
      <geometry><box size="0.5 0.04 0.02"/></geometry>
      <material name="steel"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.02"/>
      <geometry><cylinder radius="0.03" length="0.03"/></geometry>
      <material name="steel"/>
    </visual>
    <visual>
      <origin xyz="0.4 0 -0.02"/>
      <geometry><cylinder radius="0.03" length="0.03"/></geometry>
      <material name="steel"/>
    </visual>
  </link>

  <!-- left arm: motor at the frame's origin -->
  <link name="left_upper_arm">
    <inertial>
      <origin xyz="0.4 0 0"/>
      <mass value="1.4"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.09" iyz="0" izz="0.09"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0"/>
      <geometry><box size="0.8 0.02 0.02"/></geometry>
      <material name="arm"/>
    </visual>
  </link>
  <link name="left_forearm">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0.35"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02"/>
      <geometry><box size="1.8 0.012 0.012"/></geometry>
      <material name="forearm"/>
    </visual>
  </link>
  <link name="left_weight">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="2.2"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="weight"/>
    </visual>
  </link>
  <link name="left_wrist"/>

  <joint name="left_motor" type="revolute">
    <parent link="frame"/><child link="left_upper_arm"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit effort="50" velocity="10" lower="-6.3" upper="6.3"/>
  </joint>
  <joint name="left_elbow" type="revolute">
    <parent link="left_upper_arm"/><child link="left_forearm"/>
    <origin xyz="0.8 0 0"/><axis xyz="0 0 1"/>
    <limit effort="0" velocity="10" lower="-6.3" upper="6.3"/>
  </joint>
  <joint name="left_carriage" type="prismatic">
    <parent link="left_forearm"/><child link="left_weight"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit effort="200" velocity="2" lower="-0.9" upper="0.9"/>
  </joint>
  <joint name="left_wrist_joint" type="fixed">
    <parent link="left_forearm"/><child link="left_wrist"/>
    <origin xyz="0.9 0 0"/>
  </joint>

  <!-- right arm: motor 0.4 m along the frame -->
  <link name="right_upper_arm">
    <inertial>
      <origin xyz="0.4 0 0"/>
      <mass value="1.4"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.09" iyz="0" izz="0.09"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0"/>
      <geometry><box size="0.8 0.02 0.02"/></geometry>
      <material name="arm"/>
    </visual>
  </link>
  <link name="right_forearm">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0.35"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02"/>
      <geometry><box size="1.8 0.012 0.012"/></geometry>
      <material name="forearm"/>
    </visual>
  </link>
  <link name="right_weight">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="2.2"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="weight"/>
    </visual>
  </link>
  <link name="right_wrist"/>

  <joint name="right_motor" type="revolute">
    <parent link="frame"/><child link="right_upper_arm"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit effort="50" velocity="10" lower="-6.3" upper="6.3"/>
  </joint>
  <joint name="right_elbow" type="revolute">
    <parent link="right_upper_arm"/><child link="right_forearm"/>
    <origin xyz="0.8 0 0"/><axis xyz="0 0 1"/>
    <limit effort="0" velocity="10" lower="-6.3" upper="6.3"/>
  </joint>
  <joint name="right_carriage" type="prismatic">
    <parent link="right_forearm"/><child link="right_weight"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit effort="200" velocity="2" lower="-0.9" upper="0.9"/>
  </joint>
  <joint name="right_wrist_joint" type="fixed">
    <parent link="right_forearm"/><child link="right_wrist"/>
    <origin xyz="0.9 0 0"/>
  </joint>

  <!-- the pen on a passive x-y gantry (a massless carriage, then the pen's own mass) -->
  <link name="gantry_carriage"/>
  <link name="pen">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05"/>
      <geometry><cylinder radius="0.025" length="0.06"/></geometry>
      <material name="pen"/>
    </visual>
  </link>
  <joint name="gantry_x" type="prismatic">
    <parent link="frame"/><child link="gantry_carriage"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit effort="0" velocity="10" lower="-3" upper="3"/>
  </joint>
  <joint name="gantry_y" type="prismatic">
    <parent link="gantry_carriage"/><child link="pen"/>
    <origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit effort="0" velocity="10" lower="-3" upper="3"/>
  </joint>

  <!-- both wrists hold the pen -->
  <loop_closure name="left_grip" type="point" frame1="left_wrist" frame2="pen"/>
  <loop_closure name="right_grip" type="point" frame1="right_wrist" frame2="pen"/>
</robot>
