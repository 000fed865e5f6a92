<?xml version="1.0"?>
<!-- The planar two-link direct-drive arm of blfcontrol.models.two_link as a URDF.
     Both joints turn about z and gravity is along -z, so G(q) = 0 as in the closed-form model.
     Chosen: l1 = 0.6 m, m1 = 5.0 kg, lc1 = 0.3 m, m2 = 1.5 kg; then
     lc2 = p3 / (m2 l1), I2 = p2 - m2 lc2^2, I1 = p1 - p2 - m2 l1^2 - m1 lc1^2 reproduce
     p1 = 3.473, p2 = 0.196, p3 = 0.242 kg m^2; joint damping = fd1 = 5.3, fd2 = 1.1 N m s. -->
<robot name="two_link">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="2.287" ixy="0" ixz="0" iyy="2.287" iyz="0" izz="2.287"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2688888888888889 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.08754814814814814" ixy="0" ixz="0" iyy="0.08754814814814814" iyz="0" izz="0.08754814814814814"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="10" velocity="10"/>
    <dynamics damping="5.3" friction="0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="10" velocity="10"/>
    <dynamics damping="1.1" friction="0"/>
  </joint>
</robot>
