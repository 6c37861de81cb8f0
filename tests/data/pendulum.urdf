<?xml version="1.0"?>
<!-- Test input: a single pendulum. Link 'arm' swings about y; its centre of mass is
     0.6 m along x from the pivot; inertia about the centre of mass 0.35 kg m^2 about y. -->
<robot name="pendulum">
  <link name="base"/>
  <link name="arm">
    <inertial>
      <origin xyz="0.6 0 0" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0.34"/>
    </inertial>
  </link>
  <joint name="pivot" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <origin xyz="0 0 1.0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="100" velocity="10"/>
  </joint>
</robot>
