"""The feature names shared by the real robot, the simulator and the policies, so their datasets line up.

Per joint, the robot reports position and velocity (output side, SI); LeRobot concatenates these floats, in this
order, into ``observation.state`` (12 values). Estimated torques (``TORQUE_KEYS``) are an opt-in robot feature
(``--robot.observe_torque=true``): LeRobot 0.6.1's ``lerobot-rollout`` passes only ``.pos``/``.vel`` features to a
policy, so they are not part of the default state. The action is the six absolute joint targets. Policies read joint
positions as the first six entries of ``observation.state``.
"""

from lerobot_iris.description.paths import JOINT_NAMES

POSITION_KEYS = tuple(f"{j}.pos" for j in JOINT_NAMES)
VELOCITY_KEYS = tuple(f"{j}.vel" for j in JOINT_NAMES)
TORQUE_KEYS = tuple(f"{j}.torque" for j in JOINT_NAMES)
STATE_NAMES = POSITION_KEYS + VELOCITY_KEYS
ACTION_NAMES = POSITION_KEYS

WRIST_CAMERA_KEY = "wrist"
GOAL_CAMERA_KEY = "goal"  # the goal frame of goal-conditioned policies: the env's pixels["goal"], --robot.goal_image
OBS_STATE = "observation.state"
OBS_WRIST_IMAGE = "observation.images.wrist"
OBS_GOAL_IMAGE = "observation.images.goal"
