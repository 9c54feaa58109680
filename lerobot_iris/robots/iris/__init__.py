"""IRIS as a LeRobot robot: ``IrisConfig`` (``--robot.type=iris``) and ``Iris``."""

from lerobot_iris.robots.iris.config_iris import IrisConfig, d435_wrist_camera
from lerobot_iris.robots.iris.iris import Iris

__all__ = ["Iris", "IrisConfig", "d435_wrist_camera"]
