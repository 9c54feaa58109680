<!--
  The IRIS tabletop set: the robot (iris.xml) on the floor, a table in front of it (+x) and a coffee cup with a
  handle on the table, the subject of the paper's push-in shots. Lights cast no shadows: shadow maps make CPU (Mesa)
  rendering about 15x slower, and the wrist camera renders every control step.

  The cup is a mocap body so that a task can place it (position and yaw) without a free joint; it still collides.
  Table: top surface at z = 0.30 m, spanning x 0.30..0.95 m, y -0.45..0.45 m.
-->
<mujoco model="iris scene">
  <include file="iris.xml"/>

  <statistic center="0.45 0 0.45" extent="1.1"/>

  <visual>
    <headlight diffuse="0.45 0.45 0.45" ambient="0.25 0.25 0.25" specular="0 0 0"/>
    <quality shadowsize="0"/>
    <global azimuth="150" elevation="-25" offwidth="640" offheight="480"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.55 0.62 0.70" rgb2="0.15 0.17 0.20" width="256" height="256"/>
    <texture name="floor_tiles" type="2d" builtin="checker" rgb1="0.36 0.34 0.31" rgb2="0.28 0.27 0.25"
             width="256" height="256" mark="edge" markrgb="0.2 0.2 0.2"/>
    <material name="floor" texture="floor_tiles" texrepeat="6 6"/>
    <texture name="table_grain" type="2d" builtin="checker" rgb1="0.55 0.40 0.26" rgb2="0.50 0.36 0.23"
             width="512" height="512" mark="random" random="0.08" markrgb="0.42 0.30 0.19"/>
    <material name="table_top" texture="table_grain" texrepeat="3 4" specular="0.2"/>
    <material name="table_leg" rgba="0.25 0.2 0.16 1"/>
    <texture name="backdrop_pattern" type="2d" builtin="checker" rgb1="0.30 0.45 0.55" rgb2="0.75 0.78 0.72"
             width="256" height="256"/>
    <material name="backdrop" texture="backdrop_pattern" texrepeat="8 4"/>
    <material name="cup_ceramic" rgba="0.80 0.12 0.10 1" specular="0.6" shininess="0.7"/>
    <material name="coffee" rgba="0.18 0.09 0.04 1" specular="0.8" shininess="0.9"/>
    <material name="placemat" rgba="0.90 0.85 0.30 1"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.4 -1.0 2.0" dir="0.1 0.5 -1" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <light name="fill" pos="-0.8 0.8 1.8" dir="0.5 -0.3 -1" diffuse="0.3 0.3 0.32" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor"/>
    <geom name="backdrop" type="box" pos="1.6 0 1.0" size="0.02 2.0 1.0" material="backdrop" contype="0"
          conaffinity="0"/>

    <body name="table" pos="0.625 0 0">
      <geom name="table_top" type="box" pos="0 0 0.285" size="0.325 0.45 0.015" material="table_top"/>
      <geom name="table_leg1" type="box" pos="0.29 0.41 0.135" size="0.02 0.02 0.135" material="table_leg"/>
      <geom name="table_leg2" type="box" pos="0.29 -0.41 0.135" size="0.02 0.02 0.135" material="table_leg"/>
      <geom name="table_leg3" type="box" pos="-0.29 0.41 0.135" size="0.02 0.02 0.135" material="table_leg"/>
      <geom name="table_leg4" type="box" pos="-0.29 -0.41 0.135" size="0.02 0.02 0.135" material="table_leg"/>
      <geom name="placemat" type="box" pos="0.05 0 0.3005" size="0.16 0.22 0.0005" material="placemat"
            contype="0" conaffinity="0"/>
    </body>

    <!-- A coffee cup: 8 cm across, 9.5 cm tall, handle toward its local +x. Origin on the table surface. -->
    <body name="cup" mocap="true" pos="0.65 0 0.30">
      <site name="cup_center" pos="0 0 0.0475" size="0.005" group="4"/>
      <geom name="cup_body" type="cylinder" pos="0 0 0.0475" size="0.04 0.0475" material="cup_ceramic"/>
      <geom name="cup_coffee" type="cylinder" pos="0 0 0.0951" size="0.036 0.0003" material="coffee"
            contype="0" conaffinity="0"/>
      <geom name="cup_handle_top" type="capsule" fromto="0.038 0 0.075 0.062 0 0.072" size="0.007"
            material="cup_ceramic"/>
      <geom name="cup_handle_side" type="capsule" fromto="0.062 0 0.072 0.062 0 0.030" size="0.007"
            material="cup_ceramic"/>
      <geom name="cup_handle_bottom" type="capsule" fromto="0.062 0 0.030 0.038 0 0.025" size="0.007"
            material="cup_ceramic"/>
    </body>

    <camera name="overview" pos="1.55 -1.35 1.15" xyaxes="0.66 0.75 0 -0.33 0.29 0.9"/>
  </worldbody>
</mujoco>
