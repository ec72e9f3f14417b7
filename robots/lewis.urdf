<?xml version="1.0"?>
<!-- The Lewis 2-link planar arm (docs/EQUATIONS.md, "Lewis arm"; crates/arm-core model
     `lewis`): point masses m1 = 0.8 kg, m2 = 2.3 kg at the ends of links a1 = a2 = 1 m.
     The arm moves in a vertical plane: the plane frame is the base frame turned by
     rpy="pi/2 0 0", so its x is horizontal, its y points up (gravity (0, 0, -9.81) in the
     base acts along -y of the plane) and both joints turn about its z; q is measured from the
     horizontal. The lecture's g = 9.8 is the scenario's to set (the loader's default is 9.81).
     The tip frame sits at the end of link 2. -->
<robot name="lewis">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="tip"/>
  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
