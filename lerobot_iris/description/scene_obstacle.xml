<!--
  The IRIS tabletop set of scene.xml plus the obstacle of the paper's second shot task ("push-in with obstacle
  avoidance"): a box of 10 x 25 x 25 cm (iris_facts.md §2: 10 cm along its local x, 25 cm along y, 25 cm tall).

  It lies on one of its 25 x 25 cm faces (the geom is turned 90 degrees about y, so its 10 cm side is vertical; why:
  lerobot_iris/envs/tasks.py, PUSH_IN_OBSTACLE). It is a mocap body so that the task can place it on the table across
  the straight path between the start and the goal camera poses, turned about the vertical. Its origin is the box
  centre; on the table top (z = 0.30 m) that is z = 0.35 m. A bold two-colour pattern makes it unmistakable in the
  wrist images.
-->
<mujoco model="iris scene with obstacle">
  <include file="scene.xml"/>

  <asset>
    <texture name="obstacle_pattern" type="2d" builtin="checker" rgb1="0.12 0.32 0.62" rgb2="0.88 0.88 0.84"
             width="128" height="128"/>
    <material name="obstacle" texture="obstacle_pattern" texrepeat="2 2" specular="0.1"/>
  </asset>

  <worldbody>
    <body name="obstacle" mocap="true" pos="0.45 0 0.35">
      <geom name="obstacle" type="box" size="0.05 0.125 0.125" euler="0 90 0" material="obstacle"/>
    </body>
  </worldbody>
</mujoco>
