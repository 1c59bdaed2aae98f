<?xml version="1.0"?>
<!--
  Planar macro-mini manipulator of the paper "Decoupling of Macro-Mini
  Manipulator using Adaptive Neural Networks": a 1-DOF macro carrying a 2-DOF
  mini, all joints revolute about z. Links are uniform slender rods along
  their local x axis, centre of mass at mid-length:
    Izz = Iyy = m l^2 / 12,  Ixx = m r^2 / 2 with r = 0.01 m (does not enter
    planar motion; kept positive so the inertia is physically valid).
  macro: l1 = 1.0 m, m1 = 20 kg; mini: l2 = 0.3 m, m2 = 2.0 kg;
  l3 = 0.2 m, m3 = 1.0 kg. Gravity acts along -z and does no work in the plane.
-->
<robot name="planar_macro_mini">
  <material name="macro_grey"><color rgba="0.55 0.57 0.60 1.0"/></material>
  <material name="mini_blue"><color rgba="0.20 0.45 0.80 1.0"/></material>
  <material name="mini_orange"><color rgba="0.90 0.55 0.15 1.0"/></material>

  <link name="base_link">
    <visual>
      <geometry><cylinder radius="0.06" length="0.05"/></geometry>
      <material name="macro_grey"/>
    </visual>
  </link>

  <joint name="macro_joint" type="revolute">
    <parent link="base_link"/>
    <child link="macro_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="2000" velocity="10"/>
  </joint>

  <link name="macro_link">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="20.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="1.6666666666666667" iyz="0" izz="1.6666666666666667"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="macro_grey"/>
    </visual>
  </link>

  <joint name="mini_joint_1" type="revolute">
    <parent link="macro_link"/>
    <child link="mini_link_1"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="200" velocity="20"/>
  </joint>

  <link name="mini_link_1">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.015"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.3"/></geometry>
      <material name="mini_blue"/>
    </visual>
  </link>

  <joint name="mini_joint_2" type="revolute">
    <parent link="mini_link_1"/>
    <child link="mini_link_2"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="200" velocity="20"/>
  </joint>

  <link name="mini_link_2">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00005" ixy="0" ixz="0" iyy="0.0033333333333333335" iyz="0" izz="0.0033333333333333335"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.015" length="0.2"/></geometry>
      <material name="mini_orange"/>
    </visual>
  </link>

  <joint name="end_effector_joint" type="fixed">
    <parent link="mini_link_2"/>
    <child link="end_effector"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>

  <link name="end_effector"/>
</robot>
