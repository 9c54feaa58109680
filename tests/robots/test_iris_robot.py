"""``Iris`` against the in-process motor emulator: connection, calibration, the watchdog, faults, actions, teardown.

What the arm does is checked where it matters, on the motors: :class:`CommandRecorder` sees every cycle the emulator
decoded, and converts it back to joint space with the robot's calibration.
"""

from __future__ import annotations

import json
import re
import time

import numpy as np
import pytest
from conftest import ENCODER_OFFSETS, GEAR, CommandRecorder, drive, wait_until
from lerobot.utils.errors import DeviceNotConnectedError

from lerobot_iris.control import CalibrationError, InvalidActionError, JointLimits, SafetyError, joints_to_motors
from lerobot_iris.control.defaults import SAFE_DAMPING
from lerobot_iris.motors.emulator import FaultKind
from lerobot_iris.motors.protocol import MotorError
from lerobot_iris.robots.iris import registry
from lerobot_iris.robots.iris.iris import POSITION_KEYS, BusConnectionError

ZERO = np.zeros(6)


def positions(obs: dict) -> np.ndarray:
    return np.array([obs[k] for k in POSITION_KEYS])


def action(q) -> dict[str, float]:
    return {k: float(v) for k, v in zip(POSITION_KEYS, q, strict=True)}


# ------------------------------------------------------------------------------------------------ connect errors
def test_missing_port_is_a_bus_connection_error_naming_the_port(tmp_path, make_robot):
    port = str(tmp_path / "no-such-adapter")
    robot = make_robot(port)
    with pytest.raises(BusConnectionError, match="no-such-adapter"):
        robot.connect(calibrate=False)
    assert not robot.is_connected and robot.control is None


def test_a_motor_missing_from_the_bus_is_named(make_emulator, make_robot):
    emu = make_emulator(motor_ids=(0, 1, 2, 4, 5))  # joint4's motor (id 3) is not on the bus
    robot = make_robot(emu.port)
    with pytest.raises(BusConnectionError, match=r"joint4 \(motor id 3\) does not answer") as info:
        robot.connect(calibrate=False)
    assert "joint1" not in str(info.value) and not robot.is_connected


def test_a_motor_that_never_replies_is_named(emulator, make_robot):
    emulator.inject(2, FaultKind.DROP_REPLY, count=None)
    robot = make_robot(emulator.port)
    with pytest.raises(BusConnectionError, match=r"joint3 \(motor id 2\) does not answer"):
        robot.connect(calibrate=False)
    assert robot.control is None and registry.robot_on(emulator.port) is None


def test_a_motor_reporting_a_fault_at_connect_is_named(emulator, make_robot):
    emulator.set_error(4, MotorError.ENCODER_FAULT)
    robot = make_robot(emulator.port)
    with pytest.raises(BusConnectionError, match=r"joint5 \(motor id 4\) reports a fault.*ENCODER_FAULT"):
        robot.connect(calibrate=False)


def test_a_single_lost_reply_at_connect_is_tolerated(emulator, make_robot):
    emulator.inject(1, FaultKind.DROP_REPLY, count=1)
    robot = make_robot(emulator.port)
    robot.connect(calibrate=False)
    assert robot.is_connected


# --------------------------------------------------------------------------------------------- bumpless start
def test_connect_is_passive_and_the_first_setpoint_is_the_measured_position(emulator, make_robot):
    rec = CommandRecorder(emulator)
    start = joints_to_motors(np.array([0.3, -0.4, 0.5, 0.2, 0.1, -0.2]))
    emulator.set_joint_positions(start)  # independent plant: these are the motors' output angles
    robot = make_robot(emulator.port, calibration_dir=None)
    robot.connect(calibrate=False)
    robot.calibrate_at_current_pose()  # this pose reads as zero from now on
    wait_until(lambda: len(rec.cycles) > 5, what="passive ticks")
    assert not any(c.stiff for c in rec.cycles), "the arm was driven before any action"

    t0 = time.perf_counter()
    robot.send_action(action([0.5] * 6))
    wait_until(lambda: any(c.stiff for c in rec.since(t0)), what="the first active command")
    first = next(c for c in rec.since(t0) if c.stiff)
    measured = np.array(emulator.true_motor_positions()) * GEAR + np.array(ENCODER_OFFSETS)
    # One tick of the ramp away from where the motors are, at most (v·dt = 1.0 · 0.005 rad).
    np.testing.assert_allclose(first.q_rotor / GEAR, measured / GEAR, atol=0.005 + 1e-3)
    np.testing.assert_allclose(first.kp, robot.config.kp, rtol=1e-3)


# ------------------------------------------------------------------------------------------------- calibration
def test_calibration_round_trip(emulator, make_robot):
    robot = make_robot(emulator.port)
    assert not robot.is_calibrated
    robot.connect(calibrate=False)
    calibration = robot.calibrate_at_current_pose()
    # The raw readings carry the encoder offsets; homing removes them.
    np.testing.assert_allclose(calibration.offsets, np.array(ENCODER_OFFSETS) / GEAR, atol=1e-3)
    np.testing.assert_allclose(positions(robot.get_observation()), ZERO, atol=1e-6)
    saved = json.loads(robot.calibration_fpath.read_text())
    assert saved["format"] == "lerobot-iris/calibration/v1" and len(saved["offsets"]) == 6
    robot.disconnect()

    again = make_robot(emulator.port)  # a new process would do the same: read the file at construction
    assert again.is_calibrated
    again.connect()  # calibrate=True, but the file is there: no prompt
    np.testing.assert_allclose(positions(again.get_observation()), ZERO, atol=1e-6)
    # A known pose reads back through gear, offsets and the differential wrist.
    q = np.array([0.4, -0.3, 0.2, -0.6, 0.5, 1.2])
    emulator.set_joint_positions(joints_to_motors(q))
    wait_until(lambda: np.allclose(positions(again.get_observation()), q, atol=2e-3), what="the new pose")


def test_missing_calibration_keeps_the_arm_passive_and_observation_raises(emulator, make_robot):
    rec = CommandRecorder(emulator)
    robot = make_robot(emulator.port)
    robot.connect(calibrate=False)
    assert robot.is_connected and not robot.is_calibrated
    with pytest.raises(CalibrationError, match="not calibrated.*lerobot-calibrate"):
        robot.get_observation()
    with pytest.raises(CalibrationError):
        robot.send_action(action(ZERO))
    wait_until(lambda: len(rec.cycles) > 5, what="ticks")
    assert not any(c.stiff for c in rec.cycles)


@pytest.mark.parametrize(
    "content",
    ["{not json", json.dumps({"format": "something-else"}), json.dumps({"format": "lerobot-iris/calibration/v1"})],
    ids=["unparsable", "wrong-format", "incomplete"],
)
def test_a_corrupt_calibration_file_is_a_clear_error_and_left_untouched(emulator, make_robot, content):
    robot = make_robot(emulator.port)
    robot.calibration_fpath.parent.mkdir(parents=True, exist_ok=True)
    robot.calibration_fpath.write_text(content)
    robot = make_robot(emulator.port)  # the file is read at construction
    with pytest.raises(CalibrationError, match=re.escape(str(robot.calibration_fpath)) + ".*lerobot-calibrate"):
        robot.connect()
    assert robot.calibration_fpath.read_text() == content
    assert not robot.is_connected and robot.control is None
    assert emulator.frames_accepted == 0, "a robot with a corrupt calibration must not touch the bus"


def test_calibration_made_with_another_gear_ratio_is_refused(emulator, make_robot):
    robot = make_robot(emulator.port)
    robot.connect(calibrate=False)
    robot.calibrate_at_current_pose()
    robot.disconnect()
    other = make_robot(emulator.port, gear_ratio=9.0)
    with pytest.raises(CalibrationError, match="gear ratio"):
        other.connect()


def test_interactive_calibration_waits_for_enter_with_the_motors_limp(emulator, make_robot, monkeypatch):
    rec = CommandRecorder(emulator)
    robot = make_robot(emulator.port)
    modes = []

    def fake_input(prompt):
        assert "upright" in prompt
        time.sleep(0.05)
        modes.append(robot.control.mode)
        return ""

    monkeypatch.setattr("builtins.input", fake_input)
    robot.connect(calibrate=True)  # no file: connect() homes the arm
    assert modes[0] in ("teach", "passive") and robot.is_calibrated and robot.calibration_fpath.is_file()
    assert not any(c.stiff for c in rec.cycles)
    np.testing.assert_allclose(positions(robot.get_observation()), ZERO, atol=1e-6)


# ---------------------------------------------------------------------------------------------------- watchdog
def _mode_times(cycles, t_stop):
    """Seconds after ``t_stop`` at which the motors first saw a frozen setpoint and then zero gains."""
    hold = passive = None
    for prev, cur in zip(cycles, cycles[1:], strict=False):
        if cur.t < t_stop:
            continue
        if hold is None and cur.stiff and np.array_equal(cur.q_rotor, prev.q_rotor):
            hold = cur.t - t_stop
        if passive is None and not np.any(cur.kp_rotor) and not np.any(cur.kd_rotor):
            passive = cur.t - t_stop
    return hold, passive


def test_watchdog_holds_after_250_ms_and_goes_passive_after_5_s(emulator, robot):
    """The paper's timings, as the motors see them: a moving setpoint freezes 0.25 s after the last action."""
    rec = CommandRecorder(emulator)
    t_stop = drive(robot, [1.5] * 6, 0.3)  # far away: the ramp is still moving when the actions stop
    wait_until(lambda: robot.control.mode == "passive", timeout=7.0, what="PASSIVE")
    cycles = rec.since(t_stop - 0.1)
    hold, passive = _mode_times(cycles, t_stop)
    assert hold is not None and 0.24 <= hold <= 0.35, hold
    assert passive is not None and 4.99 <= passive <= 5.15, passive
    held = [c for c in cycles if t_stop + hold <= c.t < t_stop + passive]
    assert all(np.array_equal(c.q_rotor, held[0].q_rotor) and c.stiff for c in held)
    # Before HOLD the setpoint was still travelling toward the target.
    moving = [c for c in cycles if c.t < t_stop + 0.2]
    assert not np.array_equal(moving[0].q_rotor, moving[-1].q_rotor)


def test_watchdog_timings_are_configurable_and_an_action_after_hold_resumes(emulator, make_robot):
    robot = make_robot(emulator.port, hold_after_s=0.05, passive_after_s=0.3)
    robot.connect(calibrate=False)
    robot.calibrate_at_current_pose()
    rec = CommandRecorder(emulator)
    t_stop = drive(robot, [1.0] * 6, 0.2)
    wait_until(lambda: robot.control.mode == "hold", timeout=1.0, what="HOLD")
    held_setpoint = robot.control.last_command.position.copy()
    time.sleep(0.05)
    np.testing.assert_array_equal(robot.control.last_command.position, held_setpoint)
    wait_until(lambda: robot.control.mode == "passive", timeout=1.0, what="PASSIVE")
    hold, passive = _mode_times(rec.since(t_stop - 0.05), t_stop)
    assert 0.04 <= hold <= 0.12 and 0.29 <= passive <= 0.4, (hold, passive)
    # A new action after PASSIVE starts again from where the arm is: bumpless.
    measured = robot.control.snapshot().raw_positions
    t1 = time.perf_counter()
    drive(robot, [0.0] * 6, 0.1)
    first = next(c for c in rec.since(t1) if c.stiff)
    np.testing.assert_allclose(first.raw, measured, atol=0.01)


# ------------------------------------------------------------------------------------------------------ faults
FAULTS = {
    "motor-error": (lambda emu: emu.set_error(2, MotorError.OVER_CURRENT), r"joint3 \(motor id 2\).*OVER_CURRENT"),
    "dropped-replies": (
        lambda emu: emu.inject(1, FaultKind.DROP_REPLY, count=None),
        r"joint2 \(motor id 1\) failed 5 transactions in a row",
    ),
    "over-temperature": (lambda emu: emu.set_temperature(5, 84.0), r"joint6 \(motor id 5\) at 84 °C, limit 80 °C"),
    "bus-disconnect": (lambda emu: emu.disconnect(), r"disconnected|failed 5 transactions"),
}


@pytest.mark.parametrize("fault", FAULTS, ids=list(FAULTS))
def test_a_fault_mid_motion_makes_the_arm_safe_and_is_raised_on_the_next_call(emulator, robot, fault):
    inject, message = FAULTS[fault]
    rec = CommandRecorder(emulator)
    drive(robot, [0.8] * 6, 0.3)
    assert robot.control.mode == "active"
    t_fault = time.perf_counter()
    inject(emulator)
    wait_until(lambda: robot.control.fault is not None, timeout=1.0, what="the fault")
    with pytest.raises(SafetyError, match=message):
        robot.get_observation()
    with pytest.raises(SafetyError, match=message):
        robot.send_action(action(ZERO))
    assert robot.control.mode == "fault"
    if fault != "bus-disconnect":
        time.sleep(0.05)
        after = [c for c in rec.since(time.perf_counter() - 0.04)]
        assert after, "no commands after the fault"
        for c in after:  # damping only: no stiffness anywhere, the safe damping on every motor
            assert not np.any(c.kp_rotor)
            np.testing.assert_allclose(c.kd, SAFE_DAMPING, rtol=0.02)
        stiff_after = [c for c in rec.since(t_fault + 0.2) if c.stiff]
        assert not stiff_after
    robot.disconnect()
    assert not robot.is_connected and robot.control is None
    assert registry.robot_on(emulator.port) is None


def test_a_few_lost_replies_are_not_a_fault(emulator, robot):
    emulator.inject(3, FaultKind.DROP_REPLY, count=3)
    emulator.inject(4, FaultKind.BAD_CRC, count=2)
    drive(robot, [0.2] * 6, 0.3)
    assert robot.control.fault is None
    robot.get_observation()


# ----------------------------------------------------------------------------------------------------- actions
@pytest.mark.parametrize(
    "bad",
    [
        {**action(ZERO), "joint3.pos": float("nan")},
        {**action(ZERO), "joint6.pos": float("inf")},
        {**action(ZERO), "joint1.pos": -float("inf")},
        {k: v for k, v in action(ZERO).items() if k != "joint5.pos"},
        {**action(ZERO), "joint2.pos": "fast"},
        {**action(ZERO), "joint2.pos": None},
        {},
    ],
    ids=["nan", "inf", "-inf", "missing-key", "string", "none", "empty"],
)
def test_malformed_actions_are_rejected_and_command_nothing(robot, bad):
    drive(robot, [0.1] * 6, 0.1)
    target_before = robot.control.target_motor()
    with pytest.raises(InvalidActionError):
        robot.send_action(bad)
    np.testing.assert_array_equal(robot.control.target_motor(), target_before)
    assert robot.control.fault is None


def test_out_of_range_actions_are_clipped_to_the_limits_and_the_clipped_value_returned(make_emulator, make_robot):
    emu = make_emulator()
    robot = make_robot(emu.port, max_relative_target=None)
    robot.connect(calibrate=False)
    robot.calibrate_at_current_pose()
    limits = robot.limits
    sent = robot.send_action(action([100.0, -100.0, 4.0, -7.0, 1e9, -30.0]))
    expected = [limits.upper[0], limits.lower[1], limits.upper[2], limits.lower[3], limits.upper[4], limits.lower[5]]
    np.testing.assert_allclose([sent[k] for k in POSITION_KEYS], expected)
    np.testing.assert_allclose(robot.control.target_motor(), joints_to_motors(np.array(expected)))
    # Numbers of any numeric type are accepted (lerobot-replay passes 0-d torch tensors, policies numpy scalars).
    import torch  # a dependency of the project: never skipped

    sent = robot.send_action({k: torch.tensor(0.1, dtype=torch.float32) for k in POSITION_KEYS})
    np.testing.assert_allclose(list(sent.values()), 0.1, atol=1e-6)
    sent = robot.send_action({k: np.float32(-0.1) for k in POSITION_KEYS})
    assert all(type(v) is float for v in sent.values())


def test_max_relative_target_clamps_around_the_measured_position(robot):
    sent = robot.send_action(action([2.0, -2.0, 0.1, 0.0, 0.0, 3.0]))
    np.testing.assert_allclose([sent[k] for k in POSITION_KEYS], [0.5, -0.5, 0.1, 0.0, 0.0, 0.5], atol=1e-3)


def test_random_wild_actions_never_put_a_target_outside_the_limits_on_the_motors(make_emulator, make_robot):
    """Many random actions, most of them wild, some at the limits: every cycle the motors saw, mapped back to joints
    with the calibration, lies inside the limits; and the arm itself stays inside them."""
    emu = make_emulator()
    rng = np.random.default_rng(1234)
    robot = make_robot(emu.port, max_relative_target=None, velocity_limits=(3.0,) * 6, lowpass_alpha=0.5)
    robot.connect(calibrate=False)
    calibration = robot.calibrate_at_current_pose()
    limits = JointLimits.from_model(margin=robot.config.joint_limit_margin)
    # Start near the corners, where the differential wrist can leave the box if shaping ignores the coupling.
    near = np.where(rng.random(6) < 0.5, limits.lower, limits.upper) * 0.97
    emu.set_joint_positions(joints_to_motors(near))
    wait_until(lambda: np.allclose(robot.measured_joint_positions(), near, atol=1e-3), what="the start pose")
    rec = CommandRecorder(emu)
    span = limits.upper - limits.lower
    for segment in range(60):
        kind = segment % 5
        if kind == 0:
            q = rng.uniform(limits.lower, limits.upper)
        elif kind == 1:
            q = rng.uniform(-50, 50, 6)
        elif kind == 2:
            q = np.where(rng.random(6) < 0.5, limits.lower, limits.upper) + rng.normal(0, 0.3, 6)
        elif kind == 3:
            q = rng.choice([-1e6, 1e6], 6)
        else:
            q = limits.lower + span * rng.choice([0.0, 1.0], 6) * rng.uniform(0.95, 1.05, 6)
        for _ in range(rng.integers(1, 12)):  # held for a few steps, or changed at once
            sent = robot.send_action(action(q))
            assert limits.contains(np.array(list(sent.values())))
            time.sleep(0.01)
    cycles = [c for c in rec.cycles if c.stiff]
    assert len(cycles) > 300
    joints = np.array([c.joints(calibration) for c in cycles])
    excess = np.maximum(joints - limits.upper, limits.lower - joints).max()
    assert excess <= 1e-3, f"a motor target was {excess:.4f} rad outside the joint limits"
    # Every joint's setpoint came near a limit, so the test exercised them.
    assert np.all(np.abs(joints).max(axis=0) > 0.9 * limits.upper)
    assert limits.contains(robot.measured_joint_positions(), tol=0.02)


# -------------------------------------------------------------------------------------------------- teach mode
def test_teach_mode_is_passive_and_send_action_commands_nothing(emulator, make_robot):
    rec = CommandRecorder(emulator)
    robot = make_robot(emulator.port, teach_mode=True, teach_damping=0.3)
    robot.connect(calibrate=False)
    robot.calibrate_at_current_pose()
    sent = robot.send_action(action([1.0] * 6))
    np.testing.assert_allclose(list(sent.values()), ZERO, atol=1e-3)  # where the arm is, not the target
    time.sleep(0.1)
    cycles = rec.since(time.perf_counter() - 0.08)
    assert cycles and all(not np.any(c.kp_rotor) for c in cycles)
    np.testing.assert_allclose(cycles[-1].kd, 0.3, atol=0.04)  # kd travels in steps of 1/1280 (rotor)
    q = np.array([0.3, 0.2, -0.1, 0.4, -0.5, 0.7])  # the demonstrator moves the arm
    emulator.set_joint_positions(joints_to_motors(q))
    wait_until(lambda: np.allclose(positions(robot.get_observation()), q, atol=5e-3), what="the hand-guided pose")
    robot.set_teach_mode(False)
    drive(robot, q, 0.1)
    assert robot.control.mode == "active"


def test_kinesthetic_teleop_reads_the_hand_guided_arm(emulator, make_robot):
    from lerobot_iris.teleoperators.iris_kinesthetic import IrisKinesthetic, IrisKinestheticConfig

    teleop = IrisKinesthetic(IrisKinestheticConfig(port=emulator.port, robot_wait_s=2.0))
    teleop.connect()  # lerobot-record connects the teleoperator first
    robot = make_robot(emulator.port)
    robot.connect(calibrate=False)
    robot.calibrate_at_current_pose()
    assert robot.teach_mode
    wait_until(lambda: robot.control.mode == "teach", what="teach mode")
    assert set(teleop.get_action()) == set(POSITION_KEYS)
    np.testing.assert_allclose(list(teleop.get_action().values()), ZERO, atol=1e-3)
    for q in ([0.5, -0.2, 0.3, 0.0, 0.4, -0.6], [-0.3, 0.6, -0.8, 1.0, -0.2, 0.9]):
        emulator.set_joint_positions(joints_to_motors(np.array(q)))
        wait_until(lambda q=q: np.allclose(list(teleop.get_action().values()), q, atol=5e-3), what="the action")
        recorded = robot.send_action(teleop.get_action())  # what lerobot-record does with it
        np.testing.assert_allclose(list(recorded.values()), q, atol=5e-3)
    assert robot.control.target_motor() is None  # nothing was ever commanded
    teleop.disconnect()
    assert not robot.teach_mode


def test_kinesthetic_teleop_without_a_robot_says_so(tmp_path):
    from lerobot_iris.teleoperators.iris_kinesthetic import IrisKinesthetic, IrisKinestheticConfig

    teleop = IrisKinesthetic(IrisKinestheticConfig(port=str(tmp_path / "nothing"), robot_wait_s=0.05))
    teleop.connect()
    with pytest.raises(ConnectionError, match="same port as --robot.port"):
        teleop.get_action()
    teleop.disconnect()


# ---------------------------------------------------------------------------------------------------- teardown
def test_disconnect_holds_releases_through_damping_goes_passive_and_closes_the_port(emulator, robot):
    rec = CommandRecorder(emulator)
    drive(robot, [0.3] * 6, 0.3)
    t0 = time.perf_counter()
    robot.disconnect()
    cycles = rec.since(t0)
    phases = []
    for c in cycles:
        phase = "stiff" if c.stiff else ("damping" if np.any(c.kd_rotor) else "passive")
        if not phases or phases[-1] != phase:
            phases.append(phase)
    assert phases == ["stiff", "damping", "passive"], phases
    np.testing.assert_allclose(cycles[-1].kp, 0.0)
    assert not robot.is_connected and robot.control is None
    assert registry.robot_on(emulator.port) is None
    n = len(rec.cycles)
    time.sleep(0.05)
    assert len(rec.cycles) == n, "commands after disconnect"
    with pytest.raises(DeviceNotConnectedError):
        robot.get_observation()
    robot.disconnect()  # twice is harmless
    robot.connect()  # and the port can be opened again
    assert robot.is_connected


@pytest.mark.parametrize("exc_type", [RuntimeError, KeyboardInterrupt])
def test_an_exception_in_a_with_block_ends_passive_with_the_port_closed(emulator, make_robot, exc_type):
    rec = CommandRecorder(emulator)
    robot = make_robot(emulator.port)
    robot.connect(calibrate=False)
    robot.calibrate_at_current_pose()
    robot.disconnect()
    with pytest.raises(exc_type), make_robot(emulator.port) as arm:
        drive(arm, [0.4] * 6, 0.2)
        raise exc_type("operator pressed Ctrl-C")
    last = rec.last()
    assert not np.any(last.kp_rotor) and not np.any(last.kd_rotor)
    assert arm.control is None and not arm.is_connected


def test_control_loop_keeps_its_rate(robot):
    drive(robot, [0.2] * 6, 0.5)
    wait_until(lambda: robot.control_stats().ticks > 50, timeout=10.0, what="50 ticks of the control loop")
    stats = robot.control_stats()
    # Paced at 5 ms, not free-running; and where a loaded machine makes it late, it counts the overruns. (Its rate
    # under load is measured by benchmarks/bench_robot_loop.py, not asserted here.)
    assert stats.period.p50 > 0.004
    assert stats.period.p50 < 0.006 or stats.overruns > 0, stats


def test_observation_features_and_values(emulator, make_robot):
    from lerobot_iris.features import STATE_NAMES

    robot = make_robot(emulator.port, observe_torque=True)
    keys = {f"joint{i}.{kind}" for i in range(1, 7) for kind in ("pos", "vel", "torque")}
    assert set(robot.observation_features) == keys and all(v is float for v in robot.observation_features.values())
    assert list(robot.action_features) == list(POSITION_KEYS)
    robot.connect(calibrate=False)
    robot.calibrate_at_current_pose()
    obs = robot.get_observation()
    assert set(obs) == keys and all(type(v) is float for v in obs.values())
    # The default state is the one the simulator records and lerobot-rollout passes: positions, then velocities.
    lean = make_robot(emulator.port, id="lean")
    assert tuple(lean.observation_features) == STATE_NAMES and len(STATE_NAMES) == 12


def test_camera_frames_are_resized_for_the_dataset(emulator, make_robot):
    from lerobot_iris.cameras import PatternCameraConfig

    robot = make_robot(emulator.port, cameras={"wrist": PatternCameraConfig(width=640, height=480, fps=30)})
    assert robot.observation_features["wrist"] == (224, 224, 3)
    robot.connect(calibrate=False)
    robot.calibrate_at_current_pose()
    first = robot.get_observation()["wrist"]
    assert first.shape == (224, 224, 3) and first.dtype == np.uint8
    time.sleep(0.1)
    assert not np.array_equal(robot.get_observation()["wrist"], first), "frames do not advance"
    robot.disconnect()
    assert not robot.cameras["wrist"].is_connected


def test_a_goal_image_file_is_returned_as_the_goal_image_of_every_observation(emulator, make_robot, tmp_path):
    import cv2

    from lerobot_iris.cameras import PatternCameraConfig

    rgb = np.zeros((480, 640, 3), np.uint8)
    rgb[:240, :, 0] = 255  # top half red, bottom half blue (RGB): the channel order must survive the file
    rgb[240:, :, 2] = 255
    path = tmp_path / "goal.png"
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    camera = {"wrist": PatternCameraConfig(width=640, height=480, fps=30)}
    robot = make_robot(emulator.port, cameras=camera, goal_image=str(path))
    assert robot.observation_features["goal"] == (224, 224, 3)  # resized like the camera frames
    robot.connect(calibrate=False)
    robot.calibrate_at_current_pose()
    goal = robot.get_observation()["goal"]
    assert goal.shape == (224, 224, 3) and goal.dtype == np.uint8
    assert tuple(goal[50, 100]) == (255, 0, 0) and tuple(goal[170, 100]) == (0, 0, 255)
    goal[:] = 0  # a caller drawing on one observation's goal does not change the next one's
    assert robot.get_observation()["goal"][50, 100, 0] == 255
    robot.disconnect()


def test_a_missing_or_unreadable_goal_image_is_a_clear_error(emulator, make_robot, tmp_path):
    from lerobot_iris.robots.iris.config_iris import IrisConfig

    with pytest.raises(FileNotFoundError, match="goal_image: no such file"):
        IrisConfig(port=emulator.port, goal_image=str(tmp_path / "nowhere.png"))
    (tmp_path / "not-a-picture.png").write_text("hello")
    with pytest.raises(ValueError, match="not an image OpenCV can read"):
        make_robot(emulator.port, goal_image=str(tmp_path / "not-a-picture.png"))
    import cv2

    from lerobot_iris.cameras import PatternCameraConfig

    cv2.imwrite(str(tmp_path / "goal.png"), np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(ValueError, match="a camera is already named 'goal'"):
        make_robot(emulator.port, cameras={"goal": PatternCameraConfig()}, goal_image=str(tmp_path / "goal.png"))


def test_a_second_robot_on_the_same_port_is_refused_before_it_touches_the_bus(emulator, robot, make_robot):
    rec = CommandRecorder(emulator)
    second = make_robot(emulator.port, id="second")
    with pytest.raises(BusConnectionError, match="already connected"):
        second.connect(calibrate=False)
    assert second.control is None and registry.robot_on(emulator.port) is robot
    drive(robot, [0.1] * 6, 0.1)
    assert rec.cycles and robot.control.fault is None
