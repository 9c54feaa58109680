"""Where the IRIS model files live and the names that tie code to them. Importing this module is free."""

from pathlib import Path

DESCRIPTION_DIR = Path(__file__).resolve().parent
ROBOT_XML = DESCRIPTION_DIR / "iris.xml"
SCENE_XML = DESCRIPTION_DIR / "scene.xml"

# Joint order = kinematic chain order = motor order on the bus (motor id i-1 drives joint i, iris_facts.md §3).
JOINT_NAMES = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
# Torque actuators in output-shaft units; motor5/motor6 drive the differential wrist through tendons.
MOTOR_NAMES = ("motor1", "motor2", "motor3", "motor4", "motor5", "motor6")
WRIST_CAMERA = "wrist"
EE_SITE = "ee"
