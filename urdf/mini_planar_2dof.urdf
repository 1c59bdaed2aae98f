<?xml version="1.0"?>
<!--
  The paper's 2-DOF planar mini on its own, to be attached to a macro with
  mmnn.assemble: two uniform slender rods along local x, revolute about z.
  l2 = 0.3 m, m2 = 2.0 kg; l3 = 0.2 m, m3 = 1.0 kg (Izz = Iyy = m l^2/12,
  Ixx = m r^2/2 with r = 0.01 m). Attached to urdf/macro_planar_1dof.urdf at
  macro_link with xyz = (1, 0, 0) it is urdf/planar_macro_mini.urdf.
-->
<robot name="mini_planar_2dof">
  <material name="mini_blue"><color rgba="0.20 0.45 0.80 1.0"/></material>
  <material name="mini_orange"><color rgba="0.90 0.55 0.15 1.0"/></material>

  <link name="mini_base"/>

  <joint name="mini_joint_1" type="revolute">
    <parent link="mini_base"/>
    <child link="mini_link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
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
