<?xml version="1.0"?>
<!-- arm6: a 6-DoF serial arm of industrial-cobot proportions (about 1 m reach, 12 kg), written for
     dynamocap. Links are aluminium tubes modelled as solid cylinders along their z axis
     (I = m(3r^2 + L^2)/12 transverse, m r^2 / 2 axial); the wrist carries a small fixed tool
     flange (merged into link6 by the loader). Joint order: base yaw, shoulder pitch, elbow pitch,
     wrist roll, wrist pitch, flange roll. Gravity: -z of the base (model.toml). -->
<robot name="arm6">
  <!-- base: 6 kg cylinder r 0.09 m, h 0.10 m, bolted to the world -->
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="6"/>
      <inertia ixx="0.01715" ixy="0" ixz="0" iyy="0.01715" iyz="0" izz="0.0243"/>
    </inertial>
  </link>
  <!-- turret: 4 kg, r 0.06 m, h 0.15 m -->
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.0111" ixy="0" ixz="0" iyy="0.0111" iyz="0" izz="0.0072"/>
    </inertial>
  </link>
  <!-- upper arm: 3 kg, r 0.05 m, 0.40 m -->
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.041875" ixy="0" ixz="0" iyy="0.041875" iyz="0" izz="0.00375"/>
    </inertial>
  </link>
  <!-- forearm: 2 kg, r 0.04 m, 0.35 m -->
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.175" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0212167" ixy="0" ixz="0" iyy="0.0212167" iyz="0" izz="0.0016"/>
    </inertial>
  </link>
  <!-- wrist 1: 1 kg, r 0.035 m, 0.10 m -->
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00113958" ixy="0" ixz="0" iyy="0.00113958" iyz="0" izz="0.0006125"/>
    </inertial>
  </link>
  <!-- wrist 2: 0.8 kg, r 0.03 m, 0.08 m -->
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.000606667" ixy="0" ixz="0" iyy="0.000606667" iyz="0" izz="0.00036"/>
    </inertial>
  </link>
  <!-- flange: 0.4 kg disc, r 0.04 m, 0.03 m -->
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.00019" ixy="0" ixz="0" iyy="0.00019" iyz="0" izz="0.00032"/>
    </inertial>
  </link>
  <!-- tool: 0.3 kg box 0.04 x 0.06 x 0.08 m, off-centre -->
  <link name="tool">
    <inertial>
      <origin xyz="0.01 0 0.04" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.00025" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.00013"/>
    </inertial>
  </link>
  <joint name="base_yaw" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="150" velocity="2.0"/>
  </joint>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0.07 0.15" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="150" velocity="2.0"/>
  </joint>
  <joint name="elbow_pitch" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 -0.06 0.40" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="80" velocity="2.5"/>
  </joint>
  <joint name="wrist_roll" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.35" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="30" velocity="3.0"/>
  </joint>
  <joint name="wrist_pitch" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="30" velocity="3.0"/>
  </joint>
  <joint name="flange_roll" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="15" velocity="3.0"/>
  </joint>
  <joint name="tool_mount" type="fixed">
    <parent link="link6"/>
    <child link="tool"/>
    <origin xyz="0 0 0.03" rpy="0 0 0.5235987755982988"/>
    <axis xyz="0 0 1"/>
  </joint>
</robot>
