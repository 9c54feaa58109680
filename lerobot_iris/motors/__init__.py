"""Unitree GO-M8010-6 motors: the wire protocol, the RS-485 bus driver, and an emulator. Knows nothing of LeRobot.

Importing this package is light: the codec and value types load eagerly; the bus (pyserial) and the emulator load
on first use of their names, and MuJoCo only when an arm plant is built.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from lerobot_iris.motors.errors import (
    BusDisconnectedError,
    BusError,
    BusReplyError,
    BusTimeoutError,
    MotorFaultError,
)
from lerobot_iris.motors.protocol import (
    CommandFrame,
    CRCError,
    FeedbackFrame,
    FrameHeaderError,
    FrameLengthError,
    MotorError,
    MotorIdMismatchError,
    MotorStatus,
    ProtocolError,
    crc16_kermit,
    decode_command,
    decode_feedback,
    encode_command,
    encode_feedback,
)
from lerobot_iris.motors.state import LatencyStats, MotorCommand, MotorCounters, MotorResult, MotorState

if TYPE_CHECKING:
    from lerobot_iris.motors.bus import GO_M8010_GEAR_RATIO, GoM8010Bus, GoM8010BusConfig
    from lerobot_iris.motors.emulator import EmulatorConfig, FaultKind, MotorEmulator

_LAZY = {
    "GO_M8010_GEAR_RATIO": "lerobot_iris.motors.bus",
    "GoM8010Bus": "lerobot_iris.motors.bus",
    "GoM8010BusConfig": "lerobot_iris.motors.bus",
    "EmulatorConfig": "lerobot_iris.motors.emulator",
    "FaultKind": "lerobot_iris.motors.emulator",
    "MotorEmulator": "lerobot_iris.motors.emulator",
}

__all__ = [
    "GO_M8010_GEAR_RATIO",
    "BusDisconnectedError",
    "BusError",
    "BusReplyError",
    "BusTimeoutError",
    "CRCError",
    "CommandFrame",
    "EmulatorConfig",
    "FaultKind",
    "FeedbackFrame",
    "FrameHeaderError",
    "FrameLengthError",
    "GoM8010Bus",
    "GoM8010BusConfig",
    "LatencyStats",
    "MotorCommand",
    "MotorCounters",
    "MotorEmulator",
    "MotorError",
    "MotorFaultError",
    "MotorIdMismatchError",
    "MotorResult",
    "MotorState",
    "MotorStatus",
    "ProtocolError",
    "crc16_kermit",
    "decode_command",
    "decode_feedback",
    "encode_command",
    "encode_feedback",
]


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
