<mujoco model="zmp_balance_humanoid">
  <!--
  The zmp_balance humanoid (docs/humanoid.md): 50 kg, 1.70 m, rooted at the pelvis.
  REP 103 axes (x forward, y left, z up), SI units. At qpos0 the legs are straight,
  the arms hang, the soles lie on z = 0 and every body frame is parallel to the
  world's. Each body's inertia is that of the uniform solid named in its comment.
  Joint signs: pitch about +y, positive turns the child's lower end backward (hip
  extension, knee flexion, ankle toe-down, torso forward, shoulder backward, elbow
  extension); roll about +x and yaw about +z, positive towards +y (left).
  Robot geoms have contype 1, conaffinity 0: they touch a floor with MuJoCo's
  default 1/1 but never each other. No floor here: the simulator adds one.
  The URDF twin humanoid.urdf has the same bodies, joints and collision geoms.
  -->
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>

  <default>
    <default class="humanoid">
      <geom contype="1" conaffinity="0" material="shell"/>
      <site size="0.01" group="3"/>
      <default class="sole">
        <geom material="sole"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="1" material="drive"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="shell" rgba="0.75 0.77 0.8 1"/>
    <material name="drive" rgba="0.25 0.27 0.3 1"/>
    <material name="sole" rgba="0.1 0.1 0.1 1"/>
  </asset>

  <worldbody>
    <body name="pelvis" pos="0 0 0.99" childclass="humanoid">
      <!-- box 0.16 x 0.28 x 0.12, 7.2 kg -->
      <inertial pos="0 0 0" mass="7.2" diaginertia="0.05568 0.024 0.0624"/>
      <freejoint name="floating_base"/>
      <geom name="pelvis" type="box" size="0.08 0.14 0.06" pos="0 0 0"/>
      <body name="left_hip_yaw_link" pos="0 0.09 -0.07">
        <!-- cylinder r 0.05, length 0.05, along z, 0.6 kg -->
        <inertial pos="0 0 -0.025" mass="0.6" diaginertia="0.0005 0.0005 0.00075"/>
        <joint name="left_hip_yaw" axis="0 0 1" range="-0.5 0.8" actuatorfrcrange="-70 70" armature="0.1"/>
        <geom class="visual" type="cylinder" size="0.05 0.025" pos="0 0 -0.025"/>
        <body name="left_hip_roll_link" pos="0 0 -0.05">
          <!-- cylinder r 0.05, length 0.10, along x, 0.9 kg -->
          <inertial pos="0 0 0" mass="0.9" diaginertia="0.001125 0.0013125 0.0013125"/>
          <joint name="left_hip_roll" axis="1 0 0" range="-0.4 0.6" actuatorfrcrange="-120 120" armature="0.15"/>
          <geom class="visual" type="cylinder" size="0.05 0.05" pos="0 0 0" zaxis="1 0 0"/>
          <body name="left_thigh" pos="0 0 0">
            <!-- cylinder r 0.06, length 0.40, along z, 4.5 kg -->
            <inertial pos="0 0 -0.2" mass="4.5" diaginertia="0.06405 0.06405 0.0081"/>
            <joint name="left_hip_pitch" axis="0 1 0" range="-1.8 0.6" actuatorfrcrange="-180 180" armature="0.2"/>
            <geom name="left_thigh" type="cylinder" size="0.06 0.2" pos="0 0 -0.2"/>
            <body name="left_shank" pos="0 0 -0.4">
              <!-- cylinder r 0.05, length 0.40, along z, 2.7 kg -->
              <inertial pos="0 0 -0.2" mass="2.7" diaginertia="0.0376875 0.0376875 0.003375"/>
              <joint name="left_knee" axis="0 1 0" range="-0.1 2.3" actuatorfrcrange="-180 180" armature="0.2"/>
              <geom name="left_shank" type="cylinder" size="0.05 0.2" pos="0 0 -0.2"/>
              <body name="left_ankle_link" pos="0 0 -0.4">
                <!-- cube 0.06, 0.3 kg -->
                <inertial pos="0 0 0" mass="0.3" diaginertia="0.00018 0.00018 0.00018"/>
                <joint name="left_ankle_pitch" axis="0 1 0" range="-0.7 0.9" actuatorfrcrange="-100 100" armature="0.15"/>
                <geom class="visual" type="box" size="0.03 0.03 0.03" pos="0 0 0"/>
                <body name="left_foot" pos="0 0 0">
                  <!-- box 0.19 x 0.095 x 0.05, 1 kg -->
                  <inertial pos="0.055 0 -0.045" mass="1" diaginertia="0.000960416666667 0.00321666666667 0.00376041666667"/>
                  <joint name="left_ankle_roll" axis="1 0 0" range="-0.5 0.3" actuatorfrcrange="-50 50" armature="0.08"/>
                  <geom name="left_sole_heel" class="sole" type="box" size="0.04 0.0475 0.01" pos="0 0 -0.06"/>
                  <geom name="left_sole_toe" class="sole" type="box" size="0.05 0.0475 0.01" pos="0.1 0 -0.06"/>
                  <site name="left_sole" pos="0 0 -0.07"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="right_hip_yaw_link" pos="0 -0.09 -0.07">
        <!-- cylinder r 0.05, length 0.05, along z, 0.6 kg -->
        <inertial pos="0 0 -0.025" mass="0.6" diaginertia="0.0005 0.0005 0.00075"/>
        <joint name="right_hip_yaw" axis="0 0 1" range="-0.8 0.5" actuatorfrcrange="-70 70" armature="0.1"/>
        <geom class="visual" type="cylinder" size="0.05 0.025" pos="0 0 -0.025"/>
        <body name="right_hip_roll_link" pos="0 0 -0.05">
          <!-- cylinder r 0.05, length 0.10, along x, 0.9 kg -->
          <inertial pos="0 0 0" mass="0.9" diaginertia="0.001125 0.0013125 0.0013125"/>
          <joint name="right_hip_roll" axis="1 0 0" range="-0.6 0.4" actuatorfrcrange="-120 120" armature="0.15"/>
          <geom class="visual" type="cylinder" size="0.05 0.05" pos="0 0 0" zaxis="1 0 0"/>
          <body name="right_thigh" pos="0 0 0">
            <!-- cylinder r 0.06, length 0.40, along z, 4.5 kg -->
            <inertial pos="0 0 -0.2" mass="4.5" diaginertia="0.06405 0.06405 0.0081"/>
            <joint name="right_hip_pitch" axis="0 1 0" range="-1.8 0.6" actuatorfrcrange="-180 180" armature="0.2"/>
            <geom name="right_thigh" type="cylinder" size="0.06 0.2" pos="0 0 -0.2"/>
            <body name="right_shank" pos="0 0 -0.4">
              <!-- cylinder r 0.05, length 0.40, along z, 2.7 kg -->
              <inertial pos="0 0 -0.2" mass="2.7" diaginertia="0.0376875 0.0376875 0.003375"/>
              <joint name="right_knee" axis="0 1 0" range="-0.1 2.3" actuatorfrcrange="-180 180" armature="0.2"/>
              <geom name="right_shank" type="cylinder" size="0.05 0.2" pos="0 0 -0.2"/>
              <body name="right_ankle_link" pos="0 0 -0.4">
                <!-- cube 0.06, 0.3 kg -->
                <inertial pos="0 0 0" mass="0.3" diaginertia="0.00018 0.00018 0.00018"/>
                <joint name="right_ankle_pitch" axis="0 1 0" range="-0.7 0.9" actuatorfrcrange="-100 100" armature="0.15"/>
                <geom class="visual" type="box" size="0.03 0.03 0.03" pos="0 0 0"/>
                <body name="right_foot" pos="0 0 0">
                  <!-- box 0.19 x 0.095 x 0.05, 1 kg -->
                  <inertial pos="0.055 0 -0.045" mass="1" diaginertia="0.000960416666667 0.00321666666667 0.00376041666667"/>
                  <joint name="right_ankle_roll" axis="1 0 0" range="-0.3 0.5" actuatorfrcrange="-50 50" armature="0.08"/>
                  <geom name="right_sole_heel" class="sole" type="box" size="0.04 0.0475 0.01" pos="0 0 -0.06"/>
                  <geom name="right_sole_toe" class="sole" type="box" size="0.05 0.0475 0.01" pos="0.1 0 -0.06"/>
                  <site name="right_sole" pos="0 0 -0.07"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="torso" pos="0 0 0.08">
        <!-- box 0.18 x 0.26 x 0.36, 12.8 kg -->
        <inertial pos="0 0 0.19" mass="12.8" diaginertia="0.210346666667 0.1728 0.106666666667"/>
        <joint name="torso_pitch" axis="0 1 0" range="-0.5 1" actuatorfrcrange="-150 150" armature="0.2"/>
        <geom name="torso" type="box" size="0.09 0.13 0.18" pos="0 0 0.19"/>
        <geom class="visual" type="cylinder" size="0.04 0.04" pos="0 0 0.41"/>
        <body name="head" pos="0 0 0.53">
          <!-- sphere r 0.10, 4 kg -->
          <inertial pos="0 0 0" mass="4" diaginertia="0.016 0.016 0.016"/>
          <geom name="head" type="sphere" size="0.1" pos="0 0 0"/>
        </body>
        <body name="left_shoulder_link" pos="0 0.2 0.32">
          <!-- cylinder r 0.04, length 0.06, along y, 0.4 kg -->
          <inertial pos="0 0 0" mass="0.4" diaginertia="0.00028 0.00032 0.00028"/>
          <joint name="left_shoulder_pitch" axis="0 1 0" range="-3 1" actuatorfrcrange="-40 40" armature="0.05"/>
          <geom class="visual" type="cylinder" size="0.04 0.03" pos="0 0 0" zaxis="0 1 0"/>
          <body name="left_upper_arm" pos="0 0 0">
            <!-- cylinder r 0.04, length 0.28, along z, 1.5 kg -->
            <inertial pos="0 0 -0.14" mass="1.5" diaginertia="0.0104 0.0104 0.0012"/>
            <joint name="left_shoulder_roll" axis="1 0 0" range="-0.3 2.5" actuatorfrcrange="-40 40" armature="0.05"/>
            <geom name="left_upper_arm" type="cylinder" size="0.04 0.14" pos="0 0 -0.14"/>
            <body name="left_forearm" pos="0 0 -0.28">
              <!-- cylinder r 0.035, length 0.30, along z, 1.1 kg -->
              <inertial pos="0 0 -0.15" mass="1.1" diaginertia="0.008586875 0.008586875 0.00067375"/>
              <joint name="left_elbow" axis="0 1 0" range="-2.4 0.05" actuatorfrcrange="-30 30" armature="0.05"/>
              <geom name="left_forearm" type="cylinder" size="0.035 0.15" pos="0 0 -0.15"/>
            </body>
          </body>
        </body>
        <body name="right_shoulder_link" pos="0 -0.2 0.32">
          <!-- cylinder r 0.04, length 0.06, along y, 0.4 kg -->
          <inertial pos="0 0 0" mass="0.4" diaginertia="0.00028 0.00032 0.00028"/>
          <joint name="right_shoulder_pitch" axis="0 1 0" range="-3 1" actuatorfrcrange="-40 40" armature="0.05"/>
          <geom class="visual" type="cylinder" size="0.04 0.03" pos="0 0 0" zaxis="0 1 0"/>
          <body name="right_upper_arm" pos="0 0 0">
            <!-- cylinder r 0.04, length 0.28, along z, 1.5 kg -->
            <inertial pos="0 0 -0.14" mass="1.5" diaginertia="0.0104 0.0104 0.0012"/>
            <joint name="right_shoulder_roll" axis="1 0 0" range="-2.5 0.3" actuatorfrcrange="-40 40" armature="0.05"/>
            <geom name="right_upper_arm" type="cylinder" size="0.04 0.14" pos="0 0 -0.14"/>
            <body name="right_forearm" pos="0 0 -0.28">
              <!-- cylinder r 0.035, length 0.30, along z, 1.1 kg -->
              <inertial pos="0 0 -0.15" mass="1.1" diaginertia="0.008586875 0.008586875 0.00067375"/>
              <joint name="right_elbow" axis="0 1 0" range="-2.4 0.05" actuatorfrcrange="-30 30" armature="0.05"/>
              <geom name="right_forearm" type="cylinder" size="0.035 0.15" pos="0 0 -0.15"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- one torque motor per joint, ctrlrange = the drive's limit -->
  <actuator>
    <motor name="left_hip_yaw" joint="left_hip_yaw" ctrlrange="-70 70"/>
    <motor name="left_hip_roll" joint="left_hip_roll" ctrlrange="-120 120"/>
    <motor name="left_hip_pitch" joint="left_hip_pitch" ctrlrange="-180 180"/>
    <motor name="left_knee" joint="left_knee" ctrlrange="-180 180"/>
    <motor name="left_ankle_pitch" joint="left_ankle_pitch" ctrlrange="-100 100"/>
    <motor name="left_ankle_roll" joint="left_ankle_roll" ctrlrange="-50 50"/>
    <motor name="right_hip_yaw" joint="right_hip_yaw" ctrlrange="-70 70"/>
    <motor name="right_hip_roll" joint="right_hip_roll" ctrlrange="-120 120"/>
    <motor name="right_hip_pitch" joint="right_hip_pitch" ctrlrange="-180 180"/>
    <motor name="right_knee" joint="right_knee" ctrlrange="-180 180"/>
    <motor name="right_ankle_pitch" joint="right_ankle_pitch" ctrlrange="-100 100"/>
    <motor name="right_ankle_roll" joint="right_ankle_roll" ctrlrange="-50 50"/>
    <motor name="torso_pitch" joint="torso_pitch" ctrlrange="-150 150"/>
    <motor name="left_shoulder_pitch" joint="left_shoulder_pitch" ctrlrange="-40 40"/>
    <motor name="left_shoulder_roll" joint="left_shoulder_roll" ctrlrange="-40 40"/>
    <motor name="left_elbow" joint="left_elbow" ctrlrange="-30 30"/>
    <motor name="right_shoulder_pitch" joint="right_shoulder_pitch" ctrlrange="-40 40"/>
    <motor name="right_shoulder_roll" joint="right_shoulder_roll" ctrlrange="-40 40"/>
    <motor name="right_elbow" joint="right_elbow" ctrlrange="-30 30"/>
  </actuator>

  <!-- MuJoCo has no joint velocity limit: the drives' [rad/s],
       as the URDF's <limit velocity> -->
  <custom>
    <numeric name="velocity_limit/left_hip_yaw" data="10"/>
    <numeric name="velocity_limit/left_hip_roll" data="10"/>
    <numeric name="velocity_limit/left_hip_pitch" data="10"/>
    <numeric name="velocity_limit/left_knee" data="10"/>
    <numeric name="velocity_limit/left_ankle_pitch" data="10"/>
    <numeric name="velocity_limit/left_ankle_roll" data="10"/>
    <numeric name="velocity_limit/right_hip_yaw" data="10"/>
    <numeric name="velocity_limit/right_hip_roll" data="10"/>
    <numeric name="velocity_limit/right_hip_pitch" data="10"/>
    <numeric name="velocity_limit/right_knee" data="10"/>
    <numeric name="velocity_limit/right_ankle_pitch" data="10"/>
    <numeric name="velocity_limit/right_ankle_roll" data="10"/>
    <numeric name="velocity_limit/torso_pitch" data="6"/>
    <numeric name="velocity_limit/left_shoulder_pitch" data="6"/>
    <numeric name="velocity_limit/left_shoulder_roll" data="6"/>
    <numeric name="velocity_limit/left_elbow" data="6"/>
    <numeric name="velocity_limit/right_shoulder_pitch" data="6"/>
    <numeric name="velocity_limit/right_shoulder_roll" data="6"/>
    <numeric name="velocity_limit/right_elbow" data="6"/>
  </custom>

  <!-- knees bent 0.3 rad, hip and ankle pitch -0.15: pelvis level,
       feet flat, soles on z = 0 (docs/humanoid.md) -->
  <keyframe>
    <key name="stand" qpos="0 0 0.981016862349 1 0 0 0 0 0 -0.15 0.3 -0.15 0 0 0 -0.15 0.3 -0.15 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
