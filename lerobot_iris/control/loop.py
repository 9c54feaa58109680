"""One tick of IRIS's joint-impedance command loop, free of I/O: shared by the real robot's 200 Hz thread and the
simulator, so the simulated arm is commanded exactly like the real one.

Per tick: the watchdog picks the mode from the age of the last target; ACTIVE shapes the target (low-pass + ramp, in
motor space) into a setpoint sent with the impedance gains; HOLD keeps the last setpoint with the same gains; PASSIVE
sends zero gains. Entering ACTIVE from PASSIVE restarts the shaper at the measured positions (a bumpless start: the
setpoint equals where the arm is). Entering ACTIVE from HOLD keeps the held setpoint, which is what the arm is already
being pulled to (the filter was brought to rest there on entering HOLD), so the torque does not jump either.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_iris.control import defaults
from lerobot_iris.control.shaping import CommandShaper, ShapingParams
from lerobot_iris.control.watchdog import ControlMode, Watchdog
from lerobot_iris.control.wrist import joints_to_motors


@dataclass(frozen=True)
class MotorCommand:
    """What to send to the six motors this tick, in calibrated motor space (output side)."""

    mode: ControlMode
    position: np.ndarray  # setpoint, rad
    kp: np.ndarray  # N·m/rad
    kd: np.ndarray  # N·m·s/rad


class ImpedanceCommandLoop:
    def __init__(
        self,
        kp: tuple[float, ...] = defaults.KP,
        kd: tuple[float, ...] = defaults.KD,
        shaping: ShapingParams | None = None,
        watchdog: Watchdog | None = None,
        teach_damping: tuple[float, ...] | None = None,
    ):
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        self.shaper = CommandShaper(shaping)
        self.watchdog = watchdog or Watchdog()
        # In PASSIVE, optional light damping (kd only, no stiffness): hand-guiding with a little resistance.
        self.passive_kd = np.zeros(6) if teach_damping is None else np.asarray(teach_damping, dtype=float)
        self.mode = ControlMode.PASSIVE
        self._target_motor: np.ndarray | None = None
        self._last_command_time: float | None = None
        self._forced_hold = False

    def set_target(self, q_joint: np.ndarray, now: float) -> None:
        """A new joint-space target (already validated and clipped), stamped with the time it arrived."""
        self._target_motor = joints_to_motors(q_joint)
        self._last_command_time = now
        self._forced_hold = False

    @property
    def target_motor(self) -> np.ndarray | None:
        """The last target in motor space, None until one arrives or after :meth:`release`."""
        return self._target_motor

    def hold(self) -> None:
        """Stop where the setpoint is now and hold it stiff until the next target (e.g. before a disconnect)."""
        self._forced_hold = True

    def release(self) -> None:
        """Forget the target: the watchdog sees 'never commanded' and the loop goes PASSIVE on the next tick."""
        self._target_motor = None
        self._last_command_time = None
        self._forced_hold = False

    def tick(self, now: float, measured_motor: np.ndarray) -> MotorCommand:
        mode = self.watchdog.mode(now, self._last_command_time)
        if self._forced_hold and mode is ControlMode.ACTIVE:
            mode = ControlMode.HOLD
        if mode is ControlMode.ACTIVE:
            if self.mode is ControlMode.PASSIVE or self.shaper.setpoint is None:
                self.shaper.reset(measured_motor)
            setpoint = self.shaper.step(self._target_motor)
            command = MotorCommand(mode, setpoint, self.kp, self.kd)
        elif mode is ControlMode.HOLD and self.shaper.setpoint is not None:
            if self.mode is ControlMode.ACTIVE:
                self.shaper.settle()
            command = MotorCommand(mode, self.shaper.setpoint.copy(), self.kp, self.kd)
        else:
            mode = ControlMode.PASSIVE
            command = MotorCommand(mode, np.asarray(measured_motor, dtype=float).copy(), np.zeros(6), self.passive_kd)
        self.mode = mode
        return command
