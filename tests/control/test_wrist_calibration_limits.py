"""Differential wrist transform, calibration round trips and file errors, target validation and clipping."""

import json

import numpy as np
import pytest

from lerobot_iris.control import (
    CalibrationError,
    InvalidActionError,
    IrisCalibration,
    JointLimits,
    clip_relative,
    joints_to_motors,
    motors_to_joints,
    validate_target,
)
from lerobot_iris.control.wrist import joint_torques_to_motors, motor_torques_to_joints

REFERENCE_OFFSETS = (1.0902073, 2.8026415, -0.2866830, 0.7449094, -1.1121084, -2.2743197)  # iris_facts.md §3


def test_wrist_transform_matches_the_stated_convention_and_inverts():
    rng = np.random.default_rng(0)
    q = rng.uniform(-2, 2, size=(50, 6))
    m = joints_to_motors(q)
    np.testing.assert_allclose(m[:, :4], q[:, :4])
    np.testing.assert_allclose(m[:, 4], -q[:, 4] - q[:, 5])
    np.testing.assert_allclose(m[:, 5], q[:, 4] - q[:, 5])
    np.testing.assert_allclose(-0.5 * (m[:, 4] - m[:, 5]), q[:, 4])  # pitch
    np.testing.assert_allclose(-0.5 * (m[:, 4] + m[:, 5]), q[:, 5])  # roll
    np.testing.assert_allclose(motors_to_joints(m), q, atol=1e-12)


def test_wrist_torques_conserve_power():
    rng = np.random.default_rng(1)
    tau_m, qdot = rng.normal(size=6), rng.normal(size=6)
    tau_q = motor_torques_to_joints(tau_m)
    assert tau_q @ qdot == pytest.approx(tau_m @ joints_to_motors(qdot))
    np.testing.assert_allclose(joint_torques_to_motors(tau_q), tau_m)


def test_calibrated_arm_at_home_reads_zero_and_round_trips(tmp_path):
    cal = IrisCalibration.from_home_reading(
        np.array(REFERENCE_OFFSETS), gear_ratio=6.33, directions=(1, -1, 1, 1, 1, 1)
    )
    np.testing.assert_allclose(cal.raw_to_joints(np.array(REFERENCE_OFFSETS)), np.zeros(6), atol=1e-15)
    q = np.array([0.1, -0.4, 1.2, 0.3, -0.7, 2.5])
    np.testing.assert_allclose(cal.raw_to_joints(cal.joints_to_raw(q)), q, atol=1e-12)
    path = tmp_path / "calibration" / "robots" / "iris" / "arm.json"
    cal.save(path)
    assert IrisCalibration.load(path, expected_gear_ratio=6.33) == cal


def test_missing_or_corrupt_calibration_is_a_clear_error(tmp_path):
    with pytest.raises(CalibrationError, match="no calibration"):
        IrisCalibration.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(CalibrationError, match="unreadable"):
        IrisCalibration.load(bad)
    bad.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(CalibrationError, match="not an IRIS calibration"):
        IrisCalibration.load(bad)
    good = IrisCalibration.from_home_reading(np.zeros(6), gear_ratio=6.33)
    good.save(bad)
    data = json.loads(bad.read_text())
    data["offsets"] = data["offsets"][:5]
    bad.write_text(json.dumps(data))
    with pytest.raises(CalibrationError, match="6 finite offsets"):
        IrisCalibration.load(bad)
    good.save(bad)
    with pytest.raises(CalibrationError, match="gear ratio"):
        IrisCalibration.load(bad, expected_gear_ratio=10.0)


@pytest.mark.parametrize(
    "bad",
    [[0.0] * 5, [0.0] * 7, [0, 0, float("nan"), 0, 0, 0], [0, 0, 0, float("inf"), 0, 0], ["a", 0, 0, 0, 0, 0], None],
)
def test_malformed_targets_are_rejected(bad):
    with pytest.raises(InvalidActionError):
        validate_target(bad)


def test_limits_come_from_the_model_and_clip():
    limits = JointLimits.from_model()
    np.testing.assert_allclose(np.degrees(limits.upper), [170, 170, 150, 180, 100, 360])
    clipped = limits.clip(np.array([10.0, -10, 0, 0, 3, -7]))
    assert limits.contains(clipped)
    np.testing.assert_allclose(clipped[[0, 1, 4, 5]], np.radians([170, -170, 100, -360]))


def test_clip_relative_bounds_each_joint_step():
    out = clip_relative(np.array([1.0, -1.0, 0.05, 0, 0, 0]), np.zeros(6), 0.2)
    np.testing.assert_allclose(out, [0.2, -0.2, 0.05, 0, 0, 0])
    np.testing.assert_array_equal(clip_relative(np.ones(6), np.zeros(6), None), np.ones(6))
