"""The command watchdog: how stale the last command is decides whether the arm tracks, holds, or goes limp.

ACTIVE while the last command is younger than ``hold_after`` (0.25 s); HOLD (the last setpoint, held stiff) until
``passive_after`` (5 s); PASSIVE (kp = kd = 0, zero torque) after that or if never commanded, which is also the
zero-torque teach mode (iris_facts.md §3).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from lerobot_iris.control import defaults


class ControlMode(enum.Enum):
    ACTIVE = "active"
    HOLD = "hold"
    PASSIVE = "passive"


@dataclass(frozen=True)
class Watchdog:
    hold_after: float = defaults.HOLD_AFTER_S
    passive_after: float = defaults.PASSIVE_AFTER_S

    def __post_init__(self):
        if not 0 < self.hold_after < self.passive_after:
            raise ValueError(
                f"watchdog needs 0 < hold_after < passive_after, got {self.hold_after}, {self.passive_after}"
            )

    def mode(self, now: float, last_command_time: float | None) -> ControlMode:
        if last_command_time is None:
            return ControlMode.PASSIVE
        age = now - last_command_time
        if age < self.hold_after:
            return ControlMode.ACTIVE
        if age < self.passive_after:
            return ControlMode.HOLD
        return ControlMode.PASSIVE
