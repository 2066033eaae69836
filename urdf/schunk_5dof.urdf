<?xml version="1.0"?>
<!--
  Schunk PowerCube 5-DOF arm of the thesis (Peters 2012, §4), PRL-100/100/80/80/60 modules,
  3-axis force sensor, PG 70 gripper holding the wire-cutter of §4.6. SI units (m, rad).

  Kinematics: Table 4.1 (standard DH), d1 = 0.268, a2 = 0.190, a3 = 0.170, a4 = 0.3623 m,
  alpha1 = -90 deg, alpha4 = +90 deg. URDF places the fixed part of each DH transform
  A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) in the origin of joint i+1, so link<i> is the
  DH frame i-1 rotated by theta_i and the product of joint origins is exactly A1 A2 A3 A4.
  Positive theta2..theta4 pitch the arm DOWN (z = d1 - a2 s2 - a3 s23 - a4 s234, eq. 4.6).

  Wrist roll (joint5): the DH table rotates theta5 about z4, which is perpendicular to link
  a4; the physical PRL-60 rolls the gripper about its approach axis (along a4). This URDF
  models the physical roll: joint5 turns about x of link4 (the a4 line), at the PRL-60 output
  flange 0.182 m from the joint-4 axis. The tcp and cutter_tip lie on that axis, so their
  positions (and the 3x4 position Jacobian, eq. 4.19) are identical to the thesis's for any
  q5, and the tcp orientation equals A1 A2 A3 A4 Rx(q5), i.e. the DH T_0^5 at q5 = 0.
  See docs/architecture.md, "The arm model".

  Frames: tcp = end of link a4, the finger tips (x = approach direction, z = DH z5 at
  q5 = 0); cutter_tip = 0.082 m further along the approach axis (the cutter of §4.6 points
  straight ahead between the fingers).

  Collision geometry: primitives sized from the module dimensions (device-facts §1, §2,
  §6.2). base_link: the PRL-100 module of joint 1; link1: the J1 output / J2 mount and the
  PRL-100 housing of joint 2. Each housing sits on the link before its joint (the module
  body); each tube runs between two housings on the link after a joint, so links that are
  not neighbours touch nowhere, and neighbours only at their joint. The gripper
  opening is not a model joint: "fingers" is the volume the two fingers sweep over the full
  60 mm stroke. Limits: device-facts §6.1 (Schunk LWA/Dumbo practice; read the modules'
  own limits on the real arm).
-->
<robot name="schunk_5dof">

  <link name="base_link">
    <!-- PRL-100 module of joint 1 on the mounting plate, z 0 .. 0.16 -->
    <visual name="j1_module">
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.056" length="0.16"/></geometry>
    </visual>
    <collision name="j1_module">
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.056" length="0.16"/></geometry>
    </collision>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1416" upper="3.1416" velocity="0.42" effort="176"/>
  </joint>

  <link name="link1">
    <!-- the J1 output flange and J2 mount, z 0.16 .. 0.212, coaxial with joint1 -->
    <visual name="connector">
      <origin xyz="0 0 0.186" rpy="0 0 0"/>
      <geometry><cylinder radius="0.040" length="0.052"/></geometry>
    </visual>
    <collision name="connector">
      <origin xyz="0 0 0.186" rpy="0 0 0"/>
      <geometry><cylinder radius="0.040" length="0.052"/></geometry>
    </collision>
    <!-- PRL-100 housing of joint 2, its axis along y of link1, at the height d1 -->
    <visual name="j2_housing">
      <origin xyz="0 0 0.268" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.056" length="0.163"/></geometry>
    </visual>
    <collision name="j2_housing">
      <origin xyz="0 0 0.268" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.056" length="0.163"/></geometry>
    </collision>
  </link>

  <!-- A1 fixed part: Tz(d1) Rx(-90 deg) -->
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.268" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.97" upper="1.97" velocity="0.42" effort="176"/>
  </joint>

  <link name="link2">
    <!-- tube between the J2 and J3 housings along x (a2), and the PRL-80 housing of joint 3 -->
    <visual name="link2_tube">
      <origin xyz="0.1005 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.050" length="0.089"/></geometry>
    </visual>
    <collision name="link2_tube">
      <origin xyz="0.1005 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.050" length="0.089"/></geometry>
    </collision>
    <visual name="j3_housing">
      <origin xyz="0.190 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.132"/></geometry>
    </visual>
    <collision name="j3_housing">
      <origin xyz="0.190 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.132"/></geometry>
    </collision>
  </link>

  <!-- A2 fixed part: Tx(a2) -->
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.190 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.97" upper="1.97" velocity="0.44" effort="41.6"/>
  </joint>

  <link name="link3">
    <!-- tube between the J3 and J4 housings along x (a3), and the PRL-80 housing of joint 4 -->
    <visual name="link3_tube">
      <origin xyz="0.085 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.080"/></geometry>
    </visual>
    <collision name="link3_tube">
      <origin xyz="0.085 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.080"/></geometry>
    </collision>
    <visual name="j4_housing">
      <origin xyz="0.170 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.132"/></geometry>
    </visual>
    <collision name="j4_housing">
      <origin xyz="0.170 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.132"/></geometry>
    </collision>
  </link>

  <!-- A3 fixed part: Tx(a3) -->
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.170 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.97" upper="1.97" velocity="0.44" effort="41.6"/>
  </joint>

  <link name="link4">
    <!-- PRL-60 body along the a4 line, from the J4 housing surface to its output flange -->
    <visual name="prl60">
      <origin xyz="0.1135 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.040" length="0.137"/></geometry>
    </visual>
    <collision name="prl60">
      <origin xyz="0.1135 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.040" length="0.137"/></geometry>
    </collision>
  </link>

  <!-- Physical wrist roll about the approach axis (x of link4), at the PRL-60 flange -->
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.182 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.1416" upper="3.1416" velocity="0.44" effort="9.6"/>
  </joint>

  <link name="link5">
    <!-- force sensor 0 .. 0.030, PG 70 body 0.030 .. 0.110, fingers 0.110 .. 0.1803 (tcp),
         cutter from 0.1503 (held between the fingers) to 0.2623 (cutter_tip) -->
    <visual name="fts">
      <origin xyz="0.015 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.030"/></geometry>
    </visual>
    <collision name="fts">
      <origin xyz="0.015 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.030"/></geometry>
    </collision>
    <visual name="gripper_body">
      <origin xyz="0.070 0 0" rpy="0 0 0"/>
      <geometry><box size="0.080 0.114 0.082"/></geometry>
    </visual>
    <collision name="gripper_body">
      <origin xyz="0.070 0 0" rpy="0 0 0"/>
      <geometry><box size="0.080 0.114 0.082"/></geometry>
    </collision>
    <visual name="fingers">
      <origin xyz="0.14515 0 0" rpy="0 0 0"/>
      <geometry><box size="0.0703 0.082 0.030"/></geometry>
    </visual>
    <collision name="fingers">
      <origin xyz="0.14515 0 0" rpy="0 0 0"/>
      <geometry><box size="0.0703 0.082 0.030"/></geometry>
    </collision>
    <visual name="cutter">
      <origin xyz="0.2063 0 0" rpy="0 0 0"/>
      <geometry><box size="0.112 0.030 0.016"/></geometry>
    </visual>
    <collision name="cutter">
      <origin xyz="0.2063 0 0" rpy="0 0 0"/>
      <geometry><box size="0.112 0.030 0.016"/></geometry>
    </collision>
  </link>

  <!-- A4 remainder: Tx(a4 - 0.182) Rx(+90 deg), so tcp = A1 A2 A3 A4 Rx(q5) -->
  <joint name="tcp_joint" type="fixed">
    <parent link="link5"/>
    <child link="tcp"/>
    <origin xyz="0.1803 0 0" rpy="1.5707963267948966 0 0"/>
  </joint>
  <link name="tcp"/>

  <!-- the wire-cutter adds 0.082 m along the approach axis (x of tcp) -->
  <joint name="cutter_joint" type="fixed">
    <parent link="tcp"/>
    <child link="cutter_tip"/>
    <origin xyz="0.082 0 0" rpy="0 0 0"/>
  </joint>
  <link name="cutter_tip"/>

</robot>
