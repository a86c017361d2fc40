<?xml version="1.0"?>
<!--
  chaser_planar: the paper's 2D chaser (Jankovic & Kirchner, section 5, Table 1).

  A free-floating base spacecraft with a 4-DOF planar arm whose mass properties follow the
  ETS-VII arm as given in Table 1. Load it with a planar root joint (Pinocchio
  JointModelPlanar: x, y, yaw in the inertial x-y plane); all arm joints turn about z.

  Frames and units: SI (m, kg, kg m^2, rad, rad/s, N m). The base frame is at the centre of
  the base cube. The arm is mounted at the centre of the base's +y face and, at zero joint
  angles, points straight along +y (each link extends along +y of its joint frame).

  What comes from the paper (Table 1, section 5):
    base: 868.92 kg, Izz 579.28 kg m^2, a 2 m cube (Izz = m (a^2 + a^2) / 12 = 579.28);
    link masses 57.46, 38.43, 26, 18.49 kg and Izz 0.2281, 0.1525, 0.1032, 0.0734 kg m^2.
  What the paper leaves open, and our choice:
    link lengths 0.9, 0.9, 0.7, 0.5 m (3.0 m reach, the order of ETS-VII's ~2 m arm plus
      margin): from the mount at (0, 1) the paper's grasp point r_gf = (0.3149, 3.6615) m is
      2.68 m away, and at the paper's initial angles phi_0 = (-60, 45, 45, -30) deg the tool
      sits at about (0.66, 3.43) m, 0.42 m from r_gf: reachable, with room to move;
    Ixx = Izz (table value), Iyy = Izz / 2 for the links: only Izz acts in the plane; these
      keep the tensor physically valid (triangle inequalities) for 3D tools;
    link centres of mass at mid-length;
    joint position limits +-170 deg (2.9671 rad), a common limit for space-arm joints that
      keeps cabling from winding;
    joint rate limits 15 deg/s (0.2618 rad/s), and torque limits 30 N m: generous for the
      paper's manoeuvre (the arm must absorb |L_t| = 50.6 N m s over up to 60 s), to be
      revisited with the OCP; the paper gives no values;
    collision geometry: the base box (2 m cube) and a 0.07 m radius cylinder per link along
      its axis; the tool has a 0.05 m sphere at the grasp frame.
-->
<robot name="chaser_planar">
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
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" velocity="0.2618" effort="30"/>
  </joint>
  <link name="link_1">
    <inertial>
      <origin xyz="0 0.45 0" rpy="0 0 0"/>
      <mass value="57.46"/>
      <inertia ixx="0.2281" ixy="0" ixz="0" iyy="0.11405" iyz="0" izz="0.2281"/>
    </inertial>
    <visual><origin xyz="0 0.45 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.07" length="0.9"/></geometry></visual>
    <collision><origin xyz="0 0.45 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.07" length="0.9"/></geometry></collision>
  </link>

  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0.9 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" velocity="0.2618" effort="30"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0 0.45 0" rpy="0 0 0"/>
      <mass value="38.43"/>
      <inertia ixx="0.1525" ixy="0" ixz="0" iyy="0.07625" iyz="0" izz="0.1525"/>
    </inertial>
    <visual><origin xyz="0 0.45 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.07" length="0.9"/></geometry></visual>
    <collision><origin xyz="0 0.45 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.07" length="0.9"/></geometry></collision>
  </link>

  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0.9 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" velocity="0.2618" effort="30"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0 0.35 0" rpy="0 0 0"/>
      <mass value="26"/>
      <inertia ixx="0.1032" ixy="0" ixz="0" iyy="0.0516" iyz="0" izz="0.1032"/>
    </inertial>
    <visual><origin xyz="0 0.35 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.07" length="0.7"/></geometry></visual>
    <collision><origin xyz="0 0.35 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.07" length="0.7"/></geometry></collision>
  </link>

  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0.7 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" velocity="0.2618" effort="30"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0 0.25 0" rpy="0 0 0"/>
      <mass value="18.49"/>
      <inertia ixx="0.0734" ixy="0" ixz="0" iyy="0.0367" iyz="0" izz="0.0734"/>
    </inertial>
    <visual><origin xyz="0 0.25 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.07" length="0.5"/></geometry></visual>
    <collision><origin xyz="0 0.25 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.07" length="0.5"/></geometry></collision>
  </link>

  <!-- The grasp tool frame: at the tip of link 4, y along the approach direction. -->
  <joint name="grasp_tool_joint" type="fixed">
    <parent link="link_4"/>
    <child link="grasp_tool"/>
    <origin xyz="0 0.5 0" rpy="0 0 0"/>
  </joint>
  <link name="grasp_tool">
    <visual><geometry><sphere radius="0.05"/></geometry></visual>
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
</robot>
