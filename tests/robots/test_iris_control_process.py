"""The 200 Hz loop in its own process: where it runs, and that the arm is made safe when either process dies."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from conftest import CommandRecorder, drive, wait_until

from lerobot_iris.control import SafetyError
from lerobot_iris.control.defaults import SAFE_DAMPING

only_the_process_backend = pytest.mark.parametrize("make_robot", [True], indirect=True, ids=["control-process"])


def _phases(cycles) -> list[str]:
    phases: list[str] = []
    for c in cycles:
        phase = "stiff" if c.stiff else ("damping" if np.any(c.kd_rotor) else "passive")
        if not phases or phases[-1] != phase:
            phases.append(phase)
    return phases


def _alive(pid: int) -> bool:
    """Running, not a zombie (the control process is a child of multiprocessing's forkserver, which reaps it)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@only_the_process_backend
def test_the_loop_runs_in_a_process_of_its_own_that_ends_with_disconnect(robot):
    pid = robot.control.pid
    assert pid != os.getpid() and robot.control.running
    drive(robot, [0.2] * 6, 0.2)
    wait_until(lambda: robot.control_stats().ticks > 20, timeout=10.0, what="20 ticks of the control process")
    robot.disconnect()
    wait_until(lambda: not _alive(pid), timeout=3.0, what="the control process to end")


@only_the_process_backend
def test_the_loops_process_keeps_its_import_time_heap_out_of_garbage_collection(robot):
    # LeRobot and torch come with ~350,000 objects; a full collection of them would stop the loop for ~250 ms.
    assert robot.control.objects_out_of_gc > 100_000


@only_the_process_backend
def test_a_dead_control_process_is_a_safety_error_and_the_arm_gets_damping_from_the_robot_process(emulator, robot):
    rec = CommandRecorder(emulator)
    drive(robot, [0.5] * 6, 0.3)
    assert rec.last().stiff
    os.kill(robot.control.pid, signal.SIGKILL)
    time.sleep(0.1)
    t_kill = time.perf_counter()
    with pytest.raises(SafetyError, match=r"control process exited.*damping only was sent"):
        robot.get_observation()
    last = rec.last()
    assert last.t >= t_kill and not np.any(last.kp_rotor)
    np.testing.assert_allclose(last.kd, SAFE_DAMPING, rtol=0.02)
    with pytest.raises(SafetyError):
        robot.send_action({f"joint{i}.pos": 0.0 for i in range(1, 7)})
    robot.disconnect()  # still a clean teardown
    assert not robot.is_connected


_ROBOT_PROCESS = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from lerobot_iris.robots.iris import Iris, IrisConfig
    robot = Iris(IrisConfig(port=sys.argv[1], id="crash", calibration_dir=Path(sys.argv[2]), disconnect_hold_s=0.2,
                            disconnect_release_s=0.3))
    robot.connect(calibrate=False)
    robot.calibrate_at_current_pose()
    print(robot.control.pid, flush=True)
    while True:  # a policy loop at 30 Hz, until it is killed
        robot.send_action({f"joint{i}.pos": 0.4 for i in range(1, 7)})
        time.sleep(1 / 30)
    """
)


@pytest.mark.slow
def test_when_the_robot_process_is_killed_the_control_process_stops_the_arm_as_a_disconnect_does(emulator, tmp_path):
    rec = CommandRecorder(emulator)
    robot_process = subprocess.Popen(
        [sys.executable, "-c", _ROBOT_PROCESS, emulator.port, str(tmp_path / "cal")],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        control_pid = int(robot_process.stdout.readline())
        wait_until(lambda: rec.cycles and rec.last().stiff, timeout=10.0, what="the arm to be driven")
        time.sleep(0.2)
        robot_process.kill()  # SIGKILL: no atexit, no disconnect() in the robot's process
        robot_process.wait(timeout=5.0)
        t_kill = time.perf_counter()
        wait_until(lambda: not _alive(control_pid), timeout=5.0, what="the control process to end")
    finally:
        if robot_process.poll() is None:
            robot_process.kill()
    after = rec.since(t_kill)
    assert _phases(after) in (["stiff", "damping", "passive"], ["damping", "passive"]), _phases(after)
    n = len(rec.cycles)
    time.sleep(0.05)
    assert len(rec.cycles) == n, "commands after the control process ended"


def _realtime_allowed() -> bool:
    """Whether this machine lets a thread of ours take SCHED_FIFO (tried on a throwaway thread)."""
    import threading

    allowed = []

    def probe():
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
            allowed.append(True)
        except OSError:
            allowed.append(False)

    thread = threading.Thread(target=probe)
    thread.start()
    thread.join()
    return allowed[0]


def test_the_loop_takes_the_real_time_priority_where_allowed_and_none_when_not_asked(emulator, make_robot):
    asked = make_robot(emulator.port, realtime_priority=60)
    asked.connect(calibrate=False)
    assert asked.control.scheduling == ("SCHED_FIFO 60" if _realtime_allowed() else "normal")
    asked.disconnect()
    plain = make_robot(emulator.port, realtime_priority=None)
    plain.connect(calibrate=False)
    assert plain.control.scheduling == "normal"


@pytest.mark.parametrize("priority", [0, 100, -5])
def test_a_real_time_priority_outside_1_to_99_is_refused(priority):
    from lerobot_iris.robots.iris import IrisConfig

    with pytest.raises(ValueError, match="realtime_priority must be 1-99"):
        IrisConfig(port="/dev/null", realtime_priority=priority)


@only_the_process_backend
def test_from_a_daemonic_process_the_loop_runs_as_a_thread(emulator, make_robot, monkeypatch):
    import multiprocessing
    from types import SimpleNamespace

    from lerobot_iris.robots.iris.control_thread import IrisControlThread

    # multiprocessing forbids children of daemonic processes (e.g. a robot built inside a multiprocessing worker).
    monkeypatch.setattr(multiprocessing, "current_process", lambda: SimpleNamespace(daemon=True))
    robot = make_robot(emulator.port)
    robot.connect(calibrate=False)
    assert isinstance(robot.control, IrisControlThread) and robot.control.running
