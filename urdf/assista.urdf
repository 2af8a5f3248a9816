<?xml version="1.0"?>
<!--
  Mitsubishi Electric Assista (RV-5AS class) 6-DoF arm with a WSG-32-class parallel-jaw gripper
  on a wrist F/T sensor. Units: metres, kilograms, radians, seconds. Kinematics, masses and link
  extents from shared/reference/assista.md; collision shapes are primitives sized from the extents;
  each COM sits at the middle of its link's shape (the source put them at the joint frames).

  Frames: the base frame is the world frame of the robot (z up). `assista_flange` is the tool
  flange (z out of the flange). `tcp` is the tool centre point between the fingertips, 0.125 m out
  of the flange along its z axis. The fingers slide along the flange's y axis; each finger joint
  is its own opening (0 = closed, 0.034 = open), so the jaw gap is twice the joint value.
-->
<robot name="assista">
  <material name="assista_white"><color rgba="0.92 0.92 0.90 1"/></material>
  <material name="assista_grey"><color rgba="0.35 0.36 0.38 1"/></material>
  <material name="wsg_dark"><color rgba="0.15 0.15 0.17 1"/></material>
  <material name="wsg_finger"><color rgba="0.75 0.55 0.20 1"/></material>

  <link name="assista_base">
    <inertial>
      <origin xyz="0 0 0.085" rpy="0 0 0"/>
      <mass value="5.679"/>
      <inertia ixx="0.0233" ixy="0" ixz="0" iyy="0.0397" iyz="0" izz="0.0394"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.085" rpy="0 0 0"/>
      <geometry><cylinder radius="0.095" length="0.17"/></geometry>
      <material name="assista_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.085" rpy="0 0 0"/>
      <geometry><cylinder radius="0.095" length="0.17"/></geometry>
    </collision>
  </link>

  <joint name="assista_joint1" type="revolute">
    <parent link="assista_base"/>
    <child link="assista_shoulder"/>
    <origin xyz="0 0 0.254" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.1886" upper="4.1886" effort="150" velocity="2.0"/>
  </joint>

  <link name="assista_shoulder">
    <inertial>
      <origin xyz="0 0 -0.0065" rpy="0 0 0"/>
      <mass value="3.888"/>
      <inertia ixx="0.0156" ixy="0" ixz="0" iyy="0.0140" iyz="0" izz="0.0177"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0065" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.153"/></geometry>
      <material name="assista_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0065" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.153"/></geometry>
    </collision>
  </link>

  <joint name="assista_joint2" type="revolute">
    <parent link="assista_shoulder"/>
    <child link="assista_upperarm"/>
    <origin xyz="0 0.0914 0" rpy="-1.5707963268 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.583" upper="2.583" effort="150" velocity="2.0"/>
  </joint>

  <!-- a capsule along -y in the source; a cylinder spanning the capsule's length here -->
  <link name="assista_upperarm">
    <inertial>
      <origin xyz="0 -0.205 0.055" rpy="0 0 0"/>
      <mass value="5.115"/>
      <inertia ixx="0.1358" ixy="0" ixz="0" iyy="0.0095" iyz="0" izz="0.1373"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.205 0.055" rpy="1.5707963268 0 0"/>
      <geometry><cylinder radius="0.07" length="0.55"/></geometry>
      <material name="assista_white"/>
    </visual>
    <collision>
      <origin xyz="0 -0.205 0.055" rpy="1.5707963268 0 0"/>
      <geometry><cylinder radius="0.07" length="0.55"/></geometry>
    </collision>
  </link>

  <joint name="assista_joint3" type="revolute">
    <parent link="assista_upperarm"/>
    <child link="assista_elbow"/>
    <origin xyz="0 -0.41 0" rpy="3.1415926536 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.6179" upper="2.6179" effort="150" velocity="2.0"/>
  </joint>

  <link name="assista_elbow">
    <inertial>
      <origin xyz="0.006 0.044 0.10" rpy="0 0 0"/>
      <mass value="4.803"/>
      <inertia ixx="0.0272" ixy="0" ixz="0" iyy="0.0187" iyz="0" izz="0.0231"/>
    </inertial>
    <visual>
      <origin xyz="0.006 0.044 0.10" rpy="0 0 0"/>
      <geometry><box size="0.154 0.228 0.20"/></geometry>
      <material name="assista_white"/>
    </visual>
    <collision>
      <origin xyz="0.006 0.044 0.10" rpy="0 0 0"/>
      <geometry><box size="0.154 0.228 0.20"/></geometry>
    </collision>
  </link>

  <joint name="assista_joint4" type="revolute">
    <parent link="assista_elbow"/>
    <child link="assista_forearm"/>
    <origin xyz="0 0 0.0914" rpy="1.5707963268 1.5707963268 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.4906" upper="3.4906" effort="150" velocity="2.0"/>
  </joint>

  <link name="assista_forearm">
    <inertial>
      <origin xyz="0 0 -0.3585" rpy="0 0 0"/>
      <mass value="5.351"/>
      <inertia ixx="0.0566" ixy="0" ixz="0" iyy="0.0616" iyz="0" izz="0.0188"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.3585" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.408"/></geometry>
      <material name="assista_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.3585" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.408"/></geometry>
    </collision>
  </link>

  <joint name="assista_joint5" type="revolute">
    <parent link="assista_forearm"/>
    <child link="assista_wrist"/>
    <origin xyz="0 0 -0.5" rpy="1.5707963268 0 -1.5707963268"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.0943" upper="2.0943" effort="150" velocity="2.0"/>
  </joint>

  <link name="assista_wrist">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.535"/>
      <inertia ixx="0.0037" ixy="0" ixz="0" iyy="0.0026" iyz="0" izz="0.0038"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0625" length="0.106"/></geometry>
      <material name="assista_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0625" length="0.106"/></geometry>
    </collision>
  </link>

  <joint name="assista_joint6" type="revolute">
    <parent link="assista_wrist"/>
    <child link="assista_flange"/>
    <origin xyz="0 -0.125 0" rpy="1.5707963268 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.4906" upper="3.4906" effort="150" velocity="2.0"/>
  </joint>

  <link name="assista_flange">
    <inertial>
      <origin xyz="0 0 -0.0095" rpy="0 0 0"/>
      <mass value="0.065"/>
      <inertia ixx="2.5e-5" ixy="0" ixz="0" iyy="2.5e-5" iyz="0" izz="4.7e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0395" length="0.019"/></geometry>
      <material name="assista_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0395" length="0.019"/></geometry>
    </collision>
  </link>

  <!-- The wrist F/T sensor: PyBullet reads the wrench through this fixed joint. -->
  <joint name="ft_sensor_joint" type="fixed">
    <parent link="assista_flange"/>
    <child link="wsg_body"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <!-- WSG-32-class body (F/T sensor included): 32 x 128 x 60 mm, fingers slide along y. -->
  <link name="wsg_body">
    <inertial>
      <origin xyz="0 0 0.030" rpy="0 0 0"/>
      <mass value="0.45"/>
      <inertia ixx="7.49e-4" ixy="0" ixz="0" iyy="1.73e-4" iyz="0" izz="6.53e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.030" rpy="0 0 0"/>
      <geometry><box size="0.032 0.128 0.060"/></geometry>
      <material name="wsg_dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.030" rpy="0 0 0"/>
      <geometry><box size="0.032 0.128 0.060"/></geometry>
    </collision>
  </link>

  <joint name="wsg_finger_left_joint" type="prismatic">
    <parent link="wsg_body"/>
    <child link="wsg_finger_left"/>
    <origin xyz="0 0 0.060" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.034" effort="60" velocity="0.4"/>
  </joint>

  <!-- 30 x 23 x 73 mm fingers; the inner face is at the joint value from the gripper's mid-plane. -->
  <link name="wsg_finger_left">
    <inertial>
      <origin xyz="0 0.0115 0.0365" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="2.44e-5" ixy="0" ixz="0" iyy="2.60e-5" iyz="0" izz="5.95e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0115 0.0365" rpy="0 0 0"/>
      <geometry><box size="0.030 0.023 0.073"/></geometry>
      <material name="wsg_finger"/>
    </visual>
    <collision>
      <origin xyz="0 0.0115 0.0365" rpy="0 0 0"/>
      <geometry><box size="0.030 0.023 0.073"/></geometry>
    </collision>
  </link>

  <joint name="wsg_finger_right_joint" type="prismatic">
    <parent link="wsg_body"/>
    <child link="wsg_finger_right"/>
    <origin xyz="0 0 0.060" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.034" effort="60" velocity="0.4"/>
  </joint>

  <link name="wsg_finger_right">
    <inertial>
      <origin xyz="0 -0.0115 0.0365" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="2.44e-5" ixy="0" ixz="0" iyy="2.60e-5" iyz="0" izz="5.95e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.0115 0.0365" rpy="0 0 0"/>
      <geometry><box size="0.030 0.023 0.073"/></geometry>
      <material name="wsg_finger"/>
    </visual>
    <collision>
      <origin xyz="0 -0.0115 0.0365" rpy="0 0 0"/>
      <geometry><box size="0.030 0.023 0.073"/></geometry>
    </collision>
  </link>

  <joint name="tcp_joint" type="fixed">
    <parent link="wsg_body"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.125" rpy="0 0 0"/>
  </joint>

  <!-- Frame only: a token mass keeps every simulator from inventing one. -->
  <link name="tcp">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/>
    </inertial>
  </link>
</robot>
