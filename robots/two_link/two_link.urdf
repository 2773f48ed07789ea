<?xml version="1.0"?>
<!-- The paper's planar 2-link arm (eqs. 20, 21): point masses m1 = 2 kg and m2 = 1 kg at the
     ends of links l1 = 1 m and l2 = 5 m, both joints about z. The arm moves in the xy plane of
     `base`; armloop gives this chain gravity along -y, as the paper does. A point mass has a
     zero inertia tensor about its centre, which armloop accepts. Written for armloop (MIT OR
     Apache-2.0). -->
<robot name="two_link">
  <link name="base"/>
  <joint name="joint1" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1e6" velocity="1e3"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1e6" velocity="1e3"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="5 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
