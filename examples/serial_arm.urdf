<?xml version="1.0"?>
<!--
  A serial two-link arm with a sliding mass on its second link (no loop closures), for
  rrr-pin's kind = "urdf" (docs/urdf.md): shoulder and elbow motors drive the tip, a
  1.5 kg mass slides on the forearm (the internal joint, s in [-0.2, 0.25] m about a
  point 0.3 m from the elbow). Its visuals use each kind of URDF geometry: boxes, a
  cylinder, a sphere and a mesh (meshes/gripper.stl, named relative to this file).
-->
<robot name="serial_arm">
  <material name="grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="blue"><color rgba="0.2 0.45 0.8 1"/></material>
  <material name="orange"><color rgba="0.9 0.35 0.1 1"/></material>
  <material name="green"><color rgba="0.15 0.65 0.35 1"/></material>

  <link name="base">
    <visual>
      <origin xyz="0.1 -0.2 -0.03"/>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.3 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
    <visual>
      <origin xyz="0.35 0 0"/>
      <geometry><box size="0.7 0.03 0.03"/></geometry>
      <material name="blue"/>
    </visual>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/>
    </inertial>
    <visual>
      <origin xyz="0.275 0 0.02"/>
      <geometry><box size="0.55 0.02 0.02"/></geometry>
      <material name="blue"/>
    </visual>
  </link>
  <link name="slide_mass">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.004"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04"/>
      <geometry><sphere radius="0.035"/></geometry>
      <material name="orange"/>
    </visual>
  </link>
  <link name="gripper">
    <visual>
      <origin xyz="0 0 0.02"/>
      <geometry><mesh filename="meshes/gripper.stl"/></geometry>
      <material name="green"/>
    </visual>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper_arm"/>
    <origin xyz="0.1 -0.2 0"/><axis xyz="0 0 1"/>
    <limit effort="100" velocity="10" lower="-6.3" upper="6.3"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.7 0 0"/><axis xyz="0 0 1"/>
    <limit effort="100" velocity="10" lower="-6.3" upper="6.3"/>
  </joint>
  <joint name="mass_slide" type="prismatic">
    <parent link="forearm"/><child link="slide_mass"/>
    <origin xyz="0.3 0 0"/><axis xyz="1 0 0"/>
    <limit effort="100" velocity="10" lower="-0.2" upper="0.25"/>
  </joint>
  <joint name="gripper_joint" type="fixed">
    <parent link="forearm"/><child link="gripper"/>
    <origin xyz="0.55 0 0"/>
  </joint>
</robot>
