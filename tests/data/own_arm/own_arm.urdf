<?xml version="1.0"?>
<!-- A small test arm using every loader feature: soft limits (<safety_controller>), a
     mimic gripper, robot-level and inline materials, a Collada mesh with its material, an
     OBJ mesh with .mtl materials, and a missing visual mesh (falls back to the collision
     box). Camera optical frame on the flange, looking along the flange's x axis. -->
<robot name="own_arm">
  <material name="blue"><color rgba="0 0 1 1"/></material>
  <link name="base">
    <inertial><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="meshes/base.obj"/></geometry></visual>
  </link>
  <joint name="yaw" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" velocity="1.5" effort="100"/>
    <safety_controller soft_lower_limit="-1.0" soft_upper_limit="1.0" k_position="10" k_velocity="1"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.005" iyy="0.005" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.03" length="0.2"/></geometry><material name="blue"/></visual>
  </link>
  <joint name="pitch" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="1.5" effort="100"/>
    <safety_controller soft_lower_limit="-0.8" soft_upper_limit="0.8" k_position="10" k_velocity="1"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.002" iyy="0.005" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.1 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.025" length="0.2"/></geometry>
      <material name="orange"><color rgba="1 0.5 0 1"/></material></visual>
  </link>
  <joint name="roll" type="revolute">
    <parent link="link2"/><child link="flange"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.0" upper="3.0" velocity="2.0" effort="50"/>
  </joint>
  <link name="flange">
    <inertial><mass value="0.3"/><inertia ixx="0.0005" iyy="0.0005" izz="0.0005" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="meshes/flange.dae"/></geometry></visual>
  </link>
  <joint name="finger_left_joint" type="prismatic">
    <parent link="flange"/><child link="finger_left"/>
    <origin xyz="0.03 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" velocity="0.1" effort="20"/>
  </joint>
  <link name="finger_left">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="meshes/missing_finger.stl"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0.01 0 0"/><geometry><box size="0.02 0.01 0.01"/></geometry></collision>
  </link>
  <joint name="finger_right_joint" type="prismatic">
    <parent link="flange"/><child link="finger_right"/>
    <origin xyz="0.03 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.04" upper="0" velocity="0.1" effort="20"/>
    <mimic joint="finger_left_joint" multiplier="-1" offset="0"/>
  </joint>
  <link name="finger_right">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.01 0 0"/><geometry><box size="0.02 0.01 0.01"/></geometry></visual>
  </link>
  <joint name="camera_joint" type="fixed">
    <parent link="flange"/><child link="camera_optical_frame"/>
    <origin xyz="0.02 0 0.03" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
  <link name="camera_optical_frame"/>
</robot>
