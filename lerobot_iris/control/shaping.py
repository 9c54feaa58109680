"""Command shaping of the 200 Hz loop, per motor: a first-order low-pass, then a velocity-limited ramp.

Every tick while active (iris_facts.md §3):   f <- (1 - α) f + α q_des;   c <- c + clip(f - c, ±v·dt)
and c is the impedance setpoint sent to the motor. Shaping runs in motor space (the two wrist motors' angles rather
than pitch and roll), because the velocity limits protect what the motors feel; the low-pass is linear, so filtering
in motor space is the same as filtering in joint space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_iris.control import defaults


@dataclass(frozen=True)
class ShapingParams:
    alpha: float = defaults.LOWPASS_ALPHA
    velocity_limits: tuple[float, ...] = defaults.VELOCITY_LIMITS  # rad/s per motor
    dt: float = 1.0 / defaults.CONTROL_RATE_HZ

    def __post_init__(self):
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"low-pass alpha must be in (0, 1], got {self.alpha}")
        if self.dt <= 0 or any(v <= 0 for v in self.velocity_limits):
            raise ValueError(f"dt and velocity limits must be positive, got {self.dt}, {self.velocity_limits}")


class CommandShaper:
    """Filter + ramp state for all motors. :meth:`reset` before use, to the measured positions (bumpless)."""

    def __init__(self, params: ShapingParams | None = None):
        self.params = params or ShapingParams()
        self._max_step = np.asarray(self.params.velocity_limits, dtype=float) * self.params.dt
        self.filtered: np.ndarray | None = None
        self.setpoint: np.ndarray | None = None

    def reset(self, measured: np.ndarray) -> None:
        self.filtered = np.array(measured, dtype=float)
        self.setpoint = np.array(measured, dtype=float)

    def settle(self) -> None:
        """Bring the filter to rest at the current setpoint (on HOLD): a later target starts from the held pose."""
        if self.setpoint is not None:
            self.filtered = self.setpoint.copy()

    def step(self, target: np.ndarray) -> np.ndarray:
        """Advance one tick toward ``target`` (motor space); returns the new setpoint (a copy)."""
        if self.setpoint is None:
            raise RuntimeError("CommandShaper.step() before reset(): the shaper must start from measured positions")
        alpha = self.params.alpha
        self.filtered = (1.0 - alpha) * self.filtered + alpha * np.asarray(target, dtype=float)
        self.setpoint = self.setpoint + np.clip(self.filtered - self.setpoint, -self._max_step, self._max_step)
        return self.setpoint.copy()
