<?xml version="1.0"?>
<!-- A three-joint arm of cylinders (the upper arm and forearm lie along their links' x axes,
     rotated; the mast stands on z) and a sphere, 0.45 m above a floor, for the body-shape tests. -->
<robot name="cylinder_arm">
  <link name="base_link"/>
  <link name="mast">
    <collision><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.05" length="0.2"/></geometry></collision>
  </link>
  <link name="upper">
    <collision><origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.4"/></geometry></collision>
  </link>
  <link name="fore">
    <collision><origin xyz="0.15 0 0.01" rpy="0.3 1.2 0.2"/>
      <geometry><cylinder radius="0.03" length="0.3"/></geometry></collision>
    <collision><origin xyz="0.32 0 0"/><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <joint name="yaw" type="revolute">
    <parent link="base_link"/><child link="mast"/><origin xyz="0 0 0.25"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="10" velocity="1"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="mast"/><child link="upper"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.6" effort="10" velocity="1"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="2.4" effort="10" velocity="1"/>
  </joint>
</robot>
