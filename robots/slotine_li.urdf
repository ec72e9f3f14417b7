<?xml version="1.0"?>
<!-- The Slotine-Li 2-link arm (Slotine and Li, Applied Nonlinear Control, example 9.1;
     docs/EQUATIONS.md, "Slotine-Li arm"; crates/arm-core model `slotine_li`), horizontal
     (joint axes vertical, so gravity exerts no torque): link 1 of m1 = 1 kg, l1 = 1 m,
     I1 = 0.12 kg m^2 about its centre of mass at lc1 = 0.5 m; the end effector (link 2) of
     me = 2 kg, Ie = 0.25 kg m^2 about its centre of mass at lce = 0.6 m from joint 2, at the
     angle delta_e = 30 deg. With q2 counter-clockwise, the textbook's H12 = a2 + a3 cos q2 +
     a4 sin q2 (a4 = me l1 lce sin delta_e > 0) puts that centre of mass at
     lce (cos delta_e, -sin delta_e). The moments about the two horizontal axes never enter
     (flat discs: half the vertical one). -->
<robot name="slotine_li">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.06" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.12"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.5196152422706632 -0.3 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.125" ixy="0" ixz="0" iyy="0.125" iyz="0" izz="0.25"/>
    </inertial>
  </link>
  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
</robot>
