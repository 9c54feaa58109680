"""The emulator on its own: frame acceptance rules, the in-motor law, plants, offsets, faults, and light imports."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time

import pytest
import serial

from lerobot_iris.motors import MotorCommand, MotorError, MotorFaultError, MotorStatus, decode_feedback, encode_command
from lerobot_iris.motors.bus import GoM8010Bus
from lerobot_iris.motors.emulator import (
    OVER_TEMPERATURE_C,
    EmulatorConfig,
    IndependentMotorsPlant,
    MotorEmulator,
)
from lerobot_iris.motors.emulator.server import MAX_CATCH_UP_S

TEST_TIMEOUT_S = 0.05
R = 6.33


def _raw_exchange(port: str, data: bytes, expect: int, wait_s: float = 0.1) -> bytes:
    """Write raw bytes, read what comes back (up to ``expect`` bytes or ``wait_s`` of silence)."""
    with serial.serial_for_url(port, baudrate=4_000_000, timeout=wait_s) as ser:
        ser.reset_input_buffer()
        ser.write(data)
        return ser.read(expect) if expect else ser.read(64)


def test_only_valid_frames_for_own_ids_are_answered(emulator):
    port = emulator.port
    good = encode_command(1, MotorStatus.BRAKE, 0, 0, 0, 0, 0)
    bad_crc = good[:-1] + bytes([good[-1] ^ 0x80])
    a1_style = b"\xfe\xee" + bytes(32)  # A1/B1 frames share the header but are 34 bytes with a CRC32
    other_id = encode_command(9, MotorStatus.BRAKE, 0, 0, 0, 0, 0)
    for junk in (bad_crc, good[:16], a1_style, other_id, b"\x00" * 40):
        assert _raw_exchange(port, junk, 0, wait_s=0.05) == b""
    assert emulator.replies_sent == 0 and emulator.frames_rejected >= 3
    reply = _raw_exchange(port, b"\x13\x37" + bad_crc[:5] + good, 16)  # junk, then a real frame: resynced
    assert decode_feedback(reply, expected_id=1).status == MotorStatus.BRAKE


def test_broadcast_is_executed_but_not_answered(emulator):
    frame = encode_command(15, MotorStatus.FOC, 0.0, 0.0, R * 0.25, 1.0, 0.05)
    assert _raw_exchange(emulator.port, frame, 0, wait_s=0.05) == b""
    assert all(m.command.status == MotorStatus.FOC and m.commands_received == 1 for m in emulator.motors)
    emulator.advance(3.0)
    assert emulator.true_motor_positions() == pytest.approx([0.25] * 6, abs=2e-3)


def test_in_motor_law_matches_the_formula(emulator, bus):
    # Rotor law: tau_r = tau + kp (q_des - q_r) + kd (dq_des - dq_r); output torque = 6.33 tau_r.
    emulator.set_joint_positions([0.0, 0.1, 0.0, 0.0, 0.0, 0.0])
    bus.command(1, q=0.2, dq=0.0, tau=0.5, kp=10.0, kd=0.0)
    m = emulator.motor(1)
    cmd = m.command
    expected = R * (cmd.tau + cmd.kp * (cmd.q - R * 0.1))
    assert m.torque(0.1, 0.0, 0.0) == pytest.approx(expected)
    assert expected == pytest.approx(0.5 + 10.0 * 0.1, abs=0.02)  # = tau_out + kp_out Δq at the output


def test_torque_is_clamped_at_the_output(emulator, bus):
    bus.command(0, tau=-500.0)
    assert emulator.motor(0).torque(0.0, 0.0, 0.0) == -23.7
    custom = MotorEmulator(plant="independent", realtime=False, torque_limit=5.0)
    assert custom.motors[0].torque_limit == 5.0


def test_encoder_offset_is_not_absolute():
    offsets = (100.0, -50.0, 0.0, 3.0, 7.0, -1.5)
    with (
        MotorEmulator(
            plant="independent",
            realtime=False,
            encoder_offsets=offsets,
            initial_positions=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6),
        ) as emu,
        GoM8010Bus(emu.port, timeout_s=TEST_TIMEOUT_S) as bus,
    ):
        for i, r in enumerate(bus.passive_all()):
            assert r.state.q == pytest.approx(0.1 * (i + 1) + offsets[i] / R, abs=1e-4)
        assert emu.true_joint_positions() == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
        # Holding the reported position keeps the shaft where it is: the law works in the motor's own frame.
        q0 = bus.passive(0).q
        bus.command(0, q=q0, kp=200.0, kd=5.0)
        emu.advance(1.0)
        assert emu.true_motor_positions()[0] == pytest.approx(0.1, abs=1e-3)


def _spin_then_brake(brake_damping: float) -> float:
    with (
        MotorEmulator(plant="independent", realtime=False, brake_damping=brake_damping) as emu,
        GoM8010Bus(emu.port, timeout_s=TEST_TIMEOUT_S) as bus,
    ):
        bus.command(0, dq=3.0, kd=2.0)
        emu.advance(1.0)
        v_spin = emu.true_motor_velocities()[0]
        bus.passive(0)
        emu.advance(0.2)
        return emu.true_motor_velocities()[0] / v_spin


def test_brake_status_is_free_by_default_and_optionally_damped():
    free = _spin_then_brake(0.0)
    damped = _spin_then_brake(1.0)
    # Free shaft: only the plant's own viscous damping (0.1/0.02 = 5 1/s) acts, exp(-5·0.2) ≈ 0.37.
    assert free == pytest.approx(math.exp(-0.2 * 0.1 / 0.02), rel=0.02)
    assert damped < 0.05


def test_over_temperature_trips_at_90_c(emulator, bus):
    emulator.set_temperature(2, OVER_TEMPERATURE_C)
    with pytest.raises(MotorFaultError) as info:
        bus.command(2, q=1.0, kp=100.0)
    assert info.value.error is MotorError.OVER_TEMPERATURE and info.value.state.temperature == 90
    emulator.advance(0.5)
    assert emulator.true_motor_positions()[2] == 0.0  # protection: no torque
    emulator.set_temperature(2, lambda t: 40.0 + t)  # an injectable model of sim time
    emulator.advance(1.0)
    assert bus.passive(2).temperature == 41


def test_stuck_motor_freezes_and_recovers(emulator, bus):
    emulator.set_joint_positions([0.0, 0.0, 0.0, 0.4, 0.0, 0.0])
    emulator.set_stuck(3)
    for _ in range(50):
        s = bus.command(3, q=1.5, kp=100.0, kd=4.0)
        emulator.advance(0.02)
    assert s.q == pytest.approx(0.4, abs=1e-4) and s.dq == 0.0 and s.tau == 0.0
    assert emulator.true_motor_positions()[3] == pytest.approx(0.4)
    emulator.clear_faults(3)
    for _ in range(50):
        bus.command(3, q=1.5, kp=100.0, kd=4.0)
        emulator.advance(0.02)
    assert bus.passive(3).q == pytest.approx(1.5, abs=1e-3)


def test_random_faults_are_seeded():
    def run(seed: int) -> list[bool]:
        with (
            MotorEmulator(plant="independent", realtime=False, fault_rate=0.3, seed=seed) as emu,
            GoM8010Bus(emu.port, timeout_s=TEST_TIMEOUT_S) as bus,
        ):
            return [r.ok for _ in range(5) for r in bus.passive_all()]

    a = run(7)
    assert a == run(7)
    assert not all(a) and any(a)


def test_independent_plant_dynamics():
    plant = IndependentMotorsPlant(2, inertia=0.5, damping=0.0, dt=1e-3)
    for _ in range(1000):
        plant.step([1.0, 0.0])
    assert plant.motor_velocities() == pytest.approx([2.0, 0.0])  # ω = τ t / I
    assert plant.motor_positions()[0] == pytest.approx(1.0, rel=2e-3)  # θ = τ t² / 2I
    with pytest.raises(ValueError, match="2 positions"):
        plant.set_joint_positions([0.0])


def test_realtime_physics_thread_moves_the_motor():
    with MotorEmulator(plant="independent") as emu, GoM8010Bus(emu.port, timeout_s=0.2) as bus:
        while emu.sim_time < 5.0:  # bounded by simulated time (~0.25 s needed), never by a wall-clock assertion
            s = bus.command(5, q=0.8, kp=100.0, kd=4.0)
            if abs(s.q - 0.8) < 1e-3:
                break
        assert s.q == pytest.approx(0.8, abs=1e-3)
        assert emu.sim_time > 0


def wait_for_physics(emu: MotorEmulator, timeout_s: float = 10.0) -> None:
    """Until the physics thread has run long enough to report its real-time factor (a generous bound, not a timing)."""
    deadline = time.monotonic() + timeout_s
    while emu.real_time_factor() is None:
        assert time.monotonic() < deadline, f"the emulator's physics thread reported no progress in {timeout_s} s"
        time.sleep(0.01)


def test_a_stalled_physics_thread_catches_up_and_a_long_stall_is_counted():
    """Holding the plant lock stalls the physics thread as a busy core would. A short stall is caught up (simulated
    time back on the wall clock, no overrun); one longer than MAX_CATCH_UP_S is dropped and counted."""
    with MotorEmulator(plant="independent", pty=False, socket_port=0) as emu:
        wait_for_physics(emu)
        with emu._plant_lock:
            stalled_at = emu.sim_time
            time.sleep(0.1)
        time.sleep(0.2)
        assert emu.physics_overruns == 0
        # Caught up: over the 0.3 s since the stall began, about 0.3 s was simulated (not the 0.2 s after it).
        assert emu.sim_time - stalled_at > 0.25
        with emu._plant_lock:
            time.sleep(MAX_CATCH_UP_S + 0.3)
        deadline = time.monotonic() + 5.0
        while emu.physics_overruns == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert emu.physics_overruns >= 1
        assert emu.real_time_factor() < 1.0


def test_a_busy_python_thread_does_not_slow_the_emulated_arm():
    """A CPU-bound thread in the emulator's process competes for the GIL. The physics thread must still keep simulated
    time on the wall clock (it used to hand the GIL over after every 1 ms step, and ran at ~0.2x real time)."""
    stop = threading.Event()

    def busy():
        n = 0
        while not stop.is_set():
            n += 1

    with MotorEmulator(plant="independent", pty=False, socket_port=0) as emu:
        wait_for_physics(emu)
        hog = threading.Thread(target=busy, daemon=True)
        t0, sim0 = time.perf_counter(), emu.sim_time
        hog.start()
        try:
            time.sleep(2.0)
        finally:
            stop.set()
            hog.join()
        factor = (emu.sim_time - sim0) / (time.perf_counter() - t0)
    assert factor > 0.6, f"simulated {factor:.2f} s per wall-clock second with a busy thread beside the emulator"


def test_config_validation():
    with pytest.raises(ValueError, match="one per motor"):
        EmulatorConfig(encoder_offsets=(1.0,))
    with pytest.raises(ValueError, match="fault_rate"):
        EmulatorConfig(fault_rate=2.0)
    with pytest.raises(ValueError, match="unique"):
        EmulatorConfig(motor_ids=(0, 0))
    with pytest.raises(ValueError, match="unknown plant"):
        MotorEmulator(plant="spring")


def test_symlink_is_created_and_removed(tmp_path):
    link = tmp_path / "iris-bus"
    with MotorEmulator(plant="independent", realtime=False, link=str(link)) as emu:
        assert emu.port == str(link) and os.path.realpath(link) == emu.pty_name
        with GoM8010Bus(str(link), timeout_s=TEST_TIMEOUT_S) as bus:
            assert bus.passive(0).ok
    assert not link.exists() and not link.is_symlink()


def test_importing_the_package_is_light():
    code = (
        "import sys, lerobot_iris.motors as m; "
        "assert 'mujoco' not in sys.modules; assert 'lerobot_iris.motors.bus' not in sys.modules; "
        "m.MotorCommand(0); import lerobot_iris.motors.emulator; assert 'mujoco' not in sys.modules; "
        "from lerobot_iris.motors import GoM8010Bus, MotorEmulator; print('ok')"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_arm_plant_holds_and_moves_through_the_bus():
    home = (0.2, -0.3, 0.4, 0.1, 0.3, -0.2)
    with (
        MotorEmulator(plant="arm", realtime=False, initial_positions=home) as emu,
        GoM8010Bus(emu.port, timeout_s=TEST_TIMEOUT_S) as bus,
    ):
        m0 = [r.state.q for r in bus.passive_all()]
        assert m0 == pytest.approx(emu.true_motor_positions(), abs=1e-3)  # reports are the actuator lengths
        assert m0[:4] == pytest.approx(list(home[:4]), abs=1e-3)  # motors 1-4 drive joints 1-4 directly
        target = list(m0)
        target[4] += 0.3  # turn motor5 only: the differential moves both wrist joints
        for _ in range(300):
            results = bus.command_all([MotorCommand(i, q=target[i], kp=320.0, kd=4.0) for i in range(6)])
            emu.advance(0.01)
        assert all(r.ok for r in results)
        q = [r.state.q for r in bus.passive_all()]
        assert q[4] == pytest.approx(target[4], abs=0.02)
        assert q[0] == pytest.approx(target[0], abs=0.02)
        joints = emu.true_joint_positions()
        assert joints[4] != pytest.approx(home[4], abs=0.05) and joints[5] != pytest.approx(home[5], abs=0.05)
