<?xml version="1.0"?>
<!-- 7-DOF redundant arm with Franka Panda kinematics, limits and approximate
     masses/inertias (rotated inertial frames), primitive geometry, a two-finger
     gripper (prismatic, off the camera path) and an eye-in-hand camera. -->
<robot name="arm7">
  <material name="grey"><color rgba="0.6 0.6 0.62 1"/></material>
  <material name="blue"><color rgba="0.25 0.45 0.75 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.17 1"/></material>
  <material name="white"><color rgba="0.92 0.92 0.92 1"/></material>
  <link name="panda_link0">
    <inertial>
      <origin xyz="-0.025 0 0.06" rpy="0 0 0"/>
      <mass value="2.9"/>
      <inertia ixx="0.00966667" iyy="0.0131467" izz="0.0158533" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.07" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.09" length="0.14"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.07" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.09" length="0.14"/></geometry>
    </collision>
  </link>
  <link name="panda_link1">
    <inertial>
      <origin xyz="0.0039 0.0021 -0.175" rpy="0.02 -0.01 0"/>
      <mass value="4.97"/>
      <inertia ixx="0.0385589" iyy="0.0385589" izz="0.0121765" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.065" length="0.25"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.065" length="0.25"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="white"/>
    </visual>
  </link>
  <link name="panda_link2">
    <inertial>
      <origin xyz="-0.0031 -0.0287 0.0033" rpy="1.5707963267948966 0 0.05"/>
      <mass value="0.646"/>
      <inertia ixx="0.0013566" iyy="0.0013566" izz="0.0011628" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.06 0" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 -0.06 0" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
  </link>
  <link name="panda_link3">
    <inertial>
      <origin xyz="0.0276 0.0393 -0.0661" rpy="0 0.1 0"/>
      <mass value="3.228"/>
      <inertia ixx="0.0136652" iyy="0.0136652" izz="0.0058104" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.1" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.1" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </collision>
  </link>
  <link name="panda_link4">
    <inertial>
      <origin xyz="-0.053 0.1044 0.0275" rpy="1.5707963267948966 0 0"/>
      <mass value="3.587"/>
      <inertia ixx="0.015185" iyy="0.015185" izz="0.0064566" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0.05 0" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.06" length="0.15"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0.05 0" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.06" length="0.15"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.065"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <link name="panda_link5">
    <inertial>
      <origin xyz="-0.011 0.0426 -0.111" rpy="0.1 0 0"/>
      <mass value="1.225"/>
      <inertia ixx="0.00730661" iyy="0.00730661" izz="0.00185281" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0.03 -0.13" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.055" length="0.25"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0.03 -0.13" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.055" length="0.25"/></geometry>
    </collision>
  </link>
  <link name="panda_link6">
    <inertial>
      <origin xyz="0.06 -0.0147 0.0102" rpy="0 1.5707963267948966 0"/>
      <mass value="1.666"/>
      <inertia ixx="0.00304045" iyy="0.00304045" izz="0.0020825" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.04 0 0" rpy="0.000000 1.570796 0.000000"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0.04 0 0" rpy="0.000000 1.570796 0.000000"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
    </collision>
  </link>
  <link name="panda_link7">
    <inertial>
      <origin xyz="0.0102 -0.0044 0.0662" rpy="0 0 0"/>
      <mass value="0.735"/>
      <inertia ixx="0.00107188" iyy="0.00107188" izz="0.00091875" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.06" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.05" length="0.06"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.06" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.05" length="0.06"/></geometry>
    </collision>
  </link>
  <link name="panda_link8">
  </link>
  <link name="panda_hand">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.73"/>
      <inertia ixx="0.00273142" iyy="0.000450167" izz="0.00258542" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.03" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.05 0.2 0.06"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.03" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.05 0.2 0.06"/></geometry>
    </collision>
  </link>
  <link name="panda_leftfinger">
    <inertial>
      <origin xyz="0 0.01 0.02" rpy="0 0 0"/>
      <mass value="0.015"/>
      <inertia ixx="3.625e-06" iyy="3.625e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0.01 0.025" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.02 0.02 0.05"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0.01 0.025" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.02 0.02 0.05"/></geometry>
    </collision>
  </link>
  <link name="panda_rightfinger">
    <inertial>
      <origin xyz="0 -0.01 0.02" rpy="0 0 0"/>
      <mass value="0.015"/>
      <inertia ixx="3.625e-06" iyy="3.625e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.01 0.025" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.02 0.02 0.05"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 -0.01 0.025" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.02 0.02 0.05"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.897300" upper="2.897300" velocity="2.175" effort="87"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.570796327 0.000000000 0.000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.762800" upper="1.762800" velocity="2.175" effort="87"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.570796327 0.000000000 0.000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.897300" upper="2.897300" velocity="2.175" effort="87"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.570796327 0.000000000 0.000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.071800" upper="-0.069800" velocity="2.175" effort="87"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.570796327 0.000000000 0.000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.897300" upper="2.897300" velocity="2.61" effort="12"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.570796327 0.000000000 0.000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.017500" upper="3.752500" velocity="2.61" effort="12"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.570796327 0.000000000 0.000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.897300" upper="2.897300" velocity="2.61" effort="12"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0.000000000 0.000000000 0.000000000"/>
  </joint>
  <joint name="panda_hand_joint" type="fixed">
    <parent link="panda_link8"/>
    <child link="panda_hand"/>
    <origin xyz="0 0 0" rpy="0.000000000 0.000000000 -0.785398163"/>
  </joint>
  <joint name="panda_finger_joint1" type="prismatic">
    <parent link="panda_hand"/>
    <child link="panda_leftfinger"/>
    <origin xyz="0 0 0.0584" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.000000" upper="0.040000" velocity="0.2" effort="20"/>
  </joint>
  <joint name="panda_finger_joint2" type="prismatic">
    <parent link="panda_hand"/>
    <child link="panda_rightfinger"/>
    <origin xyz="0 0 0.0584" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.000000" upper="0.040000" velocity="0.2" effort="20"/>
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
    <parent link="panda_hand"/>
    <child link="camera_link"/>
    <origin xyz="0.05 0 0.03" rpy="0 -1.570796327 0"/>
  </joint>
  <joint name="camera_optical_joint" type="fixed">
    <parent link="camera_link"/>
    <child link="camera_optical_frame"/>
    <origin xyz="0 0 0" rpy="-1.570796327 0.000000000 -1.570796327"/>
  </joint>
</robot>
