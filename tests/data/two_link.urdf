<?xml version="1.0"?>
<!-- Test input: a two-link planar arm, both joints about y. L1 = 0.8 m; centres of
     mass at 0.35 m and 0.3 m along each link; the inertial origin of link 2 is given
     with a rotation (rpy) to exercise the inertia rotation. -->
<robot name="two_link">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.35 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.22" iyz="0" izz="0.21"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <!-- rotated 90 deg about y: local ixx becomes the z moment, izz the x moment -->
      <origin xyz="0.3 0 0" rpy="0 1.5707963267948966 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.12" ixy="0" ixz="0" iyy="0.13" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="tip"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="100" velocity="10"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="100" velocity="10"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/><child link="tip"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
  </joint>
</robot>
