"""Configuration of kinesthetic teaching (``--teleop.type=iris_kinesthetic``): the demonstrator moves the arm by hand.

The paper records demonstrations by hand-guiding IRIS with its motors in zero-torque mode. This teleoperator opens
no port of its own: it puts the IRIS robot connected on ``port`` (the same value as ``--robot.port``) into teach mode
and reports the arm's measured joint positions as the action, so ``lerobot-record`` stores exactly the taught path.
"""

from dataclasses import dataclass

from lerobot.teleoperators.config import TeleoperatorConfig


@TeleoperatorConfig.register_subclass("iris_kinesthetic")
@dataclass
class IrisKinestheticConfig(TeleoperatorConfig):
    # The robot's --robot.port: which connected IRIS to teach.
    port: str = "/dev/ttyUSB0"
    # Light damping while hand-guiding (N·m·s/rad at the output); 0 = free, zero torque as in the paper.
    damping: float = 0.0
    # How long get_action() waits for the robot to connect (lerobot-record connects the teleoperator first).
    robot_wait_s: float = 10.0
