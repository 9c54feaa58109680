"""Cameras of the IRIS plugin that LeRobot does not ship: a synthetic test-pattern camera for runs without hardware.

Importing this package registers the configs only (``--robot.cameras='{wrist: {type: iris_pattern}}'``); the camera
classes import OpenCV when they are built.
"""

from lerobot_iris.cameras.config_pattern_camera import PatternCameraConfig

__all__ = ["PatternCameraConfig"]
