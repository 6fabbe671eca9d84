<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <joint name="shoulder" type="continuous">
    <parent link="base"/>
    <child link="upper_arm"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.3 0 0"/>
      <mass value="3.0"/>
