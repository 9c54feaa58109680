"""Exceptions of the GO-M8010-6 bus driver (one failure domain: the bus), kept apart from pyserial.

Frame-level problems are :class:`~lerobot_iris.motors.protocol.ProtocolError` (raised by the pure codec); the driver
turns them into the transaction-level errors below, and keeps the frame error as ``cause`` for diagnosis.
"""

from __future__ import annotations

from lerobot_iris.motors.protocol import MotorError, ProtocolError

__all__ = [
    "BusDisconnectedError",
    "BusError",
    "BusReplyError",
    "BusTimeoutError",
    "MotorFaultError",
]


class BusError(Exception):
    """Base of every failure of a bus transaction. ``motor_id`` is None when the whole bus is concerned."""

    def __init__(self, message: str, motor_id: int | None = None) -> None:
        super().__init__(message)
        self.motor_id = motor_id


class BusTimeoutError(BusError):
    """No complete reply arrived within the timeout (silence, or a truncated frame)."""


class BusReplyError(BusError):
    """Bytes arrived but no valid reply from the asked motor did: bad CRC, bad header, or another motor's id."""

    def __init__(self, message: str, motor_id: int | None = None, cause: ProtocolError | None = None) -> None:
        super().__init__(message, motor_id)
        self.cause = cause


class MotorFaultError(BusError):
    """A valid reply whose MError field is non-zero: the motor reports a fault (it stops producing torque)."""

    def __init__(self, motor_id: int, error: MotorError, state: object | None = None) -> None:
        super().__init__(f"motor {motor_id} reports fault {error.name} (MError {int(error)}), expected OK", motor_id)
        self.error = error
        self.state = state


class BusDisconnectedError(BusError):
    """The port is not open, vanished, or the transport failed (pyserial ``SerialException`` / ``OSError``)."""
