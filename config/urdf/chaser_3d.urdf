<?xml version="1.0"?>
<!--
  chaser_3d: a 3D chaser for a free-flyer root joint (Pinocchio JointModelFreeFlyer).

  The same base spacecraft as chaser_planar (868.92 kg, 2 m cube, I = 579.28 kg m^2 about
  each axis: Table 1 of Jankovic & Kirchner) with a 6-DOF arm in the spirit of ETS-VII's
  6-DOF, ~2 m, ~140 kg manipulator: shoulder roll (y), shoulder pitch (z), elbow (z),
  wrist pitch (z), wrist yaw (x), wrist roll (y).

  Frames and units: SI. Base frame at the cube centre; the arm is mounted at the centre of
  the +y face and points along +y at zero joint angles (each link extends along +y).
  Choices (the paper is 2D and gives no 3D arm):
    link lengths 0.3, 1.0, 1.0, 0.3, 0.2, 0.2 m (3.0 m reach, as chaser_planar);
    masses 25, 45, 35, 15, 12, 8 kg (140 kg, close to Table 1's 140.38 kg arm);
    inertias of solid cylinders of the collision radii (0.08 .. 0.05 m) about their centres:
      I_axis = m r^2 / 2, I_perp = m (3 r^2 + L^2) / 12;
    joint limits as chaser_planar: +-170 deg, 15 deg/s, 30 N m;
    collision geometry: base box and one cylinder per link; a 0.05 m sphere at the tool.
-->
<robot name="chaser_3d">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="868.92"/>
      <inertia ixx="579.28" ixy="0" ixz="0" iyy="579.28" iyz="0" izz="579.28"/>
    </inertial>
    <visual><geometry><box size="2 2 2"/></geometry></visual>
    <collision><geometry><box size="2 2 2"/></geometry></collision>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 1.0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.9671" upper="2.9671" velocity="0.2618" effort="30"/>
  </joint>
  <link name="link_1">
    <inertial>
      <origin xyz="0 0.150 0" rpy="0 0 0"/>
      <mass value="25.0"/>
      <inertia ixx="0.227500" ixy="0" ixz="0" iyy="0.080000" iyz="0" izz="0.227500"/>
    </inertial>
    <visual><origin xyz="0 0.150 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.08" length="0.3"/></geometry></visual>
    <collision><origin xyz="0 0.150 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.08" length="0.3"/></geometry></collision>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0.30 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" velocity="0.2618" effort="30"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0 0.500 0" rpy="0 0 0"/>
      <mass value="45.0"/>
      <inertia ixx="3.805125" ixy="0" ixz="0" iyy="0.110250" iyz="0" izz="3.805125"/>
    </inertial>
    <visual><origin xyz="0 0.500 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.07" length="1.0"/></geometry></visual>
    <collision><origin xyz="0 0.500 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.07" length="1.0"/></geometry></collision>
  </link>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 1.00 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" velocity="0.2618" effort="30"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0 0.500 0" rpy="0 0 0"/>
      <mass value="35.0"/>
      <inertia ixx="2.959542" ixy="0" ixz="0" iyy="0.085750" iyz="0" izz="2.959542"/>
    </inertial>
    <visual><origin xyz="0 0.500 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.07" length="1.0"/></geometry></visual>
    <collision><origin xyz="0 0.500 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.07" length="1.0"/></geometry></collision>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 1.00 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" velocity="0.2618" effort="30"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0 0.150 0" rpy="0 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="0.126000" ixy="0" ixz="0" iyy="0.027000" iyz="0" izz="0.126000"/>
    </inertial>
    <visual><origin xyz="0 0.150 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.3"/></geometry></visual>
    <collision><origin xyz="0 0.150 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.3"/></geometry></collision>
  </link>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 0.30 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.9671" upper="2.9671" velocity="0.2618" effort="30"/>
  </joint>
  <link name="link_5">
    <inertial>
      <origin xyz="0 0.100 0" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="0.050800" ixy="0" ixz="0" iyy="0.021600" iyz="0" izz="0.050800"/>
    </inertial>
    <visual><origin xyz="0 0.100 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.2"/></geometry></visual>
    <collision><origin xyz="0 0.100 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.2"/></geometry></collision>
  </link>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0.20 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.9671" upper="2.9671" velocity="0.2618" effort="30"/>
  </joint>
  <link name="link_6">
    <inertial>
      <origin xyz="0 0.100 0" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.031667" ixy="0" ixz="0" iyy="0.010000" iyz="0" izz="0.031667"/>
    </inertial>
    <visual><origin xyz="0 0.100 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.05" length="0.2"/></geometry></visual>
    <collision><origin xyz="0 0.100 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.05" length="0.2"/></geometry></collision>
  </link>

  <!-- The grasp tool frame: at the tip of link 6, y along the approach direction. -->
  <joint name="grasp_tool_joint" type="fixed">
    <parent link="link_6"/>
    <child link="grasp_tool"/>
    <origin xyz="0 0.2 0" rpy="0 0 0"/>
  </joint>
  <link name="grasp_tool">
    <visual><geometry><sphere radius="0.05"/></geometry></visual>
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
</robot>
