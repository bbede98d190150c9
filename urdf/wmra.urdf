<?xml version="1.0"?>
<!--
  USF WMRA: 2-DoF differential-drive power wheelchair + 7-DoF arm + 2-paddle gripper.
  Values from ../shared/reference/wmra-facts.md (sources there). Units SI, frames REP-103.
  base_link: midpoint of the drive-wheel axle, x forward, y left, z up (the axle is 0.168 m above
  the ground). The arm joints reproduce Craig's modified DH table exactly:
    T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)
  written here as joint i origin = Tz(d_{i-1}) Rx(alpha_{i-1}) (rotation Rz commutes with Tz),
  axis z; the fixed joint tool_joint adds Tz(d_7). Link arm_link_i is DH frame i; `tool` is DH frame 7.
  Masses: chair ~110 kg with batteries (ESTIMATE split), arm 14 kg (Edwards 2005), user 70 kg.
-->
<robot name="wmra">
  <material name="frame"><color rgba="0.15 0.15 0.17 1"/></material>
  <material name="seat"><color rgba="0.1 0.1 0.35 1"/></material>
  <material name="tyre"><color rgba="0.05 0.05 0.05 1"/></material>
  <material name="arm"><color rgba="0.75 0.75 0.78 1"/></material>
  <material name="joint"><color rgba="0.2 0.2 0.22 1"/></material>
  <material name="pad"><color rgba="0.6 0.1 0.1 1"/></material>
  <material name="skin"><color rgba="0.85 0.7 0.6 1"/></material>
  <material name="cloth"><color rgba="0.2 0.35 0.6 1"/></material>
  <material name="sensor"><color rgba="0.05 0.05 0.05 1"/></material>
  <!-- chassis with batteries (80 kg); origin at the drive-axle midpoint -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="80"/>
      <inertia ixx="1.85867" ixy="0" ixz="0" iyy="5.72267" iyz="0" izz="6.936"/>
    </inertial>
    <visual name="chassis">
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.9 0.48 0.22"/></geometry>
      <material name="frame"/>
    </visual>
    <collision name="chassis">
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.9 0.48 0.22"/></geometry>
    </collision>
  </link>
  <!-- seat pan, backrest and footrest (20 kg) -->
  <link name="seat_link">
    <inertial>
      <origin xyz="0.05 0 0.35" rpy="0 0 0"/>
      <mass value="20"/>
      <inertia ixx="0.952667" ixy="0" ixz="0" iyy="1.01667" iyz="0" izz="0.769333"/>
    </inertial>
    <visual name="seat_pan">
      <origin xyz="0.1 0 0.26" rpy="0 0 0"/>
      <geometry><box size="0.5 0.46 0.08"/></geometry>
      <material name="seat"/>
    </visual>
    <collision name="seat_pan">
      <origin xyz="0.1 0 0.26" rpy="0 0 0"/>
      <geometry><box size="0.5 0.46 0.08"/></geometry>
    </collision>
    <visual name="backrest">
      <origin xyz="-0.19 0 0.575" rpy="0 0 0"/>
      <geometry><box size="0.06 0.46 0.55"/></geometry>
      <material name="seat"/>
    </visual>
    <collision name="backrest">
      <origin xyz="-0.19 0 0.575" rpy="0 0 0"/>
      <geometry><box size="0.06 0.46 0.55"/></geometry>
    </collision>
    <visual name="footrest">
      <origin xyz="0.56 0 -0.1" rpy="0 0 0"/>
      <geometry><box size="0.16 0.4 0.03"/></geometry>
      <material name="frame"/>
    </visual>
    <collision name="footrest">
      <origin xyz="0.56 0 -0.1" rpy="0 0 0"/>
      <geometry><box size="0.16 0.4 0.03"/></geometry>
    </collision>
  </link>
  <joint name="seat_joint" type="fixed">
    <parent link="base_link"/>
    <child link="seat_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- the seated user (70 kg): lap, torso, shins, head; the arm must keep out -->
  <link name="user_link">
    <inertial>
      <origin xyz="0.05 0 0.55" rpy="0 0 0"/>
      <mass value="70"/>
      <inertia ixx="5.65833" ixy="0" ixz="0" iyy="6.18333" iyz="0" izz="2.39167"/>
    </inertial>
    <visual name="user_lap">
      <origin xyz="0.15 0 0.375" rpy="0 0 0"/>
      <geometry><box size="0.45 0.4 0.15"/></geometry>
      <material name="cloth"/>
    </visual>
    <collision name="user_lap">
      <origin xyz="0.15 0 0.375" rpy="0 0 0"/>
      <geometry><box size="0.45 0.4 0.15"/></geometry>
    </collision>
    <visual name="user_torso">
      <origin xyz="-0.03 0 0.6" rpy="0 0 0"/>
      <geometry><box size="0.26 0.4 0.6"/></geometry>
      <material name="cloth"/>
    </visual>
    <collision name="user_torso">
      <origin xyz="-0.03 0 0.6" rpy="0 0 0"/>
      <geometry><box size="0.26 0.4 0.6"/></geometry>
    </collision>
    <visual name="user_shins">
      <origin xyz="0.44 0 0.09" rpy="0 0 0"/>
      <geometry><box size="0.12 0.34 0.36"/></geometry>
      <material name="cloth"/>
    </visual>
    <collision name="user_shins">
      <origin xyz="0.44 0 0.09" rpy="0 0 0"/>
      <geometry><box size="0.12 0.34 0.36"/></geometry>
    </collision>
    <visual name="user_head">
      <origin xyz="-0.03 0 1.02" rpy="0 0 0"/>
      <geometry><sphere radius="0.1"/></geometry>
      <material name="skin"/>
    </visual>
    <collision name="user_head">
      <origin xyz="-0.03 0 1.02" rpy="0 0 0"/>
      <geometry><sphere radius="0.1"/></geometry>
    </collision>
  </link>
  <joint name="user_joint" type="fixed">
    <parent link="seat_link"/>
    <child link="user_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- left drive wheel, radius 0.168 m -->
  <link name="wheel_left_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.029424" ixy="0" ixz="0" iyy="0.029424" iyz="0" izz="0.056448"/>
    </inertial>
    <visual name="tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.168" length="0.06"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision name="tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.168" length="0.06"/></geometry>
    </collision>
  </link>
  <!-- left drive wheel: track 0.56 m; +rate drives the chair forward -->
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left_link"/>
    <origin xyz="0 0.28 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <!-- right drive wheel, radius 0.168 m -->
  <link name="wheel_right_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.029424" ixy="0" ixz="0" iyy="0.029424" iyz="0" izz="0.056448"/>
    </inertial>
    <visual name="tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.168" length="0.06"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision name="tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.168" length="0.06"/></geometry>
    </collision>
  </link>
  <!-- right drive wheel: track 0.56 m; +rate drives the chair forward -->
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right_link"/>
    <origin xyz="0 -0.28 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="caster_front_left_fork">
    <inertial>
      <origin xyz="-0.02 0 -0.04" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.000333333" ixy="0" ixz="0" iyy="0.000266667" iyz="0" izz="0.000173333"/>
    </inertial>
  </link>
  <!-- front_left caster swivel: the caster tyre clears the floor by 5 mm when the chair is level, so the drive wheels carry the chair (as a mid-wheel-drive suspension does) and it rocks onto one caster pair -->
  <joint name="caster_front_left_swivel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="caster_front_left_fork"/>
    <origin xyz="0.38 0.22 -0.025" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="caster_front_left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000769792" ixy="0" ixz="0" iyy="0.000769792" iyz="0" izz="0.00140625"/>
    </inertial>
    <visual name="tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.04"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision name="tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="caster_front_left_wheel_joint" type="continuous">
    <parent link="caster_front_left_fork"/>
    <child link="caster_front_left_wheel"/>
    <origin xyz="-0.04 0 -0.06300000000000001" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="caster_front_right_fork">
    <inertial>
      <origin xyz="-0.02 0 -0.04" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.000333333" ixy="0" ixz="0" iyy="0.000266667" iyz="0" izz="0.000173333"/>
    </inertial>
  </link>
  <!-- front_right caster swivel: the caster tyre clears the floor by 5 mm when the chair is level, so the drive wheels carry the chair (as a mid-wheel-drive suspension does) and it rocks onto one caster pair -->
  <joint name="caster_front_right_swivel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="caster_front_right_fork"/>
    <origin xyz="0.38 -0.22 -0.025" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="caster_front_right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000769792" ixy="0" ixz="0" iyy="0.000769792" iyz="0" izz="0.00140625"/>
    </inertial>
    <visual name="tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.04"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision name="tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="caster_front_right_wheel_joint" type="continuous">
    <parent link="caster_front_right_fork"/>
    <child link="caster_front_right_wheel"/>
    <origin xyz="-0.04 0 -0.06300000000000001" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="caster_rear_left_fork">
    <inertial>
      <origin xyz="-0.02 0 -0.04" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.000333333" ixy="0" ixz="0" iyy="0.000266667" iyz="0" izz="0.000173333"/>
    </inertial>
  </link>
  <!-- rear_left caster swivel: the caster tyre clears the floor by 5 mm when the chair is level, so the drive wheels carry the chair (as a mid-wheel-drive suspension does) and it rocks onto one caster pair -->
  <joint name="caster_rear_left_swivel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="caster_rear_left_fork"/>
    <origin xyz="-0.38 0.22 -0.025" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="caster_rear_left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000769792" ixy="0" ixz="0" iyy="0.000769792" iyz="0" izz="0.00140625"/>
    </inertial>
    <visual name="tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.04"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision name="tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="caster_rear_left_wheel_joint" type="continuous">
    <parent link="caster_rear_left_fork"/>
    <child link="caster_rear_left_wheel"/>
    <origin xyz="-0.04 0 -0.06300000000000001" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="caster_rear_right_fork">
    <inertial>
      <origin xyz="-0.02 0 -0.04" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.000333333" ixy="0" ixz="0" iyy="0.000266667" iyz="0" izz="0.000173333"/>
    </inertial>
  </link>
  <!-- rear_right caster swivel: the caster tyre clears the floor by 5 mm when the chair is level, so the drive wheels carry the chair (as a mid-wheel-drive suspension does) and it rocks onto one caster pair -->
  <joint name="caster_rear_right_swivel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="caster_rear_right_fork"/>
    <origin xyz="-0.38 -0.22 -0.025" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="caster_rear_right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000769792" ixy="0" ixz="0" iyy="0.000769792" iyz="0" izz="0.00140625"/>
    </inertial>
    <visual name="tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.04"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision name="tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="caster_rear_right_wheel_joint" type="continuous">
    <parent link="caster_rear_right_fork"/>
    <child link="caster_rear_right_wheel"/>
    <origin xyz="-0.04 0 -0.06300000000000001" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="ir_left">
    <visual name="sharp">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.013 0.045 0.013"/></geometry>
      <material name="sensor"/>
    </visual>
  </link>
  <!-- platform IR sensor ir_left: beam along +x -->
  <joint name="ir_left_joint" type="fixed">
    <parent link="seat_link"/>
    <child link="ir_left"/>
    <origin xyz="0.645 0.22 -0.09" rpy="0 0 1.0471975511965976"/>
  </joint>
  <link name="ir_front_left">
    <visual name="sharp">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.013 0.045 0.013"/></geometry>
      <material name="sensor"/>
    </visual>
  </link>
  <!-- platform IR sensor ir_front_left: beam along +x -->
  <joint name="ir_front_left_joint" type="fixed">
    <parent link="seat_link"/>
    <child link="ir_front_left"/>
    <origin xyz="0.645 0.1 -0.09" rpy="0 0 0.2617993877991494"/>
  </joint>
  <link name="ir_front_right">
    <visual name="sharp">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.013 0.045 0.013"/></geometry>
      <material name="sensor"/>
    </visual>
  </link>
  <!-- platform IR sensor ir_front_right: beam along +x -->
  <joint name="ir_front_right_joint" type="fixed">
    <parent link="seat_link"/>
    <child link="ir_front_right"/>
    <origin xyz="0.645 -0.1 -0.09" rpy="0 0 -0.2617993877991494"/>
  </joint>
  <link name="ir_right">
    <visual name="sharp">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.013 0.045 0.013"/></geometry>
      <material name="sensor"/>
    </visual>
  </link>
  <!-- platform IR sensor ir_right: beam along +x -->
  <joint name="ir_right_joint" type="fixed">
    <parent link="seat_link"/>
    <child link="ir_right"/>
    <origin xyz="0.645 -0.22 -0.09" rpy="0 0 -1.0471975511965976"/>
  </joint>
  <!-- arm base = DH frame 0: pure translation (L2, L3, L4) from base_link -->
  <link name="arm_base_link">
    <inertial>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0015" ixy="0" ixz="0" iyy="0.0015" iyz="0" izz="0.0024"/>
    </inertial>
    <visual name="mount">
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 0.06"/></geometry>
      <material name="joint"/>
    </visual>
    <collision name="mount">
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 0.06"/></geometry>
    </collision>
  </link>
  <joint name="arm_mount_joint" type="fixed">
    <parent link="base_link"/>
    <child link="arm_base_link"/>
    <origin xyz="0.44 0.23 0.182" rpy="0 0 0"/>
  </joint>
  <!-- DH row 1: alpha_0=-90 deg, a_0=0, d_1=0.102 m; limits -170..170 deg -->
  <joint name="arm_joint_1" type="revolute">
    <parent link="arm_base_link"/>
    <child link="arm_link_1"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="120" velocity="0.2618"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="arm_link_1">
    <inertial>
      <origin xyz="0 0 0.051" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.00405812" ixy="0" ixz="0" iyy="0.00405812" iyz="0" izz="0.00378125"/>
    </inertial>
    <visual name="arm_link_1">
      <origin xyz="0 0 0.051" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.102"/></geometry>
      <material name="arm"/>
    </visual>
    <collision name="arm_link_1">
      <origin xyz="0 0 0.051" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.102"/></geometry>
    </collision>
  </link>
  <!-- DH row 2: alpha_1=90 deg, a_1=0, d_2=0.133 m; limits -45..170 deg -->
  <joint name="arm_joint_2" type="revolute">
    <parent link="arm_link_1"/>
    <child link="arm_link_2"/>
    <origin xyz="0 0 0.102" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7853981633974483" upper="2.9670597283903604" effort="120" velocity="0.2618"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="arm_link_2">
    <inertial>
      <origin xyz="0 0 0.0665" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.00557583" ixy="0" ixz="0" iyy="0.00557583" iyz="0" izz="0.00378125"/>
    </inertial>
    <visual name="arm_link_2">
      <origin xyz="0 0 0.0665" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.133"/></geometry>
      <material name="arm"/>
    </visual>
    <collision name="arm_link_2">
      <origin xyz="0 0 0.0665" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.133"/></geometry>
    </collision>
  </link>
  <!-- DH row 3: alpha_2=-90 deg, a_2=0, d_3=0.502 m; limits -170..170 deg -->
  <joint name="arm_joint_3" type="revolute">
    <parent link="arm_link_2"/>
    <child link="arm_link_3"/>
    <origin xyz="0 0 0.133" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="60" velocity="0.2618"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="arm_link_3">
    <inertial>
      <origin xyz="0 0 0.251" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.0645198" ixy="0" ixz="0" iyy="0.0645198" iyz="0" izz="0.0030375"/>
    </inertial>
    <visual name="arm_link_3">
      <origin xyz="0 0 0.251" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.502"/></geometry>
      <material name="arm"/>
    </visual>
    <collision name="arm_link_3">
      <origin xyz="0 0 0.251" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.502"/></geometry>
    </collision>
  </link>
  <!-- DH row 4: alpha_3=90 deg, a_3=0, d_4=0.09 m; limits -170..270 deg -->
  <joint name="arm_joint_4" type="revolute">
    <parent link="arm_link_3"/>
    <child link="arm_link_4"/>
    <origin xyz="0 0 0.502" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="4.71238898038469" effort="60" velocity="0.2618"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="arm_link_4">
    <inertial>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.00177188" ixy="0" ixz="0" iyy="0.00177188" iyz="0" izz="0.00151875"/>
    </inertial>
    <visual name="arm_link_4">
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
      <material name="arm"/>
    </visual>
    <collision name="arm_link_4">
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
    </collision>
  </link>
  <!-- DH row 5: alpha_4=-90 deg, a_4=0, d_5=0.375 m; limits -170..170 deg -->
  <joint name="arm_joint_5" type="revolute">
    <parent link="arm_link_4"/>
    <child link="arm_link_5"/>
    <origin xyz="0 0 0.09" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="30" velocity="0.2618"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="arm_link_5">
    <inertial>
      <origin xyz="0 0 0.1875" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0242375" ixy="0" ixz="0" iyy="0.0242375" iyz="0" izz="0.0016"/>
    </inertial>
    <visual name="arm_link_5">
      <origin xyz="0 0 0.1875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.375"/></geometry>
      <material name="arm"/>
    </visual>
    <collision name="arm_link_5">
      <origin xyz="0 0 0.1875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.375"/></geometry>
    </collision>
  </link>
  <!-- DH row 6: alpha_5=90 deg, a_5=0, d_6=0.0 m; limits -79..79 deg -->
  <joint name="arm_joint_6" type="revolute">
    <parent link="arm_link_5"/>
    <child link="arm_link_6"/>
    <origin xyz="0 0 0.375" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.3788101090755203" upper="1.3788101090755203" effort="30" velocity="0.2618"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="arm_link_6">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00064" ixy="0" ixz="0" iyy="0.00064" iyz="0" izz="0.00064"/>
    </inertial>
    <visual name="arm_link_6">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="joint"/>
    </visual>
    <collision name="arm_link_6">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <!-- DH row 7: alpha_6=-90 deg, a_6=0, d_7=0.304 m; limits -200..200 deg -->
  <joint name="arm_joint_7" type="revolute">
    <parent link="arm_link_6"/>
    <child link="arm_link_7"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.490658503988659" upper="3.490658503988659" effort="15" velocity="0.2618"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="arm_link_7">
    <inertial>
      <origin xyz="0 0 0.0805" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0036995" ixy="0" ixz="0" iyy="0.0036995" iyz="0" izz="0.00091875"/>
    </inertial>
    <visual name="arm_link_7">
      <origin xyz="0 0 0.0805" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.161"/></geometry>
      <material name="arm"/>
    </visual>
    <collision name="arm_link_7">
      <origin xyz="0 0 0.0805" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.161"/></geometry>
    </collision>
    <visual name="gripper_body">
      <origin xyz="0 0 0.186" rpy="0 0 0"/>
      <geometry><box size="0.1 0.06 0.05"/></geometry>
      <material name="joint"/>
    </visual>
    <collision name="gripper_body">
      <origin xyz="0 0 0.186" rpy="0 0 0"/>
      <geometry><box size="0.1 0.06 0.05"/></geometry>
    </collision>
  </link>
  <!-- tool = DH frame 7 (161 mm link + 143 mm gripper): z is the approach axis -->
  <link name="tool">
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="arm_link_7"/>
    <child link="tool"/>
    <origin xyz="0 0 0.304" rpy="0 0 0"/>
  </joint>
  <!-- left paddle with its friction pad (inner face at the joint origin) -->
  <link name="gripper_left_paddle">
    <inertial>
      <origin xyz="-0.006 0 0.05" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.000104167" ixy="0" ixz="0" iyy="8.45333e-05" iyz="0" izz="2.20333e-05"/>
    </inertial>
    <visual name="pad">
      <origin xyz="-0.006 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.012 0.05 0.1"/></geometry>
      <material name="pad"/>
    </visual>
    <collision name="pad">
      <origin xyz="-0.006 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.012 0.05 0.1"/></geometry>
    </collision>
  </link>
  <!-- left paddle: 0 = closed at the centre line, 0.045 m = open; 20 N, 50 mm/s -->
  <joint name="gripper_left_joint" type="prismatic">
    <parent link="arm_link_7"/>
    <child link="gripper_left_paddle"/>
    <origin xyz="0 0 0.204" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.045" effort="20" velocity="0.05"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <!-- right paddle with its friction pad (inner face at the joint origin) -->
  <link name="gripper_right_paddle">
    <inertial>
      <origin xyz="0.006 0 0.05" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.000104167" ixy="0" ixz="0" iyy="8.45333e-05" iyz="0" izz="2.20333e-05"/>
    </inertial>
    <visual name="pad">
      <origin xyz="0.006 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.012 0.05 0.1"/></geometry>
      <material name="pad"/>
    </visual>
    <collision name="pad">
      <origin xyz="0.006 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.012 0.05 0.1"/></geometry>
    </collision>
  </link>
  <!-- right paddle: 0 = closed at the centre line, 0.045 m = open; 20 N, 50 mm/s -->
  <joint name="gripper_right_joint" type="prismatic">
    <parent link="arm_link_7"/>
    <child link="gripper_right_paddle"/>
    <origin xyz="0 0 0.204" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.045" effort="20" velocity="0.05"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <!-- Logitech C910 eye-in-hand camera on top of the wrist, 0.27 m behind the tool point, REP-103 body frame (x forward): at the grasp pose the object sits low in its view, above the paddles -->
  <link name="camera_link">
    <visual name="c910">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.09 0.03"/></geometry>
      <material name="sensor"/>
    </visual>
  </link>
  <joint name="camera_joint" type="fixed">
    <parent link="arm_link_7"/>
    <child link="camera_link"/>
    <origin xyz="0 -0.085 0.03" rpy="0 -1.5707963267948966 1.5707963267948966"/>
  </joint>
  <!-- optical frame: z forward, x right, y down -->
  <link name="camera_optical">
  </link>
  <joint name="camera_optical_joint" type="fixed">
    <parent link="camera_link"/>
    <child link="camera_optical"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
  <!-- gripper IR sensor beneath the camera, beam (+x) along the approach axis -->
  <link name="ir_gripper">
    <visual name="sharp">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.013 0.045 0.013"/></geometry>
      <material name="sensor"/>
    </visual>
  </link>
  <joint name="ir_gripper_joint" type="fixed">
    <parent link="arm_link_7"/>
    <child link="ir_gripper"/>
    <origin xyz="0 -0.05 0.03" rpy="0 -1.5707963267948966 1.5707963267948966"/>
  </joint>
  <!-- Point Grey Bumblebee2 (BB2-03S2, 3.8 mm lenses) stereo pair on top of the eye-in-hand
       camera (thesis section 3.3): 157 x 36 x 47 mm bar, 12 cm baseline. REP-103 body frame at the
       bar's centre (x forward along the approach axis, y left, z up). Placed above the C910 and
       2.5 mm behind its front face so that neither camera sees the other (both below the near
       plane and outside the field of view); the paddle tips appear at the bottom of its images as
       they do in the C910's. Visual only, like camera_link: the bar can reach the forearm at
       extreme wrist angles, and a collider would give the link its own body in the multibody
       (collider-less links fold into arm_link_7), changing the dynamics of every trial. -->
  <link name="stereo_link">
    <visual name="bumblebee2">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.047 0.157 0.036"/></geometry>
      <material name="sensor"/>
    </visual>
  </link>
  <joint name="stereo_joint" type="fixed">
    <parent link="arm_link_7"/>
    <child link="stereo_link"/>
    <origin xyz="0 -0.123 0.019" rpy="0 -1.5707963267948966 1.5707963267948966"/>
  </joint>
  <!-- left optical frame (z forward, x right, y down): on the bar's front face, 0.06 m to the
       left (optical x = -0.06) of its centre -->
  <link name="stereo_left_optical">
  </link>
  <joint name="stereo_left_optical_joint" type="fixed">
    <parent link="stereo_link"/>
    <child link="stereo_left_optical"/>
    <origin xyz="0.0235 0.06 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
  <!-- right optical frame: 0.06 m to the right (optical x = +0.06): baseline 0.12 m -->
  <link name="stereo_right_optical">
  </link>
  <joint name="stereo_right_optical_joint" type="fixed">
    <parent link="stereo_link"/>
    <child link="stereo_right_optical"/>
    <origin xyz="0.0235 -0.06 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
</robot>
