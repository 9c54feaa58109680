"""GoM8010Bus against the emulator on a pty: transactions, batches, units, every fault, counters and exceptions."""

from __future__ import annotations

import math
import threading

import pytest

from lerobot_iris.motors import (
    BusDisconnectedError,
    BusError,
    BusReplyError,
    BusTimeoutError,
    CRCError,
    MotorCommand,
    MotorError,
    MotorFaultError,
    MotorIdMismatchError,
    MotorStatus,
    encode_command,
    encode_feedback,
)
from lerobot_iris.motors.bus import GoM8010Bus, GoM8010BusConfig
from lerobot_iris.motors.emulator import EmulatorConfig, FaultKind, MotorEmulator

TEST_TIMEOUT_S = 0.05  # as in conftest: only faults ever wait it out

R = 6.33
Q_LSB_OUT = 6.2832 / 32768 / R  # one position LSB seen at the output


def test_ping_returns_output_side_state(emulator, bus):
    emulator.set_joint_positions([0.1, -0.2, 0.3, -0.4, 0.5, -0.6])
    for i, expected in enumerate([0.1, -0.2, 0.3, -0.4, 0.5, -0.6]):
        s = bus.ping(i)
        assert s.motor_id == i
        assert s.status == MotorStatus.BRAKE
        assert s.q == pytest.approx(expected, abs=Q_LSB_OUT)
        assert s.error is MotorError.OK and s.ok
        assert s.temperature == 35
        assert s.t_received >= s.t_sent and s.latency >= 0


def test_gear_ratio_is_applied_on_the_wire(emulator, bus):
    bus.command(0, q=1.0, dq=2.0, tau=6.33, kp=R * R * 1.0, kd=R * R * 0.1)
    wire = emulator.motor(0).command  # what the motor decoded: rotor side
    assert wire.status == MotorStatus.FOC
    assert wire.q == pytest.approx(R * 1.0, abs=2e-4)
    assert wire.dq == pytest.approx(R * 2.0, abs=0.025)
    assert wire.tau == pytest.approx(1.0, abs=1 / 256)
    assert wire.kp == pytest.approx(1.0, abs=1 / 1280)
    assert wire.kd == pytest.approx(0.1, abs=1 / 1280)


def test_gear_ratio_is_applied_to_feedback(emulator, bus):
    emulator.set_joint_positions([0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    s = bus.passive(2)
    assert s.q == pytest.approx(2.0, abs=Q_LSB_OUT)
    raw = emulator.motor(2).rotor_q(2.0)
    assert raw == pytest.approx(2.0 * R)
    # Torque reads back output side: the clamp is 23.7 N·m at the output, 3.744 N·m at the rotor.
    bus.command(2, tau=100.0)
    emulator.advance(0.002)
    assert bus.command(2, tau=100.0).tau == pytest.approx(23.7, abs=R / 256)


def test_position_control_through_the_bus(emulator, bus):
    target = [0.3, -0.5, 1.0, 0.0, -1.2, 2.0]
    for _ in range(100):  # 1 s of 100 Hz control, physics stepped deterministically between cycles
        results = bus.command_all([MotorCommand(i, q=target[i], kp=100.0, kd=4.0) for i in range(6)])
        emulator.advance(0.01)
    assert all(r.ok for r in results)
    for i, r in enumerate(bus.passive_all()):
        assert r.state.q == pytest.approx(target[i], abs=1e-3)
        assert emulator.true_motor_positions()[i] == pytest.approx(target[i], abs=1e-3)


def test_command_all_returns_one_result_per_motor_in_order(bus):
    cmds = [MotorCommand(i, status=MotorStatus.BRAKE) for i in (5, 3, 1, 0, 2, 4)]
    results = bus.command_all(cmds)
    assert [r.motor_id for r in results] == [5, 3, 1, 0, 2, 4]
    assert [r.state.motor_id for r in results] == [5, 3, 1, 0, 2, 4]
    assert all(r.ok and r.error is None for r in results)
    assert results[0].unwrap().motor_id == 5
    assert bus.cycle_latency().count == 1
    stats = bus.latency()
    assert stats.count == 6 and stats.p50 <= stats.p99 <= stats.max


FAULT_CASES = [
    (FaultKind.DROP_REPLY, BusTimeoutError, "timeouts"),
    (FaultKind.TRUNCATE_REPLY, BusTimeoutError, "truncated"),
    (FaultKind.BAD_CRC, BusReplyError, "crc_errors"),
    (FaultKind.WRONG_ID, BusReplyError, "wrong_id"),
    (FaultKind.ERROR_CODE, MotorFaultError, "faults"),
]


@pytest.mark.parametrize("kind, exc, counter", FAULT_CASES, ids=[c[0].value for c in FAULT_CASES])
def test_injected_reply_fault_is_detected_and_counted(emulator, bus, kind, exc, counter):
    emulator.inject(3, kind)
    with pytest.raises(exc) as info:
        bus.command(3, status=MotorStatus.BRAKE)
    assert info.value.motor_id == 3
    c = bus.counters(3)
    assert getattr(c, counter) == 1
    assert c.ok == 0
    # The bus recovers at once: the next transaction is clean and nothing stale is left on the line.
    assert bus.passive(3).motor_id == 3
    assert bus.counters(3).ok == 1
    if kind is FaultKind.BAD_CRC:
        assert isinstance(info.value.cause, CRCError)
    if kind is FaultKind.WRONG_ID:
        assert isinstance(info.value.cause, MotorIdMismatchError)
    if kind is FaultKind.ERROR_CODE:
        assert info.value.error in (1, 2, 3, 4) and info.value.state.motor_id == 3
    if exc is not MotorFaultError:
        assert c.failures == 1


@pytest.mark.parametrize("kind", list(FaultKind), ids=[k.value for k in FaultKind])
def test_faults_in_a_batch_are_reported_per_motor(emulator, bus, kind):
    emulator.inject(2, kind)
    results = bus.command_all([MotorCommand(i, status=MotorStatus.BRAKE) for i in range(6)])
    others = [r for r in results if r.motor_id != 2]
    assert all(r.ok for r in others), [r.error for r in others]
    r2 = results[2]
    if kind is FaultKind.ECHO:
        assert r2.ok and bus.counters(2).echoes == 1
    elif kind is FaultKind.ERROR_CODE:
        assert isinstance(r2.error, MotorFaultError) and r2.state is not None and r2.state.error != MotorError.OK
    else:
        assert isinstance(r2.error, BusTimeoutError | BusReplyError) and r2.state is None
        with pytest.raises(BusError):
            r2.unwrap()


@pytest.mark.parametrize(
    "code", [MotorError.OVER_TEMPERATURE, MotorError.OVER_CURRENT, MotorError.OVER_VOLTAGE, MotorError.ENCODER_FAULT]
)
def test_motor_error_codes_raise_motor_fault(emulator, bus, code):
    emulator.set_error(4, code)
    for _ in range(3):
        with pytest.raises(MotorFaultError) as info:
            bus.command(4, q=1.0, kp=10.0)
        assert info.value.motor_id == 4 and info.value.error is code
        assert info.value.state.error is code
        assert code.name in str(info.value)
    assert bus.counters(4).motor_errors == {int(code): 3}
    emulator.clear_faults(4)
    assert bus.passive(4).ok


def test_retry_recovers_a_dropped_reply(emulator):
    with GoM8010Bus(emulator.port, timeout_s=TEST_TIMEOUT_S, retries=2) as bus:
        emulator.inject(1, FaultKind.DROP_REPLY, count=2)
        assert bus.passive(1).motor_id == 1
        c = bus.counters(1)
        assert (c.retries, c.timeouts, c.ok, c.failures) == (2, 2, 1, 0)


def test_unknown_motor_id_times_out(bus):
    with pytest.raises(BusTimeoutError, match="motor 9: no reply"):
        bus.passive(9)
    assert bus.counters(9).timeouts == 1


def test_disconnect_and_reconnect(emulator, bus):
    assert bus.passive(0).ok
    emulator.disconnect()
    with pytest.raises(BusDisconnectedError):
        bus.passive(0)
    assert not bus.is_open
    results = bus.command_all([MotorCommand(i) for i in range(6)])
    assert all(isinstance(r.error, BusDisconnectedError) for r in results)
    with pytest.raises(BusDisconnectedError, match="not open"):
        bus.passive(0)
    emulator.reconnect()
    bus.config.port = emulator.port  # without a symlink the new pty may have another name
    bus.open()
    assert bus.passive(0).ok
    assert bus.disconnects == 1


def test_disconnect_in_a_batch_skips_the_rest(emulator, bus):
    emulator.disconnect()
    results = bus.command_all([MotorCommand(i) for i in range(6)])
    assert len(results) == 6
    assert all(isinstance(r.error, BusDisconnectedError) and not r.ok for r in results)
    assert len({id(r.error) for r in results}) == 1  # one failure, not six attempts


def test_opening_a_missing_port_is_a_typed_error(tmp_path):
    with pytest.raises(BusDisconnectedError, match="cannot open"):
        GoM8010Bus(str(tmp_path / "nope")).open()


def test_broadcast_executes_everywhere_without_reply(emulator, bus):
    bus.broadcast(q=0.5, kp=50.0, kd=2.0, status=MotorStatus.FOC)
    assert bus.passive(0).motor_id == 0  # no stray reply was left on the line
    for i in range(1, 6):
        cmd = emulator.motor(i).command
        assert cmd.id == 15 and cmd.status == MotorStatus.FOC and cmd.q == pytest.approx(0.5 * R, abs=2e-4)


def test_echoing_adapter_is_handled():
    with (
        MotorEmulator(plant="independent", realtime=False, echo=True) as emu,
        GoM8010Bus(emu.port, timeout_s=TEST_TIMEOUT_S) as bus,
    ):
        results = bus.command_all([MotorCommand(i, q=0.1) for i in range(6)])
        assert all(r.ok for r in results)
        assert [bus.counters(i).echoes for i in range(6)] == [1] * 6


def test_go2_crc_init():
    with MotorEmulator(plant="independent", realtime=False, crc_init=0x2CBB) as emu:
        with GoM8010Bus(emu.port, timeout_s=TEST_TIMEOUT_S, crc_init=0x2CBB) as bus:
            assert bus.passive(0).ok
        with GoM8010Bus(emu.port, timeout_s=TEST_TIMEOUT_S) as bus, pytest.raises(BusTimeoutError):
            bus.passive(0)  # a Go2 motor ignores standard frames (spec pitfall 9)


def test_socket_transport():
    with MotorEmulator(plant="independent", realtime=False, pty=False, socket_port=0) as emu:
        assert emu.port.startswith("socket://127.0.0.1:")
        with GoM8010Bus(emu.port, timeout_s=0.2) as bus:
            assert [r.ok for r in bus.passive_all()] == [True] * 6
            emu.inject(0, FaultKind.BAD_CRC)
            assert isinstance(bus.passive_all()[0].error, BusReplyError)
            emu.disconnect()
            with pytest.raises(BusDisconnectedError):
                for _ in range(3):
                    bus.passive(0)


def test_calibration_is_gated(emulator, bus):
    with pytest.raises(ValueError, match="calibration"):
        bus.command(0, status=MotorStatus.CALIBRATE)
    with pytest.raises(ValueError, match="confirm"):
        bus.calibrate_encoder(0)
    bus.calibrate_encoder(0, confirm=True)
    emulator_cmd = None
    for _ in range(200):  # the emulator latches it asynchronously; wait on the effect, not on a clock
        emulator_cmd = emulator.motor(0).command
        if emulator_cmd.status == MotorStatus.CALIBRATE:
            break
        threading.Event().wait(0.005)
    assert emulator_cmd.status == MotorStatus.CALIBRATE


def test_broadcast_id_is_not_a_transaction(bus):
    with pytest.raises(ValueError, match="broadcast"):
        bus.command(15)


def test_concurrent_callers_never_interleave(emulator, bus):
    emulator.set_joint_positions([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    bad: list[object] = []

    def worker(mid: int) -> None:
        for _ in range(200):
            s = bus.passive(mid)
            if s.motor_id != mid or abs(s.q - mid) > 1e-3:
                bad.append(s)

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert bad == []
    assert sum(bus.counters(i).ok for i in range(6)) == 1200


def test_config_validation():
    with pytest.raises(ValueError, match="unique"):
        GoM8010BusConfig(motor_ids=(1, 1))
    with pytest.raises(ValueError, match="unicast"):
        GoM8010BusConfig(motor_ids=(15,))
    with pytest.raises(ValueError, match="timeout"):
        GoM8010BusConfig(timeout_s=0)
    assert GoM8010Bus("loop://", retries=3).config.retries == 3


class FakeSerial:
    """A serial port whose reads return scripted chunks, to drive the resync logic byte by byte."""

    def __init__(self, chunks: list[bytes]) -> None:
        self.stream = bytearray(b"".join(chunks))
        self.written = bytearray()

    def reset_input_buffer(self) -> None:
        pass

    def write(self, data: bytes) -> int:
        self.written += data
        return len(data)

    def read(self, n: int) -> bytes:
        out = bytes(self.stream[:n])
        del self.stream[:n]
        return out

    @property
    def in_waiting(self) -> int:
        return len(self.stream)

    def close(self) -> None:
        pass


def _fake_bus(chunks: list[bytes]) -> GoM8010Bus:
    bus = GoM8010Bus(GoM8010BusConfig(port="fake", timeout_s=TEST_TIMEOUT_S))
    bus._ser = FakeSerial(chunks)
    return bus


REPLY_2 = encode_feedback(2, 0, 0.0, 0.0, 6.33, 40)


@pytest.mark.parametrize(
    "stream, counter",
    [
        (b"\x00\x13\x37" + REPLY_2, "header_errors"),  # junk before the header
        (b"\xfd\x00\xfd" + REPLY_2, "header_errors"),  # lone FD bytes that are not a header
        (b"\xfd\xee" + b"\x00" * 14 + REPLY_2, "crc_errors"),  # a false header, then the real reply
        (encode_command(2, 0, 0, 0, 0, 0, 0) + REPLY_2, "echoes"),  # our own command echoed back
        (encode_feedback(1, 0, 0, 0, 0, 30) + REPLY_2, "wrong_id"),  # a late reply of another motor, then ours
    ],
    ids=["junk", "lone-fd", "false-header", "echo", "late-reply-of-another-motor"],
)
def test_resync_on_the_reply_header(stream, counter):
    bus = _fake_bus([stream])
    s = bus.passive(2)
    assert s.motor_id == 2 and s.q == pytest.approx(1.0, abs=Q_LSB_OUT) and s.temperature == 40
    assert getattr(bus.counters(2), counter) >= 1


def test_truncated_reply_is_a_timeout_not_a_frame():
    bus = _fake_bus([REPLY_2[:9]])
    with pytest.raises(BusTimeoutError, match="truncated reply.*got 9"):
        bus.passive(2)
    assert bus.counters(2).truncated == 1


def test_stats_reset(emulator, bus):
    bus.passive_all()
    bus.reset_stats()
    assert bus.counters(0).ok == 0 and bus.latency().count == 0 and bus.cycle_latency().count == 0


def test_emulator_config_overrides():
    cfg = EmulatorConfig(plant="independent", realtime=False, temperatures=(30, 31, 32, 33, 34, 35))
    with MotorEmulator(cfg) as emu, GoM8010Bus(emu.port, timeout_s=TEST_TIMEOUT_S) as bus:
        assert [r.state.temperature for r in bus.passive_all()] == [30, 31, 32, 33, 34, 35]


def test_latency_ring_is_bounded_and_summarised():
    from lerobot_iris.motors.state import LatencyRing

    ring = LatencyRing(100)
    for i in range(1, 1001):
        ring.add(i / 1000)
    s = ring.stats()
    assert s.count == 1000  # every sample counted ...
    assert len(ring.values()) == 100  # ... but only the last 100 kept
    assert (s.p50, s.p99, s.max) == (0.95, 0.999, 1.0)
    assert s.mean == pytest.approx(0.9505)
    assert math.isnan(LatencyRing(4).stats().p50)
