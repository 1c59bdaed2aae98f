<?xml version="1.0"?>
<!--
  A small 3-DOF spatial mini that can place its tip in 3-D: a yaw joint about
  its base z axis, then two pitch joints about y (an elbow arm). Links are
  uniform slender rods: a 0.06 m riser (0.4 kg) along z, then 0.15 m (0.6 kg)
  and 0.12 m (0.3 kg) along x. Total 1.3 kg, within a UR5's or a Panda's
  payload. Singular when the forearm is folded straight (mini_pitch_2 = 0)
  or the tip is on the yaw axis; start from a bent posture.
-->
<robot name="mini_spatial_3dof">
  <material name="mini_blue"><color rgba="0.20 0.45 0.80 1.0"/></material>
  <material name="mini_orange"><color rgba="0.90 0.55 0.15 1.0"/></material>
  <material name="mini_dark"><color rgba="0.25 0.25 0.28 1.0"/></material>

  <link name="mini_base">
    <visual>
      <origin xyz="0 0 0.005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.01"/></geometry>
      <material name="mini_dark"/>
    </visual>
  </link>

  <joint name="mini_yaw" type="revolute">
    <parent link="mini_base"/>
    <child link="mini_riser"/>
    <origin xyz="0 0 0.01" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="50" velocity="20"/>
  </joint>

  <link name="mini_riser">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.00012" ixy="0" ixz="0" iyy="0.00012" iyz="0" izz="0.00002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.06"/></geometry>
      <material name="mini_dark"/>
    </visual>
  </link>

  <joint name="mini_pitch_1" type="revolute">
    <parent link="mini_riser"/>
    <child link="mini_upper"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="50" velocity="20"/>
  </joint>

  <link name="mini_upper">
    <inertial>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.00003" ixy="0" ixz="0" iyy="0.001125" iyz="0" izz="0.001125"/>
    </inertial>
    <visual>
      <origin xyz="0.075 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.015" length="0.15"/></geometry>
      <material name="mini_blue"/>
    </visual>
  </link>

  <joint name="mini_pitch_2" type="revolute">
    <parent link="mini_upper"/>
    <child link="mini_fore"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="50" velocity="20"/>
  </joint>

  <link name="mini_fore">
    <inertial>
      <origin xyz="0.06 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.000015" ixy="0" ixz="0" iyy="0.00036" iyz="0" izz="0.00036"/>
    </inertial>
    <visual>
      <origin xyz="0.06 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.012" length="0.12"/></geometry>
      <material name="mini_orange"/>
    </visual>
  </link>

  <joint name="mini_tip_joint" type="fixed">
    <parent link="mini_fore"/>
    <child link="mini_tip"/>
    <origin xyz="0.12 0 0" rpy="0 0 0"/>
  </joint>

  <link name="mini_tip">
    <visual>
      <geometry><sphere radius="0.01"/></geometry>
      <material name="mini_orange"/>
    </visual>
  </link>
</robot>
