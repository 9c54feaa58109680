"""The IRIS arm as a LeRobot ``Robot``: six GO-M8010-6 motors on one RS-485 bus and a wrist camera.

``send_action`` takes six absolute joint targets (rad), validates them, clips them to the joint limits and to
``max_relative_target`` around the measured position, and hands them to the 200 Hz control loop, which filters,
ramps and sends them as impedance commands (:mod:`.control_thread`; by default in a process of its own, see
:mod:`.controller`). ``get_observation`` returns calibrated joint positions, velocities and estimated torques (output
side, SI), the camera frames and, with ``goal_image``, the goal picture. Faults on the bus or in a motor make the arm
safe at once and are raised as :class:`~lerobot_iris.control.SafetyError` on the next call.
"""

from __future__ import annotations

import atexit
import logging
import weakref
from functools import cached_property
from typing import Any

import numpy as np
from lerobot.robots.robot import Robot
from lerobot.utils.decorators import check_if_already_connected, check_if_not_connected

from lerobot_iris.control import (
    CalibrationError,
    InvalidActionError,
    IrisCalibration,
    JointLimits,
    clip_relative,
    validate_target,
)
from lerobot_iris.features import GOAL_CAMERA_KEY, POSITION_KEYS, TORQUE_KEYS, VELOCITY_KEYS
from lerobot_iris.robots.iris import registry
from lerobot_iris.robots.iris.config_iris import IrisConfig
from lerobot_iris.robots.iris.controller import BusConnectionError, start_controller

logger = logging.getLogger(__name__)


class Iris(Robot):
    config_class = IrisConfig
    name = "iris"

    def __init__(self, config: IrisConfig):
        self.config = config
        self.iris_calibration: IrisCalibration | None = None
        self._calibration_error: CalibrationError | None = None
        super().__init__(config)  # loads the calibration file, through our _load_calibration, if it exists
        self.limits = JointLimits.from_model(margin=config.joint_limit_margin)
        from lerobot.cameras.utils import make_cameras_from_configs

        self.cameras = make_cameras_from_configs(config.cameras)
        self.goal_image = None if config.goal_image is None else self._load_goal_image(config.goal_image)
        self.control = None  # the 200 Hz controller (its own process by default), which owns the motor bus
        self._teach = config.teach_mode
        self._teach_damping = config.teach_damping

    # --------------------------------------------------------------------------------------- features
    @cached_property
    def observation_features(self) -> dict[str, type | tuple]:
        features: dict[str, type | tuple] = dict.fromkeys(self._scalar_keys, float)
        for name, cam in self.config.cameras.items():
            height, width = self.config.image_size or (cam.height, cam.width)
            features[name] = (height, width, 3)
        if self.goal_image is not None:
            features[GOAL_CAMERA_KEY] = self.goal_image.shape
        return features

    def _load_goal_image(self, path: str) -> np.ndarray:
        """The goal picture as an RGB uint8 (H, W, 3) frame, resized like the camera frames."""
        import cv2

        bgr = cv2.imread(path, cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"IrisConfig.goal_image: {path!r} is not an image OpenCV can read")
        return self._resize(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))

    @property
    def _scalar_keys(self) -> tuple[str, ...]:
        return POSITION_KEYS + VELOCITY_KEYS + (TORQUE_KEYS if self.config.observe_torque else ())

    @cached_property
    def action_features(self) -> dict[str, type]:
        return dict.fromkeys(POSITION_KEYS, float)

    # -------------------------------------------------------------------------------------- connection
    @property
    def is_connected(self) -> bool:
        return self.control is not None and all(cam.is_connected for cam in self.cameras.values())

    @property
    def is_calibrated(self) -> bool:
        return self.iris_calibration is not None

    @check_if_already_connected
    def connect(self, calibrate: bool = True) -> None:
        if not self.is_calibrated and self._calibration_error is not None:
            raise self._calibration_error  # a corrupt file: never guess, never silently recalibrate
        other = registry.robot_on(self.config.port)
        if other is not None and other is not self:
            # Two controllers on one bus would fight over the motors: refuse before opening the port.
            raise BusConnectionError(f"{self}: {other} is already connected on {self.config.port!r} in this process")
        if registry.teach_requested(self.config.port):
            self._teach, self._teach_damping = True, registry.teach_damping(self.config.port)
        # Never commanded yet: passive, and bumpless on the first action.
        self.control = start_controller(
            self.config, str(self), self.iris_calibration, (self._teach, self._teach_damping)
        )
        try:
            if not self.is_calibrated:
                if not calibrate:
                    logger.warning("%s connected without calibration: motors stay passive until calibrated", self)
                else:
                    self.calibrate()
            for cam in self.cameras.values():
                cam.connect()
            registry.register(self.config.port, self)
        except BaseException:
            self._shutdown()
            raise
        _live_robots.add(self)
        logger.info("%s connected on %s", self, self.config.port)

    # ------------------------------------------------------------------------------------- calibration
    def _load_calibration(self, fpath=None) -> None:
        """LeRobot's base class calls this when the file exists; IRIS's format is its own (offsets + gear + wrist)."""
        try:
            self.iris_calibration = IrisCalibration.load(
                fpath or self.calibration_fpath, expected_gear_ratio=self.config.gear_ratio
            )
        except CalibrationError as exc:
            hint = CalibrationError(
                f"{exc}. Fix or remove that file, then home the arm: lerobot-calibrate --robot.type=iris "
                f"--robot.port={self.config.port} --robot.id={self.id}"
            )
            self.iris_calibration, self._calibration_error = None, hint
        self.calibration = {}

    def _save_calibration(self, fpath=None) -> None:
        self.iris_calibration.save(fpath or self.calibration_fpath)

    def calibrate(self) -> None:
        """The paper's homing: place the arm fully upright, wrist pitch and roll at zero, then press Enter."""
        if self.control is None:
            raise CalibrationError(f"{self}: connect (with calibrate=False) before calibrating")
        self.control.set_teach(True, 0.0)  # motors limp so the arm can be placed by hand
        try:
            input(
                f"\nHoming {self}: place the arm fully upright (straight up), wrist pitch and camera roll at zero,"
                "\nthen press ENTER..."
            )
            self.calibrate_at_current_pose()
        finally:
            self.control.set_teach(self._teach, self._teach_damping)

    def calibrate_at_current_pose(self) -> IrisCalibration:
        """Non-interactive homing: the current pose becomes all-zero joints. Writes the calibration file."""
        if self.control is None:
            raise CalibrationError(f"{self}: connect before calibrating")
        raw = self.control.snapshot().raw_positions
        calibration = IrisCalibration.from_home_reading(raw, self.config.gear_ratio, tuple(self.config.directions))
        self.iris_calibration, self._calibration_error = calibration, None
        self._save_calibration()
        self.control.set_calibration(calibration)
        logger.info("%s calibrated; offsets %s written to %s", self, np.round(raw, 6).tolist(), self.calibration_fpath)
        return calibration

    def configure(self) -> None:
        """Nothing to write to the motors: GO-M8010-6 gains travel with every command."""

    # ----------------------------------------------------------------------------------------- teach mode
    def set_teach_mode(self, enabled: bool, damping: float | None = None) -> None:
        """Zero-torque (or lightly damped) hand-guiding: the arm ignores targets while on."""
        self._teach = enabled
        if damping is not None:
            self._teach_damping = damping
        if self.control is not None:
            self.control.set_teach(enabled, self._teach_damping)

    @property
    def teach_mode(self) -> bool:
        return self._teach

    # ----------------------------------------------------------------------------------- observe and act
    def _state(self):
        """One snapshot of the arm (one request to the control process), raising the fault it reports, if any."""
        state = self.control.snapshot()
        if state.fault is not None:
            raise state.fault
        return state

    def _joints(self, state) -> np.ndarray:
        if state.q is None:
            raise CalibrationError(f"{self} is not calibrated: run lerobot-calibrate --robot.type=iris first")
        return state.q

    def measured_joint_positions(self) -> np.ndarray:
        return self._joints(self._state())

    @check_if_not_connected
    def get_observation(self) -> dict[str, Any]:
        state = self._state()
        obs: dict[str, Any] = {}
        groups = [(POSITION_KEYS, self._joints(state)), (VELOCITY_KEYS, state.dq)]
        if self.config.observe_torque:
            groups.append((TORQUE_KEYS, state.tau))
        for keys, values in groups:
            obs.update({k: float(v) for k, v in zip(keys, values, strict=True)})
        for name, cam in self.cameras.items():
            obs[name] = self._resize(cam.read_latest())
        if self.goal_image is not None:
            obs[GOAL_CAMERA_KEY] = self.goal_image.copy()  # a copy per observation, as a camera gives a new frame
        return obs

    def _resize(self, frame: np.ndarray) -> np.ndarray:
        if self.config.image_size is None or frame.shape[:2] == tuple(self.config.image_size):
            return frame
        import cv2

        height, width = self.config.image_size
        return cv2.resize(frame, (width, height), interpolation=cv2.INTER_AREA)

    @check_if_not_connected
    def send_action(self, action: dict[str, Any]) -> dict[str, float]:
        state = self._state()
        missing = [k for k in POSITION_KEYS if k not in action]
        if missing:
            raise InvalidActionError(f"action lacks {missing}; IRIS expects absolute targets {list(POSITION_KEYS)}")
        target = validate_target([action[k] for k in POSITION_KEYS])
        measured = self._joints(state)
        if self._teach:
            return dict(zip(POSITION_KEYS, map(float, measured), strict=True))  # hand-guided: nothing is commanded
        commanded = self.limits.clip(clip_relative(self.limits.clip(target), measured, self.config.max_relative_target))
        if not np.allclose(commanded, target):
            logger.debug("%s clipped target %s to %s", self, target.round(4), commanded.round(4))
        self.control.set_target(commanded)
        return dict(zip(POSITION_KEYS, map(float, commanded), strict=True))

    # -------------------------------------------------------------------------------------------- stats
    def control_stats(self):
        """Tick period and duration statistics of the 200 Hz thread, plus overruns."""
        return self.control.stats() if self.control is not None else None

    # ------------------------------------------------------------------------------------------ teardown
    def disconnect(self) -> None:
        """Hold, release through damping, go passive, stop the thread, close the port, disconnect the cameras.

        Works after a fault and when partly connected; calling it twice is harmless.
        """
        if self.control is None:
            return
        self._shutdown(hold_s=self.config.disconnect_hold_s, release_s=self.config.disconnect_release_s)
        logger.info("%s disconnected", self)

    def _shutdown(self, hold_s: float = 0.0, release_s: float = 0.0) -> None:
        registry.unregister(self.config.port, self)
        _live_robots.discard(self)
        try:
            if self.control is not None:
                self.control.shutdown(hold_s=hold_s, release_s=release_s)
        finally:
            self.control = None
            for cam in self.cameras.values():
                if cam.is_connected:
                    cam.disconnect()


# Robots still connected when the interpreter exits (an uncaught exception, a Ctrl-C the caller did not handle) are
# disconnected here, so the motors are not left latched on their last command.
_live_robots: weakref.WeakSet[Iris] = weakref.WeakSet()


@atexit.register
def _disconnect_live_robots() -> None:
    for robot in list(_live_robots):
        try:
            robot.disconnect()
        except Exception:  # noqa: BLE001 - best effort at interpreter exit
            logger.exception("could not disconnect %s at exit", robot)
