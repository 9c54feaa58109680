<!--
  IRIS: a 3D-printed 6-DOF cinema robot arm with a wrist camera, written for lerobot-iris from the facts in
  shared/reference/iris_facts.md (section 1 and 3). See MODEL_CARD.md beside this file for what is measured, what is
  chosen and why.

  Kinematic tree: body positions, orientations, joint axes, limits, damping, armature and friction loss are exactly
  those tabled in iris_facts.md. Link geometry is built from primitives sized to the real links. Masses are the
  reference's (they sum to the stated 4.28 kg moving mass); centres of mass and inertias are ours, computed from solid
  primitives (MODEL_CARD.md lists them).

  Actuators are in output-shaft units (N·m after the 6.33:1 gearbox). motor1-4 drive joint1-4 directly; motor5 and
  motor6 drive the differential wrist through two fixed tendons, so the length of each tendon is exactly what that
  motor's output shaft turns:  m5 = -pitch - roll,  m6 = pitch - roll  (pitch = joint5, roll = joint6; the inverse of
  pitch = -(m5 - m6)/2, roll = -(m5 + m6)/2, the reference's convention without its +pi offset, so home reads zero).
-->
<mujoco model="iris">
  <compiler angle="degree" eulerseq="xyz" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="iris">
      <joint axis="0 0 1" armature="0.01" frictionloss="0.2"/>
      <!-- GO-M8010-6 peak torque at the output shaft. -->
      <motor ctrlrange="-23.7 23.7"/>
      <default class="visual">
        <geom type="capsule" contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <!-- Collision geoms sit in group 3 (hidden by default) and are a few millimetres fatter than the visuals. -->
        <geom type="capsule" group="3" density="0" rgba="0.9 0.3 0.3 0.4"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="printed_white" rgba="0.92 0.92 0.90 1" specular="0.3" shininess="0.3"/>
    <material name="printed_orange" rgba="0.95 0.45 0.10 1" specular="0.3" shininess="0.3"/>
    <material name="motor_black" rgba="0.12 0.12 0.13 1" specular="0.5" shininess="0.5"/>
    <material name="aluminium" rgba="0.65 0.67 0.70 1" specular="0.6" shininess="0.6"/>
    <material name="realsense_grey" rgba="0.25 0.26 0.28 1" specular="0.4"/>
    <material name="lens_glass" rgba="0.02 0.02 0.05 1" specular="0.9" shininess="0.9"/>
  </asset>

  <worldbody>
    <body name="base" childclass="iris">
      <!-- Pedestal from the floor up to the joint1 frame (0.2487 m). -->
      <geom class="visual" type="cylinder" pos="0 0 0.005" size="0.11 0.005" material="aluminium"/>
      <geom class="visual" type="cylinder" pos="0 0 0.12" size="0.055 0.115" material="printed_white"/>
      <geom class="visual" type="cylinder" pos="0 0 0.22" size="0.05 0.028" material="motor_black"/>
      <geom name="base_collision" class="collision" type="cylinder" pos="0 0 0.124" size="0.06 0.124"/>

      <body name="shoulder" pos="0 0 0.2487">
        <inertial pos="0.005 0 0.045" mass="0.55" diaginertia="0.0008 0.0008 0.0007"/>
        <joint name="joint1" range="-170 170" damping="4.5"/>
        <!-- Yoke carrying the joint2 motor, whose axis is the shoulder's x axis. -->
        <geom class="visual" type="cylinder" pos="0 0 0.012" size="0.05 0.012" material="printed_orange"/>
        <geom class="visual" type="box" pos="0 0 0.04" size="0.03 0.04 0.03" material="printed_orange"/>
        <geom class="visual" type="cylinder" pos="0.0218 0 0.059" euler="0 90 0" size="0.048 0.025"
              material="motor_black"/>
        <geom name="shoulder_collision" class="collision" type="cylinder" pos="0.012 0 0.045" euler="0 90 0"
              size="0.055 0.045"/>

        <body name="arm_link1" pos="0.0218 0 0.059" euler="0 90 180">
          <inertial pos="0.12 0 -0.011" mass="0.55" diaginertia="0.00044 0.0043 0.0043"/>
          <joint name="joint2" range="-170 170" damping="4.5"/>
          <!-- Upper arm, J2 -> J3 (0.299774 m); the joint3 motor and its HTD-5M belt ride inside it. -->
          <geom class="visual" fromto="0.03 0 -0.011 0.27 0 -0.011" size="0.032" material="printed_white"/>
          <geom class="visual" type="cylinder" pos="0.07 0 -0.011" size="0.045 0.03" material="motor_black"/>
          <geom name="arm_link1_collision" class="collision" fromto="0.03 0 -0.011 0.24 0 -0.011" size="0.036"/>

          <body name="elbow" pos="0.299774 0 -0.0218">
            <inertial pos="0.01 0 0" mass="0.55" diaginertia="0.00057 0.00057 0.00056"/>
            <joint name="joint3" range="-150 150" damping="2.5"/>
            <!-- Elbow hub on the joint3 axis; it carries the joint4 (forearm roll) motor. -->
            <geom class="visual" type="cylinder" size="0.045 0.035" material="printed_orange"/>
            <geom class="visual" type="cylinder" pos="0.012 0 0" euler="0 90 0" size="0.04 0.012"
                  material="motor_black"/>
            <geom name="elbow_collision" class="collision" type="cylinder" size="0.048 0.037"/>

            <body name="arm_link2" pos="0.02 0 0" euler="0 90 0">
              <inertial pos="0 0 0.15" mass="1.1" diaginertia="0.0088 0.0088 0.0011"/>
              <joint name="joint4" range="-180 180" damping="2.0"/>
              <!-- Forearm, J3 -> J5 along its own z axis; the two wrist motors sit in it. -->
              <geom class="visual" fromto="0 0 0.03 0 0 0.28" size="0.03" material="printed_white"/>
              <geom class="visual" type="cylinder" pos="0 0 0.2" size="0.042 0.04" material="motor_black"/>
              <geom name="arm_link2_collision" class="collision" fromto="0 0 0.075 0 0 0.28" size="0.043"/>

              <body name="wrist1" pos="0 0 0.315" euler="0 -90 0">
                <inertial pos="0.02 0 0" mass="0.02" diaginertia="0.0000072 0.0000072 0.0000072"/>
                <joint name="joint5" range="-100 100" damping="2.0"/>
                <!-- Differential bevel housing on the pitch axis. -->
                <geom class="visual" type="cylinder" size="0.03 0.035" material="printed_orange"/>
                <geom class="visual" fromto="0 0 0 0.03 0 0" size="0.02" material="printed_orange"/>
                <geom name="wrist1_collision" class="collision" type="cylinder" size="0.032 0.037"/>

                <body name="wrist2" pos="0.042824 0 0" euler="0 90 180">
                  <inertial pos="0 0 0" mass="0.01" diaginertia="0.0000036 0.0000036 0.0000036"/>
                  <joint name="joint6" range="-360 360" damping="2.0"/>
                  <geom class="visual" type="cylinder" pos="0 0 -0.004" size="0.028 0.004" material="aluminium"/>

                  <body name="ee_mount">
                    <!-- Camera + mount payload: 1.5 kg, a 14 x 9 x 8 cm solid block on the tool axis. -->
                    <inertial pos="0 0 0.04" mass="1.5" diaginertia="0.0018 0.0033 0.0035"/>
                    <site name="ee" size="0.005" rgba="1 0 0 1" group="4"/>
                    <geom class="visual" type="box" pos="0 0 0.004" size="0.05 0.02 0.004" material="aluminium"/>
                    <!-- Intel RealSense D435: 90 x 25 x 25 mm, lens face toward +z (the tool axis). -->
                    <body name="d435" pos="0 0 0.0205">
                      <geom class="visual" type="box" size="0.045 0.0125 0.0125" material="realsense_grey"/>
                      <geom class="visual" type="cylinder" pos="0.0325 0 0.0125" size="0.006 0.0008"
                            material="lens_glass"/>
                      <geom class="visual" type="cylinder" pos="0.015 0 0.0125" size="0.006 0.0008"
                            material="lens_glass"/>
                      <geom class="visual" type="cylinder" pos="-0.0175 0 0.0125" size="0.006 0.0008"
                            material="lens_glass"/>
                      <geom class="visual" type="cylinder" pos="-0.0325 0 0.0125" size="0.006 0.0008"
                            material="lens_glass"/>
                      <geom name="d435_collision" class="collision" type="box" size="0.052 0.025 0.02"/>
                      <!--
                        The wrist camera: the one statement of the camera mount. It sits on the D435's colour lens
                        (x = +15 mm on the module, on its front face), looks along the tool axis (+z of ee_mount;
                        an MJCF camera looks along its own -z, hence the 180 degree turn about x), image x along the
                        module's long side. Field of view: D435 colour, 69 x 42 degrees; sensorsize/focal give that
                        frustum at any square resolution, which reproduces the real pipeline's squash of 640x480 to
                        224x224.
                      -->
                      <camera name="wrist" pos="0.015 0 0.0125" euler="180 0 0" focal="1 1"
                              sensorsize="1.374799 0.767754" resolution="224 224"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- Adjacent links touch at their joints by design. -->
    <exclude body1="base" body2="shoulder"/>
    <exclude body1="shoulder" body2="arm_link1"/>
    <exclude body1="arm_link1" body2="elbow"/>
    <exclude body1="elbow" body2="arm_link2"/>
    <exclude body1="arm_link2" body2="wrist1"/>
    <exclude body1="wrist1" body2="wrist2"/>
    <exclude body1="wrist1" body2="ee_mount"/>
    <exclude body1="wrist1" body2="d435"/>
    <exclude body1="arm_link2" body2="d435"/>
  </contact>

  <tendon>
    <!-- The differential wrist: each tendon's length is one wrist motor's output-shaft angle. -->
    <fixed name="wrist_motor5">
      <joint joint="joint5" coef="-1"/>
      <joint joint="joint6" coef="-1"/>
    </fixed>
    <fixed name="wrist_motor6">
      <joint joint="joint5" coef="1"/>
      <joint joint="joint6" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <motor class="iris" name="motor1" joint="joint1"/>
    <motor class="iris" name="motor2" joint="joint2"/>
    <motor class="iris" name="motor3" joint="joint3"/>
    <motor class="iris" name="motor4" joint="joint4"/>
    <motor class="iris" name="motor5" tendon="wrist_motor5"/>
    <motor class="iris" name="motor6" tendon="wrist_motor6"/>
  </actuator>

  <keyframe>
    <!-- Upright, the calibration (homing) pose. -->
    <key name="home" qpos="0 0 0 0 0 0"/>
    <!-- Facing +x, camera about 0.66 m up looking down at the table centre (where scene.xml puts the cup):
         (-90, 15, -85, 0, -60, 0) degrees. -->
    <key name="ready" qpos="-1.570796 0.261799 -1.483530 0 -1.047198 0"/>
  </keyframe>
</mujoco>
