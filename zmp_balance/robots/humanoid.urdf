<?xml version="1.0"?>
<robot name="zmp_balance_humanoid">
  <!--
  The zmp_balance humanoid (docs/humanoid.md), twin of humanoid.xml: 50 kg, 1.70 m,
  REP 103 axes, SI units. Root link pelvis, no world link: whoever loads it adds
  the floating joint (MuJoCo: spec.body('pelvis').add_freejoint()). URDF cannot
  state the drives' rotor inertia (the MJCF's armature, listed in the doc) nor
  contact filtering: the collision geoms keep clear of each other standing.
  left_sole / right_sole: massless frames on the sole plane below the ankle.
  -->
  <!-- MuJoCo's URDF import: keep the fixed links (head, soles) as bodies -->
  <mujoco><compiler fusestatic="false"/></mujoco>

  <material name="shell"><color rgba="0.75 0.77 0.8 1"/></material>
  <material name="drive"><color rgba="0.25 0.27 0.3 1"/></material>
  <material name="sole"><color rgba="0.1 0.1 0.1 1"/></material>

  <link name="pelvis">
    <!-- box 0.16 x 0.28 x 0.12, 7.2 kg -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="7.2"/>
      <inertia ixx="0.05568" ixy="0" ixz="0" iyy="0.024" iyz="0" izz="0.0624"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.16 0.28 0.12"/></geometry>
      <material name="shell"/>
    </visual>
    <collision name="pelvis">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.16 0.28 0.12"/></geometry>
    </collision>
  </link>

  <joint name="left_hip_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="left_hip_yaw_link"/>
    <origin xyz="0 0.09 -0.07" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.8" effort="70" velocity="10"/>
  </joint>

  <link name="left_hip_yaw_link">
    <!-- cylinder r 0.05, length 0.05, along z, 0.6 kg -->
    <inertial>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.00075"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.05"/></geometry>
      <material name="drive"/>
    </visual>
  </link>

  <joint name="left_hip_roll" type="revolute">
    <parent link="left_hip_yaw_link"/>
    <child link="left_hip_roll_link"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.6" effort="120" velocity="10"/>
  </joint>

  <link name="left_hip_roll_link">
    <!-- cylinder r 0.05, length 0.10, along x, 0.9 kg -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.001125" ixy="0" ixz="0" iyy="0.0013125" iyz="0" izz="0.0013125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
      <material name="drive"/>
    </visual>
  </link>

  <joint name="left_hip_pitch" type="revolute">
    <parent link="left_hip_roll_link"/>
    <child link="left_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="0.6" effort="180" velocity="10"/>
  </joint>

  <link name="left_thigh">
    <!-- cylinder r 0.06, length 0.40, along z, 4.5 kg -->
    <inertial>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <mass value="4.5"/>
      <inertia ixx="0.06405" ixy="0" ixz="0" iyy="0.06405" iyz="0" izz="0.0081"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.4"/></geometry>
      <material name="shell"/>
    </visual>
    <collision name="left_thigh">
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.4"/></geometry>
    </collision>
  </link>

  <joint name="left_knee" type="revolute">
    <parent link="left_thigh"/>
    <child link="left_shank"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="2.3" effort="180" velocity="10"/>
  </joint>

  <link name="left_shank">
    <!-- cylinder r 0.05, length 0.40, along z, 2.7 kg -->
    <inertial>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <mass value="2.7"/>
      <inertia ixx="0.0376875" ixy="0" ixz="0" iyy="0.0376875" iyz="0" izz="0.003375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry>
      <material name="shell"/>
    </visual>
    <collision name="left_shank">
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry>
    </collision>
  </link>

  <joint name="left_ankle_pitch" type="revolute">
    <parent link="left_shank"/>
    <child link="left_ankle_link"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.7" upper="0.9" effort="100" velocity="10"/>
  </joint>

  <link name="left_ankle_link">
    <!-- cube 0.06, 0.3 kg -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.00018" ixy="0" ixz="0" iyy="0.00018" iyz="0" izz="0.00018"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.06"/></geometry>
      <material name="drive"/>
    </visual>
  </link>

  <joint name="left_ankle_roll" type="revolute">
    <parent link="left_ankle_link"/>
    <child link="left_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.3" effort="50" velocity="10"/>
  </joint>

  <link name="left_foot">
    <!-- box 0.19 x 0.095 x 0.05, 1 kg -->
    <inertial>
      <origin xyz="0.055 0 -0.045" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.000960416666667" ixy="0" ixz="0" iyy="0.00321666666667" iyz="0" izz="0.00376041666667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.08 0.095 0.02"/></geometry>
      <material name="sole"/>
    </visual>
    <collision name="left_sole_heel">
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.08 0.095 0.02"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.1 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.1 0.095 0.02"/></geometry>
      <material name="sole"/>
    </visual>
    <collision name="left_sole_toe">
      <origin xyz="0.1 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.1 0.095 0.02"/></geometry>
    </collision>
  </link>

  <link name="left_sole"/>
  <joint name="left_sole_fixed" type="fixed">
    <parent link="left_foot"/>
    <child link="left_sole"/>
    <origin xyz="0 0 -0.07" rpy="0 0 0"/>
  </joint>

  <joint name="right_hip_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="right_hip_yaw_link"/>
    <origin xyz="0 -0.09 -0.07" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.5" effort="70" velocity="10"/>
  </joint>

  <link name="right_hip_yaw_link">
    <!-- cylinder r 0.05, length 0.05, along z, 0.6 kg -->
    <inertial>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.00075"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.05"/></geometry>
      <material name="drive"/>
    </visual>
  </link>

  <joint name="right_hip_roll" type="revolute">
    <parent link="right_hip_yaw_link"/>
    <child link="right_hip_roll_link"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.4" effort="120" velocity="10"/>
  </joint>

  <link name="right_hip_roll_link">
    <!-- cylinder r 0.05, length 0.10, along x, 0.9 kg -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.001125" ixy="0" ixz="0" iyy="0.0013125" iyz="0" izz="0.0013125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
      <material name="drive"/>
    </visual>
  </link>

  <joint name="right_hip_pitch" type="revolute">
    <parent link="right_hip_roll_link"/>
    <child link="right_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="0.6" effort="180" velocity="10"/>
  </joint>

  <link name="right_thigh">
    <!-- cylinder r 0.06, length 0.40, along z, 4.5 kg -->
    <inertial>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <mass value="4.5"/>
      <inertia ixx="0.06405" ixy="0" ixz="0" iyy="0.06405" iyz="0" izz="0.0081"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.4"/></geometry>
      <material name="shell"/>
    </visual>
    <collision name="right_thigh">
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.4"/></geometry>
    </collision>
  </link>

  <joint name="right_knee" type="revolute">
    <parent link="right_thigh"/>
    <child link="right_shank"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="2.3" effort="180" velocity="10"/>
  </joint>

  <link name="right_shank">
    <!-- cylinder r 0.05, length 0.40, along z, 2.7 kg -->
    <inertial>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <mass value="2.7"/>
      <inertia ixx="0.0376875" ixy="0" ixz="0" iyy="0.0376875" iyz="0" izz="0.003375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry>
      <material name="shell"/>
    </visual>
    <collision name="right_shank">
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry>
    </collision>
  </link>

  <joint name="right_ankle_pitch" type="revolute">
    <parent link="right_shank"/>
    <child link="right_ankle_link"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.7" upper="0.9" effort="100" velocity="10"/>
  </joint>

  <link name="right_ankle_link">
    <!-- cube 0.06, 0.3 kg -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.00018" ixy="0" ixz="0" iyy="0.00018" iyz="0" izz="0.00018"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.06"/></geometry>
      <material name="drive"/>
    </visual>
  </link>

  <joint name="right_ankle_roll" type="revolute">
    <parent link="right_ankle_link"/>
    <child link="right_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="0.5" effort="50" velocity="10"/>
  </joint>

  <link name="right_foot">
    <!-- box 0.19 x 0.095 x 0.05, 1 kg -->
    <inertial>
      <origin xyz="0.055 0 -0.045" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.000960416666667" ixy="0" ixz="0" iyy="0.00321666666667" iyz="0" izz="0.00376041666667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.08 0.095 0.02"/></geometry>
      <material name="sole"/>
    </visual>
    <collision name="right_sole_heel">
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.08 0.095 0.02"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.1 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.1 0.095 0.02"/></geometry>
      <material name="sole"/>
    </visual>
    <collision name="right_sole_toe">
      <origin xyz="0.1 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.1 0.095 0.02"/></geometry>
    </collision>
  </link>

  <link name="right_sole"/>
  <joint name="right_sole_fixed" type="fixed">
    <parent link="right_foot"/>
    <child link="right_sole"/>
    <origin xyz="0 0 -0.07" rpy="0 0 0"/>
  </joint>

  <joint name="torso_pitch" type="revolute">
    <parent link="pelvis"/>
    <child link="torso"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="1" effort="150" velocity="6"/>
  </joint>

  <link name="torso">
    <!-- box 0.18 x 0.26 x 0.36, 12.8 kg -->
    <inertial>
      <origin xyz="0 0 0.19" rpy="0 0 0"/>
      <mass value="12.8"/>
      <inertia ixx="0.210346666667" ixy="0" ixz="0" iyy="0.1728" iyz="0" izz="0.106666666667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.19" rpy="0 0 0"/>
      <geometry><box size="0.18 0.26 0.36"/></geometry>
      <material name="shell"/>
    </visual>
    <collision name="torso">
      <origin xyz="0 0 0.19" rpy="0 0 0"/>
      <geometry><box size="0.18 0.26 0.36"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.41" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
      <material name="drive"/>
    </visual>
  </link>

  <joint name="head_fixed" type="fixed">
    <parent link="torso"/>
    <child link="head"/>
    <origin xyz="0 0 0.53" rpy="0 0 0"/>
  </joint>

  <link name="head">
    <!-- sphere r 0.10, 4 kg -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.016" ixy="0" ixz="0" iyy="0.016" iyz="0" izz="0.016"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.1"/></geometry>
      <material name="shell"/>
    </visual>
    <collision name="head">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.1"/></geometry>
    </collision>
  </link>

  <joint name="left_shoulder_pitch" type="revolute">
    <parent link="torso"/>
    <child link="left_shoulder_link"/>
    <origin xyz="0 0.2 0.32" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="1" effort="40" velocity="6"/>
  </joint>

  <link name="left_shoulder_link">
    <!-- cylinder r 0.04, length 0.06, along y, 0.4 kg -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.00028" ixy="0" ixz="0" iyy="0.00032" iyz="0" izz="0.00028"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.04" length="0.06"/></geometry>
      <material name="drive"/>
    </visual>
  </link>

  <joint name="left_shoulder_roll" type="revolute">
    <parent link="left_shoulder_link"/>
    <child link="left_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="2.5" effort="40" velocity="6"/>
  </joint>

  <link name="left_upper_arm">
    <!-- cylinder r 0.04, length 0.28, along z, 1.5 kg -->
    <inertial>
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0104" ixy="0" ixz="0" iyy="0.0104" iyz="0" izz="0.0012"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.28"/></geometry>
      <material name="shell"/>
    </visual>
    <collision name="left_upper_arm">
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.28"/></geometry>
    </collision>
  </link>

  <joint name="left_elbow" type="revolute">
    <parent link="left_upper_arm"/>
    <child link="left_forearm"/>
    <origin xyz="0 0 -0.28" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="0.05" effort="30" velocity="6"/>
  </joint>

  <link name="left_forearm">
    <!-- cylinder r 0.035, length 0.30, along z, 1.1 kg -->
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.008586875" ixy="0" ixz="0" iyy="0.008586875" iyz="0" izz="0.00067375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.3"/></geometry>
      <material name="shell"/>
    </visual>
    <collision name="left_forearm">
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.3"/></geometry>
    </collision>
  </link>

  <joint name="right_shoulder_pitch" type="revolute">
    <parent link="torso"/>
    <child link="right_shoulder_link"/>
    <origin xyz="0 -0.2 0.32" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="1" effort="40" velocity="6"/>
  </joint>

  <link name="right_shoulder_link">
    <!-- cylinder r 0.04, length 0.06, along y, 0.4 kg -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.00028" ixy="0" ixz="0" iyy="0.00032" iyz="0" izz="0.00028"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.04" length="0.06"/></geometry>
      <material name="drive"/>
    </visual>
  </link>

  <joint name="right_shoulder_roll" type="revolute">
    <parent link="right_shoulder_link"/>
    <child link="right_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.5" upper="0.3" effort="40" velocity="6"/>
  </joint>

  <link name="right_upper_arm">
    <!-- cylinder r 0.04, length 0.28, along z, 1.5 kg -->
    <inertial>
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0104" ixy="0" ixz="0" iyy="0.0104" iyz="0" izz="0.0012"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.28"/></geometry>
      <material name="shell"/>
    </visual>
    <collision name="right_upper_arm">
      <origin xyz="0 0 -0.14" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.28"/></geometry>
    </collision>
  </link>

  <joint name="right_elbow" type="revolute">
    <parent link="right_upper_arm"/>
    <child link="right_forearm"/>
    <origin xyz="0 0 -0.28" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="0.05" effort="30" velocity="6"/>
  </joint>

  <link name="right_forearm">
    <!-- cylinder r 0.035, length 0.30, along z, 1.1 kg -->
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.008586875" ixy="0" ixz="0" iyy="0.008586875" iyz="0" izz="0.00067375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.3"/></geometry>
      <material name="shell"/>
    </visual>
    <collision name="right_forearm">
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.3"/></geometry>
    </collision>
  </link>
</robot>
