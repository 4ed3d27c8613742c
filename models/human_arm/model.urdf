<?xml version="1.0"?>
<!-- Written by `dynamocap model human-arm` for height 1.75 m, mass 75 kg, male, right side:
     a seated person's trunk and right arm. Segments: de Leva 1996 (J Biomech 29:1223), Table 4 (male),
     scaled by height and mass. Limits: AAOS normal range of motion. Frames at q = 0: x anterior,
     y to the person's left, z up; the pelvis (root) origin at mid-hip. -->
<robot name="human_arm_right">
  <!-- the chair-fixed pelvis: de Leva's lower trunk (omphalion to mid-hip) -->
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0.05689706346927054" rpy="0 0 0"/>
      <mass value="8.3775"/>
      <inertia ixx="0.06796140156666773" ixy="0" ixz="0" iyy="0.05455257975290341" iyz="0" izz="0.06191391943003541"/>
    </inertial>
  </link>
  <!-- massless: between two rotations of one joint -->
  <link name="trunk_flexion_link"/>
  <!-- massless: between two rotations of one joint -->
  <link name="trunk_bending_link"/>
  <!-- de Leva's upper trunk (suprasternale to xiphoid); origin at the omphalion -->
  <link name="thorax">
    <inertial>
      <origin xyz="0 0 0.3367388699023549" rpy="0 0 0"/>
      <mass value="11.97"/>
      <inertia ixx="0.1806615751312906" ixy="0" ixz="0" iyy="0.07263592198230605" iyz="0" izz="0.1530419804110203"/>
    </inertial>
  </link>
  <!-- de Leva's middle trunk (xiphoid to omphalion), rigid with the thorax -->
  <link name="abdomen">
    <inertial>
      <origin xyz="0 0 0.11909438541068348" rpy="0 0 0"/>
      <mass value="12.247499999999999"/>
      <inertia ixx="0.13351025602833044" ixy="0" ixz="0" iyy="0.08429816095857404" iyz="0" izz="0.12586710936601056"/>
    </inertial>
  </link>
  <!-- de Leva's head and neck (vertex to mid-gonion), rigid with the thorax -->
  <link name="head">
    <inertial>
      <origin xyz="0 0 0.15223082136703042" rpy="0 0 0"/>
      <mass value="5.205"/>
      <inertia ixx="0.028483357927161796" ixy="0" ixz="0" iyy="0.0307290925972225" iyz="0" izz="0.021158420027331565"/>
    </inertial>
  </link>
  <!-- massless: between two rotations of one joint -->
  <link name="shoulder_flexion_link"/>
  <!-- massless: between two rotations of one joint -->
  <link name="shoulder_abduction_link"/>
  <!-- de Leva's upper arm (shoulder to elbow joint centre) -->
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 -0.1634377771395749" rpy="0 0 0"/>
      <mass value="2.0324999999999998"/>
      <inertia ixx="0.01323648047598051" ixy="0" ixz="0" iyy="0.01179199709107326" iyz="0" izz="0.004068150182854756"/>
    </inertial>
  </link>
  <!-- massless: between two rotations of one joint -->
  <link name="elbow_link"/>
  <!-- de Leva's forearm (elbow to wrist joint centre) -->
  <link name="forearm">
    <inertial>
      <origin xyz="0 0 -0.12363067489948304" rpy="0 0 0"/>
      <mass value="1.2150000000000003"/>
      <inertia ixx="0.006233445767938356" ixy="0" ixz="0" iyy="0.006761679812295795" iyz="0" izz="0.0012995924455448267"/>
    </inertial>
  </link>
  <!-- massless: between two rotations of one joint -->
  <link name="wrist_link"/>
  <!-- de Leva's hand (wrist joint centre to third metacarpale) -->
  <link name="hand">
    <inertial>
      <origin xyz="0 0 -0.06845002871912693" rpy="0 0 0"/>
      <mass value="0.45749999999999996"/>
      <inertia ixx="0.0009038969384456052" ixy="0" ixz="0" iyy="0.0013545762995334995" iyz="0" izz="0.0005522973131295547"/>
    </inertial>
  </link>
  <joint name="trunk_flexion" type="revolute">
    <parent link="pelvis"/>
    <child link="trunk_flexion_link"/>
    <origin xyz="0 0 0.14645318782309016" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.4363323129985824" upper="1.3962634015954636" effort="150" velocity="5"/>
  </joint>
  <joint name="trunk_lateral_bending" type="revolute">
    <parent link="trunk_flexion_link"/>
    <child link="trunk_bending_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6108652381980153" upper="0.6108652381980153" effort="150" velocity="5"/>
  </joint>
  <joint name="trunk_rotation" type="revolute">
    <parent link="trunk_bending_link"/>
    <child link="thorax"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7853981633974483" upper="0.7853981633974483" effort="100" velocity="5"/>
  </joint>
  <joint name="abdomen_joint" type="fixed">
    <parent link="thorax"/>
    <child link="abdomen"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="neck_joint" type="fixed">
    <parent link="thorax"/>
    <child link="head"/>
    <origin xyz="0 0 0.38819643882825955" rpy="0 0 0"/>
  </joint>
  <joint name="shoulder_flexion" type="revolute">
    <parent link="thorax"/>
    <child link="shoulder_flexion_link"/>
    <origin xyz="0 -0.17500000000000002 0.38819643882825955" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.0471975511965976" upper="3.141592653589793" effort="80" velocity="15"/>
  </joint>
  <joint name="shoulder_abduction" type="revolute">
    <parent link="shoulder_flexion_link"/>
    <child link="shoulder_abduction_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.8726646259971648" upper="3.141592653589793" effort="80" velocity="15"/>
  </joint>
  <joint name="shoulder_rotation" type="revolute">
    <parent link="shoulder_abduction_link"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.2217304763960306" effort="40" velocity="15"/>
  </joint>
  <joint name="elbow_flexion" type="revolute">
    <parent link="upper_arm"/>
    <child link="elbow_link"/>
    <origin xyz="0 0 -0.28315623205054563" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.6179938779914944" effort="70" velocity="15"/>
  </joint>
  <joint name="forearm_pronation" type="revolute">
    <parent link="elbow_link"/>
    <child link="forearm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.3962634015954636" upper="1.3962634015954636" effort="10" velocity="15"/>
  </joint>
  <joint name="wrist_flexion" type="revolute">
    <parent link="forearm"/>
    <child link="wrist_link"/>
    <origin xyz="0 0 -0.2702900631820792" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2217304763960306" upper="1.3962634015954636" effort="15" velocity="15"/>
  </joint>
  <joint name="wrist_deviation" type="revolute">
    <parent link="wrist_link"/>
    <child link="hand"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.3490658503988659" upper="0.5235987755982988" effort="15" velocity="15"/>
  </joint>
</robot>
