"""The GO-M8010-6 codec against the spec's test vectors (byte for byte), round trips and corruption."""

from __future__ import annotations

import math
import random
import struct

import pytest

from lerobot_iris.motors.protocol import (
    COMMAND_LENGTH,
    FEEDBACK_LENGTH,
    CRCError,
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

V1 = bytes.fromhex("FE EE 10 00 00 00 00 5F 14 00 00 19 00 00 00 F3 16")
V2 = bytes.fromhex("FE EE 10 00 00 AD F9 00 00 00 00 00 00 0C 00 EA 33")
V3 = bytes.fromhex("FE EE 03 00 00 00 00 00 00 00 00 00 00 00 00 92 2D")
F1 = bytes.fromhex("FD EE 10 40 00 51 00 5F 14 00 00 23 00 00 93 AD")
GO2 = bytes.fromhex("FE EE 11 00 00 00 00 00 00 00 00 00 00 B4 00 37 C1")

# One LSB of each field, rotor side (spec §2).
LSB_TAU = 1 / 256
LSB_DQ = 6.2832 / 256
LSB_Q = 6.2832 / 32768
LSB_K = 25.6 / 32768


def test_crc_check_value():
    assert crc16_kermit(b"123456789") == 0x2189


def test_crc_go2_init_vector():
    body = GO2[:15]
    assert crc16_kermit(body, 0x2CBB) == 0xC137
    assert crc16_kermit(body, 0) == 0x2116


def test_v1_position_command():
    assert encode_command(0, MotorStatus.FOC, 0.0, 0.0, 1.0, 0.02, 0.0) == V1


def test_v2_speed_command_sdk_demo():
    assert encode_command(0, MotorStatus.FOC, 0.0, -6.28 * 6.33, 0.0, 0.0, 0.01) == V2


def test_v3_brake_ping():
    assert encode_command(3, MotorStatus.BRAKE, 0.0, 0.0, 0.0, 0.0, 0.0) == V3


def test_go2_command_vector_with_crc_init():
    assert encode_command(1, MotorStatus.FOC, 0.0, 0.0, 0.0, 0.0, 180 / 1280, crc_init=0x2CBB) == GO2
    assert decode_command(GO2, crc_init=0x2CBB).kd == pytest.approx(180 / 1280)
    with pytest.raises(CRCError):
        decode_command(GO2, crc_init=0)


def test_v1_decodes_to_quantised_values():
    cmd = decode_command(V1)
    assert (cmd.id, cmd.status) == (0, MotorStatus.FOC)
    assert cmd.q == pytest.approx(5215 * 6.2832 / 32768)
    assert cmd.kp == pytest.approx(0.01953125)  # 25 raw: truncation loses 0.02 - 0.0195
    assert decode_command(V2).dq == pytest.approx(-1619 / 256 * 6.2832)
    assert decode_command(V2).kd == pytest.approx(12 / 1280)


def test_f1_feedback_decodes():
    fb = decode_feedback(F1)
    assert (fb.id, fb.status) == (0, MotorStatus.FOC)
    assert fb.tau == 0.25
    assert fb.dq == pytest.approx(1.98804375, abs=1e-12)
    assert fb.q == pytest.approx(0.999966064453125, abs=1e-15)
    assert (fb.temperature, fb.error, fb.force) == (35, 0, 0)
    assert fb.motor_error is MotorError.OK


def test_f1_reencodes_byte_for_byte():
    fb = decode_feedback(F1)
    assert encode_feedback(fb.id, fb.status, fb.tau, fb.dq, fb.q, fb.temperature, fb.error, fb.force) == F1


def test_error_and_force_bit_layout():
    frame = encode_feedback(5, 0, 0.0, 0.0, 0.0, -12, error=MotorError.OVER_CURRENT, force=463)
    assert frame[12] & 0x07 == 2
    assert struct.unpack_from("<H", frame, 12)[0] >> 3 == 463
    fb = decode_feedback(frame, expected_id=5)
    assert (fb.error, fb.force, fb.temperature, fb.motor_error) == (2, 463, -12, MotorError.OVER_CURRENT)


def test_clamps_and_truncation_toward_zero():
    big = encode_command(0, 1, 1e9, 1e9, 1e12, 1e9, 1e9)
    t, v, p, kp, kd = struct.unpack_from("<hhiHH", big, 3)
    assert (t, v, p, kp, kd) == (32765, 32757, 2147474285, 32766, 32766)
    small = encode_command(0, 1, -1e9, -1e9, -1e12, -5.0, -5.0)
    assert struct.unpack_from("<hhiHH", small, 3) == (-32765, -32757, -2147474285, 0, 0)
    # -0.9 LSB truncates toward zero, not down.
    assert struct.unpack_from("<h", encode_command(0, 1, -0.9 / 256, 0, 0, 0, 0), 3)[0] == 0
    assert encode_command(0, 1, math.inf, 0, 0, 0, 0) == encode_command(0, 1, 127.99, 0, 0, 0, 0)


def test_nan_setpoint_is_refused():
    with pytest.raises(ValueError, match="NaN"):
        encode_command(0, 1, 0.0, 0.0, math.nan, 0.0, 0.0)


def test_calibration_status_is_gated():
    with pytest.raises(ValueError, match="calibration"):
        encode_command(0, MotorStatus.CALIBRATE, 0, 0, 0, 0, 0)
    frame = encode_command(0, MotorStatus.CALIBRATE, 0, 0, 0, 0, 0, allow_calibration=True)
    assert decode_command(frame).status == MotorStatus.CALIBRATE


@pytest.mark.parametrize("status", [3, 4, 7, 8, -1])
def test_reserved_status_is_refused(status):
    with pytest.raises(ValueError, match="status"):
        encode_command(0, status, 0, 0, 0, 0, 0)


@pytest.mark.parametrize("motor_id", [-1, 16, 100])
def test_out_of_range_id_is_refused(motor_id):
    with pytest.raises(ValueError, match="motor_id"):
        encode_command(motor_id, 1, 0, 0, 0, 0, 0)


def test_command_round_trip_within_one_lsb():
    rng = random.Random(1234)
    for _ in range(2000):
        mid, status = rng.randint(0, 15), rng.choice((0, 1))
        tau, dq = rng.uniform(-127, 127), rng.uniform(-800, 800)
        q, kp, kd = rng.uniform(-4e5, 4e5), rng.uniform(0, 25.5), rng.uniform(0, 25.5)
        frame = encode_command(mid, status, tau, dq, q, kp, kd)
        assert len(frame) == COMMAND_LENGTH
        c = decode_command(frame)
        assert (c.id, c.status) == (mid, status)
        # Inputs pass through float32 first, as in the SDK: allow its rounding (2^-24 relative) on top of one LSB.
        assert abs(c.tau - tau) <= LSB_TAU + abs(tau) * 2**-24
        assert abs(c.dq - dq) <= LSB_DQ + abs(dq) * 2**-24
        assert abs(c.q - q) <= LSB_Q + abs(q) * 2**-24
        assert abs(c.kp - kp) <= LSB_K + kp * 2**-24
        assert abs(c.kd - kd) <= LSB_K + kd * 2**-24


def test_feedback_round_trip_within_one_lsb():
    rng = random.Random(99)
    for _ in range(2000):
        mid, status = rng.randint(0, 15), rng.choice((0, 1, 2))
        tau, dq, q = rng.uniform(-127, 127), rng.uniform(-800, 800), rng.uniform(-4e5, 4e5)
        temp, err, force = rng.randint(-128, 127), rng.randint(0, 7), rng.randint(0, 4095)
        frame = encode_feedback(mid, status, tau, dq, q, temp, err, force)
        assert len(frame) == FEEDBACK_LENGTH
        fb = decode_feedback(frame, expected_id=mid)
        assert (fb.id, fb.status, fb.temperature, fb.error, fb.force) == (mid, status, temp, err, force)
        assert abs(fb.tau - tau) <= LSB_TAU
        assert abs(fb.dq - dq) <= LSB_DQ
        assert abs(fb.q - q) <= LSB_Q


@pytest.mark.parametrize("frame, decode", [(V1, decode_command), (F1, decode_feedback)], ids=["command", "feedback"])
def test_every_single_bit_corruption_is_rejected(frame, decode):
    for bit in range(len(frame) * 8):
        bad = bytearray(frame)
        bad[bit // 8] ^= 1 << (bit % 8)
        with pytest.raises((FrameHeaderError, CRCError)):
            decode(bytes(bad))


def test_length_header_crc_and_id_errors_say_expected_and_found():
    with pytest.raises(FrameLengthError, match="16 bytes, got 15"):
        decode_feedback(F1[:15])
    with pytest.raises(FrameLengthError, match="17 bytes, got 18"):
        decode_command(V1 + b"\x00")
    with pytest.raises(FrameHeaderError, match="FD EE, got FE EE"):
        decode_feedback(V1[:16])
    with pytest.raises(CRCError, match="0xAD93"):
        decode_feedback(F1[:14] + b"\x00\x00")
    with pytest.raises(MotorIdMismatchError, match="motor 4, got one from motor 0"):
        decode_feedback(F1, expected_id=4)


def test_sdk_header_blindness_is_not_copied():
    # The SDK accepts a frame with header 12 34 and a valid CRC; this decoder does not.
    body = b"\x12\x34" + F1[2:14]
    frame = body + crc16_kermit(body).to_bytes(2, "little")
    with pytest.raises(FrameHeaderError):
        decode_feedback(frame)


def test_all_protocol_errors_share_a_base():
    for exc in (FrameLengthError, FrameHeaderError, CRCError, MotorIdMismatchError):
        assert issubclass(exc, ProtocolError)


def test_reserved_error_codes_decode():
    fb = decode_feedback(encode_feedback(0, 1, 0, 0, 0, 30, error=6))
    assert fb.motor_error is MotorError.RESERVED_6
