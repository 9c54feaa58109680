"""Shim so that LeRobot's plugin discovery, which imports the distribution `lerobot_robot_iris` by name, loads IRIS."""

import lerobot_iris  # noqa: F401
