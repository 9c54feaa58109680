"""Kinesthetic teaching of IRIS: the action is where the demonstrator's hand has put the arm."""

from __future__ import annotations

import time

from lerobot.teleoperators.teleoperator import Teleoperator
from lerobot.utils.decorators import check_if_already_connected, check_if_not_connected

from lerobot_iris.features import POSITION_KEYS
from lerobot_iris.robots.iris import registry
from lerobot_iris.teleoperators.iris_kinesthetic.config_iris_kinesthetic import IrisKinestheticConfig


class IrisKinesthetic(Teleoperator):
    config_class = IrisKinestheticConfig
    name = "iris_kinesthetic"

    def __init__(self, config: IrisKinestheticConfig):
        super().__init__(config)
        self.config = config
        self._connected = False

    @property
    def action_features(self) -> dict[str, type]:
        return dict.fromkeys(POSITION_KEYS, float)

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._connected

    @check_if_already_connected
    def connect(self, calibrate: bool = True) -> None:
        # The robot may not be connected yet: the request is kept and applied when it connects.
        registry.request_teach(self.config.port, self.config.damping)
        self._connected = True

    @property
    def is_calibrated(self) -> bool:
        return True  # the robot's calibration is the one that matters

    def calibrate(self) -> None:
        """Nothing to calibrate: the arm's own homing (lerobot-calibrate --robot.type=iris) defines the joints."""

    def configure(self) -> None:
        pass

    def _robot(self):
        deadline = time.monotonic() + self.config.robot_wait_s
        while (robot := registry.robot_on(self.config.port)) is None:
            if time.monotonic() > deadline:
                raise ConnectionError(
                    f"iris_kinesthetic: no IRIS robot connected on {self.config.port!r} in this process after "
                    f"{self.config.robot_wait_s} s; pass the same port as --robot.port"
                )
            time.sleep(0.01)
        if not robot.teach_mode:
            robot.set_teach_mode(True, self.config.damping)
        return robot

    @check_if_not_connected
    def get_action(self) -> dict[str, float]:
        q = self._robot().measured_joint_positions()
        return dict(zip(POSITION_KEYS, map(float, q), strict=True))

    def send_feedback(self, feedback: dict) -> None:
        pass  # a hand needs no feedback

    @check_if_not_connected
    def disconnect(self) -> None:
        registry.withdraw_teach(self.config.port)
        robot = registry.robot_on(self.config.port)
        if robot is not None and robot.teach_mode and not robot.config.teach_mode:
            robot.set_teach_mode(False)
        self._connected = False
