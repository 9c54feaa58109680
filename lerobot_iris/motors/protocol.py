"""GO-M8010-6 RS-485 wire protocol: pure encode/decode of command and feedback frames, no I/O.

Frame layout, scalings, clamps and CRC parameters follow ``shared/reference/go_m8010_protocol.md`` §2–§4, which
restates them from the Unitree actuator SDK (unitreerobotics/unitree_actuator_sdk, BSD-3-Clause, Copyright (c)
2016-2022 HangZhou YuShu TECHNOLOGY CO.,LTD.), used here only as the reference for the frame layout. This module is
an independent implementation written from that spec; no SDK code is reused.

Every value on the wire is ROTOR side (before the 6.33:1 gearbox); the bus driver converts to output-shaft units.

Numbers that look odd are the vendor's on purpose, kept so frames are byte-identical with the SDK's:
- the constant ``6.2832`` (not 2π) in the speed and position scalings;
- clamps applied to the float inputs, then truncation toward zero (``cvttss2si``/``cvttsd2si``), tau scaled in
  float32, the other fields converted float32 → double before scaling;
- gains full scale 25.6 over 15 bits (``kp · 1280``), not the header comment's "0–1 (q15)".
Decoding is in float64 (the SDK's float32 position decode loses precision beyond 512 rotor revolutions).
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass

__all__ = [
    "BROADCAST_ID",
    "COMMAND_HEADER",
    "COMMAND_LENGTH",
    "FEEDBACK_HEADER",
    "FEEDBACK_LENGTH",
    "CommandFrame",
    "CRCError",
    "FeedbackFrame",
    "FrameHeaderError",
    "FrameLengthError",
    "MotorError",
    "MotorIdMismatchError",
    "MotorStatus",
    "ProtocolError",
    "crc16_kermit",
    "decode_command",
    "decode_feedback",
    "encode_command",
    "encode_feedback",
]

COMMAND_HEADER = b"\xfe\xee"
FEEDBACK_HEADER = b"\xfd\xee"  # differs from the command header; spec §3 / pitfall 2
COMMAND_LENGTH = 17
FEEDBACK_LENGTH = 16
BROADCAST_ID = 15  # every motor executes it, none replies (spec §1)
MAX_ID = 15

# The vendor's 2π approximation; using math.tau would change the last LSB of some vectors (spec §2 notes).
_TWO_PI = 6.2832
_GAIN_FULL_SCALE = 25.6

# Clamps on the float inputs (spec §2 "Range after SDK clamp").
_TAU_MAX = 127.99
_DQ_MAX = 804.0
_Q_MAX = 411774.0
_K_MAX = 25.599


class MotorStatus(enum.IntEnum):
    """The 3-bit status field (spec §2). 3–7 are reserved/undefined and never sent."""

    BRAKE = 0  # "lock": the motor still replies; used for passive polling
    FOC = 1  # closed loop, runs tau_ff + kp·Δq + kd·Δdq
    CALIBRATE = 2  # encoder calibration, ≥ 5 s, must not be sent by accident


class MotorError(enum.IntEnum):
    """MError, bits 0–2 of feedback byte 12 (spec §3). 5–7 are reserved but decodable."""

    OK = 0
    OVER_TEMPERATURE = 1
    OVER_CURRENT = 2
    OVER_VOLTAGE = 3
    ENCODER_FAULT = 4
    RESERVED_5 = 5
    RESERVED_6 = 6
    RESERVED_7 = 7


class ProtocolError(ValueError):
    """A frame that is not a valid GO-M8010-6 frame (or not the one expected)."""


class FrameLengthError(ProtocolError):
    """Wrong number of bytes for the frame type."""


class FrameHeaderError(ProtocolError):
    """The two header bytes are not the expected ones."""


class CRCError(ProtocolError):
    """The CRC-16/KERMIT does not match the frame contents."""


class MotorIdMismatchError(ProtocolError):
    """A valid reply, but from a motor other than the one that was asked."""


def _make_crc_table() -> tuple[int, ...]:
    # Generated bitwise at import (reflected poly 0x1021 = 0x8408) rather than pasted, spec §4 / §8.
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0x8408 if crc & 1 else crc >> 1
        table.append(crc)
    return tuple(table)


_CRC_TABLE = _make_crc_table()


def crc16_kermit(data: bytes | bytearray | memoryview, init: int = 0) -> int:
    """CRC-16/KERMIT (refin/refout, xorout 0). ``init`` is 0 for standalone motors, 0x2CBB inside a Go2."""
    crc = init
    table = _CRC_TABLE
    for b in data:
        crc = (crc >> 8) ^ table[(crc ^ b) & 0xFF]
    return crc


_CMD_BODY = struct.Struct("<2sBhhiHH")  # 15 bytes: header, mode, tau, dq, q, kp, kd
_CMD_FULL = struct.Struct("<2sBhhiHHH")
_FB_BODY = struct.Struct("<2sBhhibH")  # 14 bytes: header, mode, tau, dq, q, temp, err|force<<3
_FB_FULL = struct.Struct("<2sBhhibHH")
_F32 = struct.Struct("<f")


def _f32(x: float) -> float:
    """Round a Python float to float32, as the SDK's ``float`` fields hold it."""
    return _F32.unpack(_F32.pack(x))[0]


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _check_finite(name: str, x: float) -> float:
    # The SDK would turn NaN into the "integer indefinite" 0x8000…; a NaN setpoint is a bug upstream, so refuse it.
    if x != x:
        raise ValueError(f"{name} must be a number, got NaN")
    return x


def _mode_byte(motor_id: int, status: int) -> int:
    if not 0 <= motor_id <= MAX_ID:
        raise ValueError(f"motor_id must be in 0..{MAX_ID}, got {motor_id}")
    if not 0 <= status <= 7:
        raise ValueError(f"status must be in 0..7, got {status}")
    return motor_id | (status << 4)


def encode_command(
    motor_id: int,
    status: int,
    tau: float,
    dq: float,
    q: float,
    kp: float,
    kd: float,
    crc_init: int = 0,
    *,
    allow_calibration: bool = False,
) -> bytes:
    """Encode a 17-byte command frame from ROTOR-side values (N·m, rad/s, rad, N·m/rad, N·m·s/rad).

    Out-of-range values are clamped exactly as the vendor SDK clamps them (spec §2). ``status`` 2 (encoder
    calibration) raises unless ``allow_calibration=True``; reserved statuses 3–7 always raise.
    """
    if status == MotorStatus.CALIBRATE and not allow_calibration:
        raise ValueError("status 2 starts an encoder calibration (>= 5 s); pass allow_calibration=True to send it")
    if status not in (0, 1, 2):
        raise ValueError(f"status must be BRAKE (0), FOC (1) or CALIBRATE (2), got {status} (3-7 are reserved)")
    mode = _mode_byte(motor_id, status)
    # float32 product: exact in double too, since 256 is a power of two.
    t = int(_f32(_clamp(_check_finite("tau", tau), -_TAU_MAX, _TAU_MAX)) * 256.0)
    v = int(_f32(_clamp(_check_finite("dq", dq), -_DQ_MAX, _DQ_MAX)) / _TWO_PI * 256.0)
    p = int(_f32(_clamp(_check_finite("q", q), -_Q_MAX, _Q_MAX)) / _TWO_PI * 32768.0)
    k_p = int(_f32(_clamp(_check_finite("kp", kp), 0.0, _K_MAX)) / _GAIN_FULL_SCALE * 32768.0)
    k_d = int(_f32(_clamp(_check_finite("kd", kd), 0.0, _K_MAX)) / _GAIN_FULL_SCALE * 32768.0)
    body = _CMD_BODY.pack(COMMAND_HEADER, mode, t, v, p, k_p, k_d)
    crc = crc16_kermit(body, crc_init)
    return body + crc.to_bytes(2, "little")


@dataclass(frozen=True, slots=True)
class CommandFrame:
    """A decoded command, rotor side, as the motor sees it (already quantised)."""

    id: int
    status: int
    tau: float
    dq: float
    q: float
    kp: float
    kd: float


@dataclass(frozen=True, slots=True)
class FeedbackFrame:
    """A decoded reply, rotor side: N·m, rad/s, rad (multi-turn), °C, MError code, 12-bit force."""

    id: int
    status: int
    tau: float
    dq: float
    q: float
    temperature: int
    error: int
    force: int

    @property
    def motor_error(self) -> MotorError:
        return MotorError(self.error)


def _check_frame(frame: bytes, length: int, header: bytes, crc_init: int, kind: str) -> None:
    if len(frame) != length:
        raise FrameLengthError(f"{kind} frame must be {length} bytes, got {len(frame)}")
    if frame[:2] != header:
        found = bytes(frame[:2]).hex(" ").upper()
        raise FrameHeaderError(f"{kind} frame header must be {header.hex(' ').upper()}, got {found}")
    expected = crc16_kermit(memoryview(frame)[: length - 2], crc_init)
    found = frame[length - 2] | (frame[length - 1] << 8)
    if expected != found:
        raise CRCError(f"{kind} frame CRC must be 0x{expected:04X} (init 0x{crc_init:04X}), got 0x{found:04X}")


def decode_feedback(frame: bytes, crc_init: int = 0, expected_id: int | None = None) -> FeedbackFrame:
    """Decode and validate a 16-byte reply (length, ``FD EE`` header, CRC, and the id when ``expected_id`` is given)."""
    _check_frame(frame, FEEDBACK_LENGTH, FEEDBACK_HEADER, crc_init, "feedback")
    _, mode, t, v, p, temp, ef, _ = _FB_FULL.unpack(frame)
    motor_id = mode & 0x0F
    if expected_id is not None and motor_id != expected_id:
        raise MotorIdMismatchError(f"reply must come from motor {expected_id}, got one from motor {motor_id}")
    return FeedbackFrame(
        id=motor_id,
        status=(mode >> 4) & 0x07,
        tau=t / 256.0,
        dq=v / 256.0 * _TWO_PI,
        q=p * _TWO_PI / 32768.0,
        temperature=temp,
        error=ef & 0x07,
        force=(ef >> 3) & 0x0FFF,
    )


def decode_command(frame: bytes, crc_init: int = 0) -> CommandFrame:
    """Decode and validate a 17-byte command (the emulator's receive side)."""
    _check_frame(frame, COMMAND_LENGTH, COMMAND_HEADER, crc_init, "command")
    _, mode, t, v, p, k_p, k_d, _ = _CMD_FULL.unpack(frame)
    return CommandFrame(
        id=mode & 0x0F,
        status=(mode >> 4) & 0x07,
        tau=t / 256.0,
        dq=v / 256.0 * _TWO_PI,
        q=p * _TWO_PI / 32768.0,
        kp=k_p / 32768.0 * _GAIN_FULL_SCALE,
        kd=k_d / 32768.0 * _GAIN_FULL_SCALE,
    )


def _sat_int(x: float, lo: int, hi: int) -> int:
    # Round to nearest, then saturate to the integer field. The firmware's quantisation is not documented (assumed);
    # rounding makes decode_feedback → encode_feedback an exact identity, which the emulator relies on.
    if not math.isfinite(x):
        return 0 if x != x else (hi if x > 0 else lo)
    n = round(x)
    return lo if n < lo else hi if n > hi else n


def encode_feedback(
    motor_id: int,
    status: int,
    tau: float,
    dq: float,
    q: float,
    temperature: float,
    error: int = 0,
    force: int = 0,
    crc_init: int = 0,
) -> bytes:
    """Encode a 16-byte reply from ROTOR-side values (the emulator's send side); the inverse of ``decode_feedback``."""
    mode = _mode_byte(motor_id, status)
    if not 0 <= error <= 7:
        raise ValueError(f"error must be a 3-bit MError code 0..7, got {error}")
    if not 0 <= force <= 0x0FFF:
        raise ValueError(f"force must be a 12-bit value 0..4095, got {force}")
    body = _FB_BODY.pack(
        FEEDBACK_HEADER,
        mode,
        _sat_int(tau * 256.0, -32768, 32767),
        _sat_int(dq / _TWO_PI * 256.0, -32768, 32767),
        _sat_int(q / _TWO_PI * 32768.0, -(2**31), 2**31 - 1),
        _sat_int(temperature, -128, 127),
        error | (force << 3),
    )
    return body + crc16_kermit(body, crc_init).to_bytes(2, "little")
