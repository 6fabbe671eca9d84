<?xml version="1.0"?>
<!-- TESTBED (thesis ch. 4) as a URDF: the rigid kinematics and inertias of models/testbed.toml.
     models/testbed-urdf.toml takes this file and makes the forearm the flexible beam of
     testbed.toml (its [links.forearm] table replaces the forearm's inertial and the links fixed
     to it, which are here for other URDF tools: a rigid stand-in of the beam, the elbow rotor
     and the payload). All frames are parallel at zero joint angles; lengths m, masses kg,
     inertias kg·m² about the centre of mass. -->
<robot name="testbed">
  <link name="base"/>

  <joint name="shoulder" type="continuous">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="upper_arm"/>
    <axis xyz="0 0 1"/>
  </joint>

  <!-- Link 1: a uniform rod of 3 kg and 0.6 m along x (inertia m L²/12 across it). -->
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.09" iyz="0" izz="0.09"/>
    </inertial>
  </link>

  <!-- The elbow motor's stator at the end of link 1: a point mass. -->
  <joint name="elbow_stator_mount" type="fixed">
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
    <parent link="upper_arm"/>
    <child link="elbow_stator"/>
  </joint>
  <link name="elbow_stator">
    <inertial>
      <mass value="8.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>

  <joint name="elbow" type="continuous">
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <axis xyz="0 0 1"/>
  </joint>

  <!-- Link 2: the vertical aluminium beam (0.5 m, 0.4355 kg) as a rigid rod, for URDF tools;
       testbed-urdf.toml replaces it by the flexible beam. -->
  <link name="forearm">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="0.4355"/>
      <inertia ixx="0.009073" ixy="0" ixz="0" iyy="0.009073" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="payload_mount" type="fixed">
    <origin xyz="0 0 0.5222" rpy="0 0 0"/>
    <parent link="forearm"/>
    <child link="payload"/>
  </joint>
  <!-- The coaxial steel cylinder, thesis table 4.1: 4.4 kg, 127 mm × 44.4 mm. -->
  <link name="payload">
    <inertial>
      <mass value="4.4"/>
      <inertia ixx="0.0051592" ixy="0" ixz="0" iyy="0.0051592" iyz="0" izz="0.0088709"/>
    </inertial>
  </link>
</robot>
