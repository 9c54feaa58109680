"""Fixtures for the IRIS robot tests: an in-process emulator, a robot on it, and a spy on what the motors received.

The emulator runs its physics in real time (the robot's 200 Hz thread is real time too). Calibration files go to the
test's own folder (``calibration_dir``), never to LeRobot's home.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from lerobot_iris.control import IrisCalibration
from lerobot_iris.motors.emulator import EmulatorConfig, MotorEmulator
from lerobot_iris.motors.protocol import MotorStatus
from lerobot_iris.robots.iris import Iris, IrisConfig, registry

GEAR = 6.33
# Power-up encoder offsets (rotor rad): not absolute across power cycles, so homing must remove them.
ENCODER_OFFSETS = (3.1, -7.4, 12.9, 0.8, -2.2, 5.5)


@dataclass(frozen=True)
class Received:
    """One bus cycle as the six motors decoded it (rotor side, quantised), with the time the last one arrived."""

    t: float
    status: np.ndarray
    q_rotor: np.ndarray
    kp_rotor: np.ndarray
    kd_rotor: np.ndarray

    @property
    def raw(self) -> np.ndarray:
        """The commanded position as the robot's raw (output-side, encoder-offset) motor angles."""
        return self.q_rotor / GEAR

    @property
    def kp(self) -> np.ndarray:  # output side
        return self.kp_rotor * GEAR**2

    @property
    def kd(self) -> np.ndarray:
        return self.kd_rotor * GEAR**2

    @property
    def stiff(self) -> bool:
        return bool(np.all(self.status == MotorStatus.FOC) and np.any(self.kp_rotor > 0))

    def joints(self, calibration: IrisCalibration) -> np.ndarray:
        return calibration.raw_to_joints(self.raw)


class CommandRecorder:
    """Spies on the emulator's last motor: when it latches a command, the whole cycle has arrived; record all six.

    The robot commands the motors in id order every tick, and the emulator's IO thread handles frames one at a time,
    so at that moment every motor holds this cycle's command.
    """

    def __init__(self, emu: MotorEmulator):
        self.emu = emu
        self._lock = threading.Lock()
        self.cycles: list[Received] = []
        last = emu.motors[-1]
        original = last.latch

        def latch(cmd, _original=original):
            _original(cmd)
            self._record()

        last.latch = latch

    def _record(self) -> None:
        cmds = [m.command for m in self.emu.motors]
        rec = Received(
            time.perf_counter(),
            np.array([c.status for c in cmds]),
            np.array([c.q for c in cmds]),
            np.array([c.kp for c in cmds]),
            np.array([c.kd for c in cmds]),
        )
        with self._lock:
            self.cycles.append(rec)

    def since(self, t: float) -> list[Received]:
        with self._lock:
            return [c for c in self.cycles if c.t >= t]

    def clear(self) -> None:
        with self._lock:
            self.cycles.clear()

    def last(self) -> Received:
        with self._lock:
            return self.cycles[-1]


def wait_until(predicate: Callable[[], bool], timeout: float = 2.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.005)


def drive(robot: Iris, target, seconds: float, rate_hz: float = 50.0) -> float:
    """Send the same absolute target at ``rate_hz`` for ``seconds`` (as LeRobot's loops do); when the last one went."""
    action = {f"joint{i + 1}.pos": float(v) for i, v in enumerate(target)}
    last = time.perf_counter()
    end = last + seconds
    while time.perf_counter() < end:
        robot.send_action(action)
        last = time.perf_counter()
        time.sleep(1.0 / rate_hz)
    return last


@pytest.fixture(autouse=True)
def _clean_registry():
    """A test that fails half-way must not leave a teach request behind for the next robot on a reused pty name."""
    yield
    with registry._lock:
        registry._robots.clear()
        registry._teach_requests.clear()


@pytest.fixture
def make_emulator():
    """Start emulators with settings of the test's choice; stopped (and checked for thread errors) at teardown."""
    started: list[MotorEmulator] = []

    def make(**overrides) -> MotorEmulator:
        settings = {"plant": "independent", "encoder_offsets": ENCODER_OFFSETS, **overrides}
        if "motor_ids" in overrides and "encoder_offsets" not in overrides:
            settings["encoder_offsets"] = None
        emu = MotorEmulator(EmulatorConfig(**settings)).start()
        started.append(emu)
        return emu

    yield make
    for emu in started:
        emu.stop()
    for emu in started:
        assert emu.error is None, f"emulator thread failed: {emu.error!r}"


@pytest.fixture
def emulator(make_emulator) -> MotorEmulator:
    return make_emulator()


@pytest.fixture(params=[True, False], ids=["control-process", "control-thread"])
def make_robot(request, tmp_path):
    """Build ``Iris`` robots on a port; disconnected at teardown whatever the test did.

    Every robot test runs twice: the 200 Hz loop in its own process (the default) and as a thread of this process.
    """
    robots: list[Iris] = []

    def make(port: str, **overrides) -> Iris:
        settings = {
            "port": port,
            "id": "test_arm",
            "calibration_dir": tmp_path / "calibration",
            "disconnect_hold_s": 0.05,
            "disconnect_release_s": 0.1,
            "bus_timeout_s": 0.01,
            "control_process": request.param,
            **overrides,
        }
        robot = Iris(IrisConfig(**settings))
        robots.append(robot)
        return robot

    yield make
    for robot in robots:
        robot.disconnect()


@pytest.fixture
def robot(emulator, make_robot) -> Iris:
    """A connected robot, homed where the emulator's arm starts (all joints at zero)."""
    r = make_robot(emulator.port)
    r.connect(calibrate=False)
    r.calibrate_at_current_pose()
    return r
