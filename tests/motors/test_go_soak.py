"""Soak: 50,000 transactions through the pty with 1 % random faults; nothing misattributed, nothing untyped escapes.

Every motor carries a signature no other motor can produce: its encoder offset puts its position in its own band
(motor i reads about 16·(i+1) rad at the output) and its temperature is 40 + i. A reply accepted for the wrong motor,
or a stale reply of another motor, would show up as a signature mismatch.
"""

from __future__ import annotations

import random

from lerobot_iris.motors import BusError, MotorCommand, MotorFaultError, MotorStatus
from lerobot_iris.motors.bus import GoM8010Bus
from lerobot_iris.motors.emulator import EmulatorConfig, MotorEmulator

TRANSACTIONS = 50_000
R = 6.33
OFFSETS = tuple(100.0 * (i + 1) for i in range(6))  # rotor rad
TEMPS = tuple(40.0 + i for i in range(6))


def test_soak_no_misattribution_under_random_faults():
    cfg = EmulatorConfig(
        plant="independent", realtime=False, encoder_offsets=OFFSETS, temperatures=TEMPS, fault_rate=0.01, seed=2024
    )
    rng = random.Random(5)
    seen_ok = [0] * 6
    errors: dict[str, int] = {}
    mismatches: list[tuple[int, object]] = []
    done = 0
    with MotorEmulator(cfg) as emu, GoM8010Bus(emu.port, timeout_s=0.02, retries=1) as bus:
        while done < TRANSACTIONS:
            if rng.random() < 0.1:
                # Some single transactions too, through the raising API: only BusError subclasses may escape.
                mid = rng.randrange(6)
                try:
                    results = [(mid, bus.passive(mid), None)]
                except MotorFaultError as e:
                    results = [(mid, e.state, e)]
                except BusError as e:
                    results = [(mid, None, e)]
                done += 1
            else:
                order = rng.sample(range(6), 6)
                cmds = [
                    MotorCommand(
                        i,
                        q=rng.uniform(-1, 1),
                        kp=rng.uniform(0, 50),
                        kd=rng.uniform(0, 2),
                        status=rng.choice((MotorStatus.BRAKE, MotorStatus.FOC)),
                    )
                    for i in order
                ]
                results = [(r.motor_id, r.state, r.error) for r in bus.command_all(cmds)]
                assert [r[0] for r in results] == order
                done += 6
            for mid, state, err in results:
                if err is not None:
                    assert isinstance(err, BusError), f"untyped error {err!r}"
                    assert err.motor_id == mid
                    errors[type(err).__name__] = errors.get(type(err).__name__, 0) + 1
                if state is not None:
                    if (
                        state.motor_id != mid
                        or state.temperature != TEMPS[mid]
                        or abs(state.q - OFFSETS[mid] / R) > 0.01
                    ):
                        mismatches.append((mid, state))
                    seen_ok[mid] += 1
        assert emu.error is None
        counters = [bus.counters(i) for i in range(6)]
    assert mismatches == []
    assert done >= TRANSACTIONS
    assert all(n > TRANSACTIONS // 6 * 0.95 for n in seen_ok), seen_ok
    # Every kind of injected fault was met and counted (1 % of ~50k replies ≈ 80 of each kind).
    total = {
        k: sum(getattr(c, k) for c in counters)
        for k in ("timeouts", "truncated", "crc_errors", "wrong_id", "echoes", "faults", "retries")
    }
    assert all(v > 0 for v in total.values()), total
    assert errors.get("MotorFaultError", 0) > 0
