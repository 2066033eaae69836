<?xml version="1.0"?>
<!--
  SensAble Phantom Omni master (thesis §3, Jarillo-Silva et al. 2009), SI units (m, rad).

  base_link is the OpenHaptics device frame: x to the right, y up, z toward the user, with
  its origin out in the workspace (not at the base of the mechanism). The waist axis is
  vertical at z = -L4, the shoulder sits at y = L3 on it, L1 = L2 = 0.135, L3 = 0.025,
  L4 = 0.170 m. The point P of eq. 3.1 is the gimbal centre (frame "stylus"); the three
  gimbal axes meet there, so P depends on the armature joints only.

  Joint variables: waist = theta1, shoulder = theta2 (as in eq. 3.1), but the elbow joint is
  the RELATIVE elbow theta3 - theta2 (zero when the lower arm is orthogonal to the upper
  arm), because the thesis's theta3 is the absolute lower-arm angle and a URDF joint can
  only be relative. modelctl.kinematics.omni.to_model_q maps between the two.

  Ranges: device-facts §4.3 (Touch convention of the OpenHaptics/JHU drivers). Gimbal axis
  directions follow the driver descriptions (yaw about the lower arm, pitch across the
  yoke, roll about the stylus); their zero offsets are not verified against a device.
-->
<robot name="phantom_omni">

  <link name="base_link"/>

  <joint name="waist" type="revolute">
    <parent link="base_link"/>
    <child link="waist_link"/>
    <origin xyz="0 0.025 -0.170" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.96" upper="0.96" velocity="10" effort="1"/>
  </joint>

  <link name="waist_link">
    <visual name="turret">
      <origin xyz="0 -0.045 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.03" length="0.09"/></geometry>
    </visual>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="waist_link"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="1.745" velocity="10" effort="1"/>
  </joint>

  <link name="upper_arm">
    <visual name="upper_arm">
      <origin xyz="0 0 0.0675" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.135"/></geometry>
    </visual>
  </link>

  <!-- at the elbow the lower arm points 90 deg "below" the upper arm when the joint is 0 -->
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="lower_arm"/>
    <origin xyz="0 0 0.135" rpy="1.5707963267948966 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.785" upper="1.222" velocity="10" effort="1"/>
  </joint>

  <link name="lower_arm">
    <visual name="lower_arm">
      <origin xyz="0 0 0.0675" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.135"/></geometry>
    </visual>
  </link>

  <joint name="yaw" type="revolute">
    <parent link="lower_arm"/>
    <child link="yoke"/>
    <origin xyz="0 0 0.135" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.531" upper="2.531" velocity="10" effort="1"/>
  </joint>

  <link name="yoke"/>

  <joint name="pitch" type="revolute">
    <parent link="yoke"/>
    <child link="pen"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.396" upper="0.960" velocity="10" effort="1"/>
  </joint>

  <link name="pen">
    <visual name="stylus">
      <origin xyz="0 -0.04 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.006" length="0.08"/></geometry>
    </visual>
  </link>

  <joint name="roll" type="revolute">
    <parent link="pen"/>
    <child link="stylus"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" velocity="10" effort="1"/>
  </joint>

  <link name="stylus"/>

</robot>
