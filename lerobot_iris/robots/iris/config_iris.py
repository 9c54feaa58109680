"""Configuration of the IRIS arm as a LeRobot robot (``--robot.type=iris``).

Every default comes from :mod:`lerobot_iris.control.defaults` (the reference hardware node's numbers, with sources) or
from the MJCF (joint limits). Gains are output-shaft side: the reference's rotor gains times 6.33² (kp 8 -> 320.6
N·m/rad). Importing this module is cheap: it imports no serial, camera or MuJoCo code.

The wrist camera: IRIS carries an Intel RealSense D435. Its colour stream is configured like any LeRobot camera, e.g.

    --robot.cameras='{wrist: {type: intelrealsense, serial_number_or_name: "123456789",
                              width: 640, height: 480, fps: 30}}'

(install the ``realsense`` extra for ``pyrealsense2``), or any OpenCV camera
(``{wrist: {type: opencv, index_or_path: /dev/video0, width: 640, height: 480, fps: 30}}``). Frames are resized to
``image_size`` (224 × 224 by default, the paper's squash of 640 × 480) so that datasets from the real arm and from the
simulator have the same image shape.

The goal image: a goal-conditioned policy (``act_goal_cvae``, ``vanilla_bc``) needs the shot's final framing as
``observation.images.goal``. ``--robot.goal_image=goal.png`` (e.g. the last wrist frame of a demonstration, written by
``iris-goal-frame``) makes the robot return that picture, resized like the camera frames, as the ``goal`` image of
every observation, so that ``lerobot-rollout`` passes it to the policy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot.cameras import CameraConfig
from lerobot.robots.config import RobotConfig

from lerobot_iris.control import defaults
from lerobot_iris.features import GOAL_CAMERA_KEY


def d435_wrist_camera(serial_number_or_name: str, fps: int = 30) -> dict[str, CameraConfig]:
    """The ``cameras`` entry of a D435 on the wrist: colour 640 × 480 at 30 fps (the paper's recording settings)."""
    from lerobot.cameras.realsense import RealSenseCameraConfig

    return {"wrist": RealSenseCameraConfig(serial_number_or_name=serial_number_or_name, fps=fps, width=640, height=480)}


@RobotConfig.register_subclass("iris")
@dataclass
class IrisConfig(RobotConfig):
    # RS-485 adapter: a device (/dev/ttyUSB0 at 4 Mbaud, an FTDI FT232H/FT4232H or a CH343), a pty, or socket://.
    port: str = "/dev/ttyUSB0"
    # Bus id of the motor driving joint i (reference wiring: id i-1 drives joint i).
    motor_ids: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
    gear_ratio: float = defaults.GEAR_RATIO
    # +1 or -1 per motor: a motor mounted the other way round reads and drives mirrored.
    directions: tuple[int, ...] = (1, 1, 1, 1, 1, 1)
    crc_init: int = 0  # 0 for standalone GO-M8010-6; 0x2CBB for motors taken out of a Go2
    bus_timeout_s: float = 0.02
    bus_retries: int = 0

    # Joint-space impedance, output side (motor space for the wrist: what motors 5 and 6 see).
    kp: tuple[float, ...] = defaults.KP
    kd: tuple[float, ...] = defaults.KD
    control_rate_hz: float = defaults.CONTROL_RATE_HZ
    # Run the 200 Hz loop in its own process (it then owns the bus), so that LeRobot's work in the robot's process
    # (cameras, image writing, inference: all under one GIL) cannot delay its ticks. False: a thread of the caller.
    control_process: bool = True
    # Linux SCHED_FIFO priority (1-99) for the loop, used where the OS allows it (root, CAP_SYS_NICE or an rtprio
    # limit) and skipped with a log line where not; None never asks.
    realtime_priority: int | None = 50
    lowpass_alpha: float = defaults.LOWPASS_ALPHA
    velocity_limits: tuple[float, ...] = defaults.VELOCITY_LIMITS  # rad/s per motor
    # Joint limits: the MJCF's, shrunk by this margin (rad) on each side.
    joint_limit_margin: float = 0.02
    # LeRobot's per-step clamp, here against the measured position (rad); None disables it.
    max_relative_target: float | None = 0.5

    # Watchdog: no command for hold_after_s -> hold the last setpoint; for passive_after_s -> zero torque.
    hold_after_s: float = defaults.HOLD_AFTER_S
    passive_after_s: float = defaults.PASSIVE_AFTER_S

    # Faults: this many failed transactions in a row on one motor, or this temperature, make the arm safe.
    max_consecutive_failures: int = 5
    max_temperature_c: float = defaults.MAX_TEMPERATURE_C
    # Safe state after a fault: damping only (kp = 0), so the arm sinks slowly instead of dropping.
    safe_damping: tuple[float, ...] = defaults.SAFE_DAMPING  # N·m·s/rad at the output, per motor
    # disconnect(): hold the current setpoint, then release through damping only, then go passive. Park or support
    # the arm before disconnecting: passive motors do not carry it.
    disconnect_hold_s: float = 0.3
    disconnect_release_s: float = 1.0

    # Zero-torque teach mode (kinesthetic demonstrations): motors passive, with optional light damping.
    teach_mode: bool = False
    teach_damping: float = 0.0  # N·m·s/rad at the output; a little (0.2-0.5) steadies hand-guiding

    # Estimated joint torques as observation features (joint{i}.torque). Off by default: LeRobot 0.6.1's
    # ``lerobot-rollout`` feeds a policy only the ``.pos``/``.vel`` scalar features of a robot (rollout/context.py), so
    # a policy trained on a dataset recorded with torques (18-value state) could not be deployed by it. The default
    # 12-value state (positions, velocities) is also what the simulator records. Torques stay readable in code
    # (``Iris.control.snapshot().tau``) either way.
    observe_torque: bool = False

    cameras: dict[str, CameraConfig] = field(default_factory=dict)
    # Camera frames are resized to (height, width) before they are returned; None keeps the camera's size.
    image_size: tuple[int, int] | None = (224, 224)
    # A picture of the shot's goal framing (any file OpenCV reads), returned as the `goal` image of every observation
    # (see the module docstring). None: no goal image.
    goal_image: str | None = None

    def __post_init__(self):
        super().__post_init__()
        six = {"motor_ids": self.motor_ids, "directions": self.directions, "kp": self.kp, "kd": self.kd}
        six["velocity_limits"] = self.velocity_limits
        six["safe_damping"] = self.safe_damping
        for name, value in six.items():
            if len(value) != 6:
                raise ValueError(f"IrisConfig.{name} needs 6 values (one per joint), got {len(value)}: {value}")
        if any(d not in (1, -1) for d in self.directions):
            raise ValueError(f"IrisConfig.directions must be +1 or -1, got {self.directions}")
        if any(k < 0 for k in (*self.kp, *self.kd)) or any(v <= 0 for v in self.velocity_limits):
            raise ValueError("IrisConfig gains must be >= 0 and velocity limits > 0")
        if self.control_rate_hz <= 0 or not 0 < self.lowpass_alpha <= 1:
            raise ValueError(
                f"control_rate_hz must be > 0 and lowpass_alpha in (0, 1], got {self.control_rate_hz}, "
                f"{self.lowpass_alpha}"
            )
        if self.realtime_priority is not None and not 1 <= self.realtime_priority <= 99:
            raise ValueError(f"realtime_priority must be 1-99 (Linux SCHED_FIFO) or None, got {self.realtime_priority}")
        if self.goal_image is not None and not Path(self.goal_image).is_file():
            raise FileNotFoundError(f"IrisConfig.goal_image: no such file {self.goal_image!r}")
        if self.goal_image is not None and GOAL_CAMERA_KEY in self.cameras:
            raise ValueError(f"IrisConfig.goal_image: a camera is already named {GOAL_CAMERA_KEY!r}")
        if self.max_relative_target is not None and self.max_relative_target <= 0:
            raise ValueError(f"max_relative_target must be positive or None, got {self.max_relative_target}")
