<?xml version="1.0"?>
<!-- Unimation PUMA 560: standard Denavit-Hartenberg table and link masses, centres of
     mass and inertias of Armstrong, Khatib and Burdick (1986) as in Corke's Robotics
     Toolbox 1.5.0 (its Puma560 model); motor inertia and friction left out.
     DH row i: A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i), joint i turns about z_{i-1}:
       1: d=0.6718299999999999 a=0 alpha=1.5707963267948966
       2: d=0 a=0.4318 alpha=0
       3: d=0.15005 a=0.0203 alpha=-1.5707963267948966
       4: d=0.4318 a=0 alpha=1.5707963267948966
       5: d=0 a=0 alpha=-1.5707963267948966
       6: d=0 a=0 alpha=0
     As URDF, link i's frame is DH frame i-1 turned by q_i, so joint i+1's origin is
     xyz="a_i 0 d_i" rpy="alpha_i 0 0", and link i's inertial origin is frame i's
     centre of mass in it with rpy="alpha_i 0 0" (the inertia is given in frame i).
     The flange is DH frame 6. No velocity or effort limits are published with the
     table: URDF 1.2, where a missing limit means none.
     Two published inertias are no rigid body's: link 1 (massless, 0.35 about the joint
     axis only) and link 3 (0.066 + 0.0125 < 0.086) violate the triangle inequality.
     They are kept as published, so the file loads only with the triangle check relaxed
     (urdf_model::LoadOptions::allow_triangle_violation). -->
<robot name="puma560" version="1.2">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.67183" rpy="1.5707963267948966 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.068 0.006 0.2275" rpy="0 0 0"/>
      <mass value="17.4"/>
      <inertia ixx="0.13" ixy="0" ixz="0" iyy="0.524" iyz="0" izz="0.539"/>
    </inertial>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0 0.07 0.16415" rpy="-1.5707963267948966 0 0"/>
      <mass value="4.8"/>
      <inertia ixx="0.066" ixy="0" ixz="0" iyy="0.086" iyz="0" izz="0.0125"/>
    </inertial>
  </link>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.4508" rpy="1.5707963267948966 0 0"/>
      <mass value="0.82"/>
      <inertia ixx="0.0018" ixy="0" ixz="0" iyy="0.0013" iyz="0" izz="0.0018"/>
    </inertial>
  </link>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
      <mass value="0.34"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0003"/>
    </inertial>
  </link>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.032" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="0.00015" ixy="0" ixz="0" iyy="0.00015" iyz="0" izz="4e-05"/>
    </inertial>
  </link>
  <link name="flange"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.792526803190927" upper="2.792526803190927"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.6718299999999999" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7853981633974483" upper="3.9269908169872414"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4318 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.9269908169872414" upper="0.7853981633974483"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0203 0 0.15005" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9198621771937625" upper="2.9670597283903604"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.4318" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7453292519943295" upper="1.7453292519943295"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.642575810304916" upper="4.642575810304916"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="link6"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
