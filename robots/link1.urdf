<?xml version="1.0"?>
<!-- The 1-DOF link under gravity of source 001 (docs/EQUATIONS.md, "1-DOF link under
     gravity"; crates/arm-core model `link1`): I q'' + F q' + m g d sin q = tau with the course
     values I = 0.3 kg m^2, F = 0.1 N m s/rad, m g d = 2.943 N m. The model knows only m g d:
     here m = 1 kg and d = 0.3 m (with g = 9.81), so the inertia about the centre of mass is
     I - m d^2 = 0.21 about the joint axis. The link turns in a vertical plane (the base frame
     turned by rpy="pi/2 0 0": y up, joint about z) and hangs down at q = 0. -->
<robot name="link1">
  <link name="base_link"/>
  <link name="link">
    <inertial>
      <origin xyz="0 -0.3 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.105" ixy="0" ixz="0" iyy="0.105" iyz="0" izz="0.21"/>
    </inertial>
  </link>
  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
</robot>
