<?xml version="1.0"?>
<!-- Test arm for <mimic> joints on the camera chain: the 6-DOF arm of robots/arm6.urdf
     with a seventh revolute joint in the wrist, `wrist_twin_joint`, that mimics
     `elbow_joint` (multiplier -0.5, offset 0.1) and whose own limits [-1.0, 1.2] and
     velocity 1.0 are tighter than the elbow's mapped through the coupling (they bound the
     elbow to [-2.2, 2.2] and 2.0 rad/s). Off the chain, a prismatic finger mimics the
     twin joint (a chain of mimics that resolves to the elbow). Camera optical frame
     (z forward, x right, y down) on the flange. -->
<robot name="mimic_arm">
  <material name="grey"><color rgba="0.6 0.6 0.62 1"/></material>
  <material name="blue"><color rgba="0.25 0.45 0.75 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.17 1"/></material>
  <material name="white"><color rgba="0.92 0.92 0.92 1"/></material>
  <link name="world">
  </link>
  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0.000000000 0.000000000 0.000000000"/>
  </joint>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.00853333" iyy="0.00853333" izz="0.0128" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.08" length="0.08"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.04" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.08" length="0.08"/></geometry>
    </collision>
  </link>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.0102675" iyy="0.0102675" izz="0.00666" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.06" length="0.15"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.06" length="0.15"/></geometry>
    </collision>
  </link>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0 0 0.28" rpy="0 0 0"/>
      <mass value="8.393"/>
      <inertia ixx="0.132451" iyy="0.132451" izz="0.012237" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.2125" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.054" length="0.425"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.2125" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.054" length="0.425"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="blue"/>
    </visual>
  </link>
  <link name="forearm_link">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="2.275"/>
      <inertia ixx="0.0300793" iyy="0.0300793" izz="0.00182" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.196" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.04" length="0.39225"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.196" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.04" length="0.39225"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.055" length="0.11"/></geometry>
      <material name="blue"/>
    </visual>
  </link>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 0.093 0" rpy="1.5707963267948966 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.0019504" iyy="0.0019504" izz="0.0009752" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0.06 0" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.04" length="0.12"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0.06 0" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.04" length="0.12"/></geometry>
    </collision>
  </link>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0 0.09465" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.0019504" iyy="0.0019504" izz="0.0009752" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.06" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.04" length="0.12"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.06" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.04" length="0.12"/></geometry>
    </collision>
  </link>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0.0654 0" rpy="1.5707963267948966 0 0"/>
      <mass value="0.1879"/>
      <inertia ixx="8.46959e-05" iyy="8.46959e-05" izz="0.000132117" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0.065 0" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.0375" length="0.0345"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0.065 0" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.0375" length="0.0345"/></geometry>
    </collision>
  </link>
  <link name="ee_link">
  </link>
  <joint name="finger_joint" type="prismatic">
    <parent link="wrist_3_link"/>
    <child link="finger_link"/>
    <origin xyz="0 0.07 0.03" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="0.04" velocity="0.1" effort="20"/>
    <mimic joint="wrist_twin_joint" multiplier="0.01" offset="0.02"/>
  </joint>
  <link name="finger_link">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <geometry><box size="0.01 0.01 0.02"/></geometry>
      <material name="white"/>
    </visual>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" velocity="3.15" effort="150"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0.13585 0" rpy="0.000000000 1.570796327 0.000000000"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185" upper="6.283185" velocity="3.15" effort="150"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 -0.1197 0.425" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141593" upper="3.141593" velocity="3.15" effort="150"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0 0 0.39225" rpy="0.000000000 1.570796327 0.000000000"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185" upper="6.283185" velocity="3.2" effort="28"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="wrist_twin_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_twin_link"/>
    <origin xyz="0 0.093 0" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.0" upper="1.2" velocity="1.0" effort="28"/>
    <mimic joint="elbow_joint" multiplier="-0.5" offset="0.1"/>
  </joint>
  <link name="wrist_twin_link">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" iyy="0.0002" izz="0.0002" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <geometry><box size="0.05 0.05 0.02"/></geometry>
      <material name="white"/>
    </visual>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_twin_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0 0" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" velocity="3.2" effort="28"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185" upper="6.283185" velocity="3.2" effort="28"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="ee_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="ee_link"/>
    <origin xyz="0 0.0823 0" rpy="0.000000000 0.000000000 1.570796327"/>
  </joint>
  <link name="camera_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="9e-05" iyy="1.8e-05" izz="9e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.03 0.09 0.03"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.03 0.09 0.03"/></geometry>
    </collision>
  </link>
  <link name="camera_optical_frame">
  </link>
  <joint name="camera_mount" type="fixed">
    <parent link="ee_link"/>
    <child link="camera_link"/>
    <origin xyz="0.02 0 0" rpy="0.000000000 0.000000000 0.000000000"/>
  </joint>
  <joint name="camera_optical_joint" type="fixed">
    <parent link="camera_link"/>
    <child link="camera_optical_frame"/>
    <origin xyz="0 0 0" rpy="-1.570796327 0.000000000 -1.570796327"/>
  </joint>
</robot>
