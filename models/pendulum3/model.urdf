<?xml version="1.0"?>
<!-- pendulum3: a planar triple pendulum of aluminium bars (40 x 10 mm section) hanging from a
     wall bracket, written for dynamocap. Pin joints about z; the links hang along -y at q = 0.
     Bars as boxes: I = m(b^2 + c^2)/12 about each axis. Gravity: -y (model.toml). The small
     x offsets of the lower joints make it "planar-ish": the third link is mounted 2 cm in front. -->
<robot name="pendulum3">
  <!-- wall bracket (world) -->
  <link name="bracket">
    <inertial>
      <origin xyz="0 0.02 -0.03" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.00226667" ixy="0" ixz="0" iyy="0.00226667" iyz="0" izz="0.00333333"/>
    </inertial>
  </link>
  <!-- bar 1: 1.2 kg, 0.50 m -->
  <link name="bar1">
    <inertial>
      <origin xyz="0 -0.25 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.02501" ixy="0" ixz="0" iyy="0.00017" iyz="0" izz="0.02516"/>
    </inertial>
  </link>
  <!-- bar 2: 1.0 kg, 0.40 m -->
  <link name="bar2">
    <inertial>
      <origin xyz="0 -0.2 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0133417" ixy="0" ixz="0" iyy="0.000141667" iyz="0" izz="0.0134667"/>
    </inertial>
  </link>
  <!-- bar 3: 0.8 kg, 0.30 m -->
  <link name="bar3">
    <inertial>
      <origin xyz="0 -0.15 0.005" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.00600667" ixy="0" ixz="0" iyy="0.000113333" iyz="0" izz="0.00610667"/>
    </inertial>
  </link>
  <joint name="pin1" type="revolute">
    <parent link="bracket"/>
    <child link="bar1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="50" velocity="20"/>
  </joint>
  <joint name="pin2" type="revolute">
    <parent link="bar1"/>
    <child link="bar2"/>
    <origin xyz="0 -0.5 0.012" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="50" velocity="20"/>
  </joint>
  <joint name="pin3" type="revolute">
    <parent link="bar2"/>
    <child link="bar3"/>
    <origin xyz="0.0 -0.4 0.012" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="50" velocity="20"/>
  </joint>
</robot>
