"""The ``iris-emulator`` CLI as a user runs it: a separate process, a ready line, a bus on the symlink, SIGTERM."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_iris.motors import MotorCommand
from lerobot_iris.motors.bus import GoM8010Bus
from lerobot_iris.scripts.emulator import STATS_PREFIX

REPO = Path(__file__).resolve().parents[2]


def _launch(*args: str) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen(
        [sys.executable, "-m", "lerobot_iris.scripts.emulator", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=REPO,
    )


def _ready_line(proc: subprocess.Popen[str], limit_s: float = 60.0) -> str:
    ready, _, _ = select.select([proc.stdout], [], [], limit_s)
    if not ready:
        proc.kill()
        pytest.fail(f"emulator printed nothing; stderr: {proc.stderr.read()}")
    return proc.stdout.readline().strip()


def _terminate(proc: subprocess.Popen[str]) -> int:
    proc.send_signal(signal.SIGTERM)
    try:
        return proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise


@pytest.mark.parametrize("plant", ["independent", "arm"])
def test_cli_serves_on_a_symlink_until_sigterm(tmp_path, plant):
    link = tmp_path / "iris-bus"
    proc = _launch("--link", str(link), "--plant", plant, "--temperature", "41")
    try:
        line = _ready_line(proc)
        assert line.startswith(f"iris-emulator ready on {link} (pty /dev/pts/"), line
        assert line.endswith(f"6 motors, plant={plant}")
        assert link.is_symlink()
        with GoM8010Bus(str(link), timeout_s=0.2) as bus:
            results = bus.command_all([MotorCommand(i, q=0.0, kp=50.0, kd=2.0) for i in range(6)])
            assert [r.state.motor_id for r in results] == list(range(6))
            assert all(r.ok and r.state.temperature == 41 for r in results)
    finally:
        rc = _terminate(proc)
    assert rc == 0, proc.stderr.read()
    assert not link.exists() and not link.is_symlink()
    # After the ready line, exactly one more: the plant's stats. Over a session this short a loaded machine may not
    # have run a single physics step yet, so only their form is checked here (their values: the low-level eval test).
    rest = proc.stdout.read().splitlines()
    assert len(rest) == 1 and rest[0].startswith(STATS_PREFIX), rest
    stats = json.loads(rest[0].removeprefix(STATS_PREFIX))
    assert set(stats) == {"sim_time_s", "real_time_factor", "physics_overruns"}
    assert stats["sim_time_s"] >= 0 and stats["physics_overruns"] >= 0


def test_cli_socket_and_random_faults():
    proc = _launch("--no-pty", "--socket", "0", "--plant", "independent", "--fault-rate", "0.5", "--seed", "3")
    try:
        line = _ready_line(proc)
        url = line.split("ready on ")[1].split(",")[0]
        assert url.startswith("socket://127.0.0.1:")
        with GoM8010Bus(url, timeout_s=0.05) as bus:
            oks = [r.ok for _ in range(10) for r in bus.passive_all()]
        assert any(oks) and not all(oks)
    finally:
        rc = _terminate(proc)
    assert rc == 0


def test_cli_rejects_no_transport():
    proc = _launch("--no-pty")
    assert proc.wait(timeout=60) == 2
    assert "--socket" in proc.stderr.read()
