<?xml version="1.0"?>
<!--
  The paper's 1-DOF macro on its own: a uniform slender rod along local x,
  l1 = 1.0 m, m1 = 20 kg, revolute about z (Izz = Iyy = m l^2/12).
-->
<robot name="macro_planar_1dof">
  <material name="macro_grey"><color rgba="0.55 0.57 0.60 1.0"/></material>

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
</robot>
