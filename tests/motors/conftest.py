"""Fixtures for the motor tests: an emulator on a pty, driven in-process, and a bus opened on it."""

from __future__ import annotations

import pytest

from lerobot_iris.motors.bus import GoM8010Bus
from lerobot_iris.motors.emulator import EmulatorConfig, MotorEmulator

# Generous: only faults ever wait it out, and a loaded CI core must not turn a slow reply into a failure.
TEST_TIMEOUT_S = 0.05


@pytest.fixture
def emulator():
    """Six motors on the independent plant with manual physics (``advance``), so tests are deterministic."""
    with MotorEmulator(EmulatorConfig(plant="independent", realtime=False)) as emu:
        yield emu
        assert emu.error is None, f"emulator thread failed: {emu.error!r}"


@pytest.fixture
def bus(emulator):
    with GoM8010Bus(emulator.port, timeout_s=TEST_TIMEOUT_S) as b:
        yield b
