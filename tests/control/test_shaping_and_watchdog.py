"""The 200 Hz loop's maths: low-pass + velocity ramp, the watchdog's timings, bumpless entry, teach damping."""

import numpy as np
import pytest

from lerobot_iris.control import (
    CommandShaper,
    ControlMode,
    ImpedanceCommandLoop,
    ShapingParams,
    Watchdog,
    defaults,
    joints_to_motors,
)


def test_defaults_are_the_reference_gains_converted_to_the_output_shaft():
    assert defaults.KP[0] == pytest.approx(8 * 6.33**2, abs=1e-3)
    assert defaults.KD[1] == pytest.approx(0.15 * 6.33**2, abs=1e-3)
    assert defaults.VELOCITY_LIMITS == (0.6, 0.6, 0.6, 0.8, 1.0, 1.0)


def test_shaper_is_a_lowpass_then_a_ramp():
    shaper = CommandShaper(ShapingParams(alpha=0.08, velocity_limits=(1.0,) * 6, dt=0.005))
    shaper.reset(np.zeros(6))
    target = np.array([0.001, 0, 0, 0, 0, 0])
    out = shaper.step(target)
    # Small step: the ramp does not bind, so the setpoint follows the filter exactly.
    assert out[0] == pytest.approx(0.08 * 0.001)
    out = shaper.step(target)
    assert out[0] == pytest.approx(0.08 * 0.001 + 0.92 * 0.08 * 0.001)


def test_ramp_limits_speed_per_motor():
    params = ShapingParams(dt=0.005)
    shaper = CommandShaper(params)
    shaper.reset(np.zeros(6))
    previous = np.zeros(6)
    for _ in range(400):
        out = shaper.step(np.full(6, 2.0))
        speed = (out - previous) / params.dt
        assert np.all(speed <= np.asarray(params.velocity_limits) + 1e-9)
        previous = out
    # After 2 s the fastest motors (1 rad/s) have covered 2 rad at most; the slowest 1.2 rad.
    assert out[0] == pytest.approx(1.2, abs=1e-6)
    assert out[5] < 2.0


def test_shaper_must_start_from_measured_positions():
    with pytest.raises(RuntimeError, match="reset"):
        CommandShaper().step(np.zeros(6))


def test_watchdog_timings():
    dog = Watchdog(hold_after=0.25, passive_after=5.0)
    assert dog.mode(10.0, None) is ControlMode.PASSIVE
    assert dog.mode(10.0, 10.0) is ControlMode.ACTIVE
    assert dog.mode(10.2499, 10.0) is ControlMode.ACTIVE
    assert dog.mode(10.25, 10.0) is ControlMode.HOLD
    assert dog.mode(14.999, 10.0) is ControlMode.HOLD
    assert dog.mode(15.0, 10.0) is ControlMode.PASSIVE
    with pytest.raises(ValueError):
        Watchdog(hold_after=1.0, passive_after=0.5)


def run_loop(loop, t_end, measured, dt=0.005, t0=0.0):
    modes, commands = [], []
    t = t0
    while t < t_end - 1e-12:
        cmd = loop.tick(t, measured)
        modes.append(cmd.mode)
        commands.append(cmd)
        t += dt
    return modes, commands


def test_loop_goes_active_hold_passive_and_starts_bumpless():
    loop = ImpedanceCommandLoop()
    measured = joints_to_motors(np.array([0.3, -0.2, 0.1, 0.0, 0.4, -0.5]))
    # Never commanded: passive, zero gains.
    cmd = loop.tick(0.0, measured)
    assert cmd.mode is ControlMode.PASSIVE and not cmd.kp.any() and not cmd.kd.any()
    # First command far away: the first setpoint is the measured position moved by at most one ramp step.
    loop.set_target(np.zeros(6), now=1.0)
    cmd = loop.tick(1.0, measured)
    assert cmd.mode is ControlMode.ACTIVE
    max_step = np.asarray(defaults.VELOCITY_LIMITS) / defaults.CONTROL_RATE_HZ
    assert np.all(np.abs(cmd.position - measured) <= max_step + 1e-12)
    np.testing.assert_allclose(cmd.kp, defaults.KP)
    # No new command: ACTIVE until 0.25 s, HOLD (setpoint frozen, stiff) until 5 s, then PASSIVE.
    modes, commands = run_loop(loop, 6.1, measured, t0=1.005)
    t = 1.005 + 0.005 * np.arange(len(modes))
    assert all(m is ControlMode.ACTIVE for m, ti in zip(modes, t, strict=True) if ti < 1.2499)
    held = [c for c, ti in zip(commands, t, strict=True) if 1.2501 < ti < 5.999]
    assert held and all(c.mode is ControlMode.HOLD for c in held)
    assert all(np.array_equal(c.position, held[0].position) for c in held)
    assert all(c.mode is ControlMode.PASSIVE for c, ti in zip(commands, t, strict=True) if ti > 6.0001)


def test_reentry_from_hold_keeps_the_held_setpoint():
    loop = ImpedanceCommandLoop()
    measured = np.zeros(6)
    loop.set_target(np.full(6, 0.5), now=0.0)
    _, commands = run_loop(loop, 1.0, measured)
    held = commands[-1]
    assert held.mode is ControlMode.HOLD
    loop.set_target(held.position, now=1.0)  # command exactly the held setpoint (joint == motor space off the wrist)
    again = loop.tick(1.0, measured + 0.3)  # measured far off (e.g. sagging): must not jump to it
    assert again.mode is ControlMode.ACTIVE
    np.testing.assert_allclose(again.position[:4], held.position[:4], atol=1e-12)


def test_reentry_from_passive_restarts_at_measured():
    loop = ImpedanceCommandLoop()
    loop.set_target(np.zeros(6), now=0.0)
    run_loop(loop, 5.5, np.zeros(6))
    assert loop.mode is ControlMode.PASSIVE
    moved = np.full(6, 0.7)  # the arm was hand-guided while passive
    loop.set_target(moved, now=6.0)
    cmd = loop.tick(6.0, joints_to_motors(moved))
    np.testing.assert_allclose(cmd.position, joints_to_motors(moved))


def test_passive_teach_damping_is_damping_only():
    loop = ImpedanceCommandLoop(teach_damping=(0.5,) * 6)
    cmd = loop.tick(0.0, np.zeros(6))
    assert cmd.mode is ControlMode.PASSIVE
    assert not cmd.kp.any() and np.allclose(cmd.kd, 0.5)
