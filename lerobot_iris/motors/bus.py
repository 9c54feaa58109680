"""Driver for GO-M8010-6 motors on one half-duplex RS-485 bus, over pyserial, in OUTPUT-SHAFT units.

Where the numbers come from (``shared/reference/go_m8010_protocol.md``):
- 4 Mbaud 8N1, no flow control, 20 ms reply timeout: the vendor SDK's port set-up (§1, §7).
- strictly one request outstanding, reply matched by the id in its mode byte, no reply to id 15 (§1).
- resync on the ``FD EE`` reply header, which also skips an adapter echo of our ``FE EE`` command (§7, pitfall 7).
- gear ratio 6.33 (``queryGearRatio(GO_M8010_6)``): rotor = 6.33 · output for q and dq, tau_rotor = tau_out / 6.33,
  gains divided by 6.33² (§5). Rotor units stay inside this module and ``protocol``.
- ``TIOCSSERIAL`` is never required: WCH adapters lack it (pitfall 5); low-latency mode is tried and may fail.

The port is anything ``serial.serial_for_url`` opens: ``/dev/ttyUSB0``, a pty path, ``socket://127.0.0.1:PORT``.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import serial

from lerobot_iris.motors.errors import (
    BusDisconnectedError,
    BusError,
    BusReplyError,
    BusTimeoutError,
    MotorFaultError,
)
from lerobot_iris.motors.protocol import (
    BROADCAST_ID,
    COMMAND_LENGTH,
    FEEDBACK_HEADER,
    FEEDBACK_LENGTH,
    CRCError,
    FeedbackFrame,
    MotorError,
    MotorIdMismatchError,
    MotorStatus,
    decode_feedback,
    encode_command,
)
from lerobot_iris.motors.state import LatencyRing, LatencyStats, MotorCommand, MotorCounters, MotorResult, MotorState

__all__ = ["GO_M8010_GEAR_RATIO", "GoM8010Bus", "GoM8010BusConfig"]

logger = logging.getLogger(__name__)

try:  # pyserial's posix flush calls termios directly, and a hung-up tty raises termios.error (not an OSError)
    import termios

    _PORT_ERRORS: tuple[type[BaseException], ...] = (serial.SerialException, OSError, termios.error)
except ImportError:  # pragma: no cover - Windows
    _PORT_ERRORS = (serial.SerialException, OSError)

GO_M8010_GEAR_RATIO = 6.33  # queryGearRatio(GO_M8010_6) returns 6.33f (spec §5)
_MAX_UNICAST_ID = 14


@dataclass
class GoM8010BusConfig:
    """Settings of one bus. Defaults are the vendor SDK's (spec §1, §7) and IRIS's six motors with ids 0–5."""

    port: str = "/dev/ttyUSB0"
    motor_ids: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
    baudrate: int = 4_000_000
    timeout_s: float = 0.020  # SDK select() limit per reply
    retries: int = 0  # extra attempts per transaction; 0 keeps the worst case of a 200 Hz cycle bounded
    crc_init: int = 0x0000  # 0x2CBB for motors taken out of a Go2 (spec §4)
    gear_ratio: float = GO_M8010_GEAR_RATIO
    skip_echo: bool = True  # drop a read-back copy of our own command before the reply
    low_latency: bool = True  # try ASYNC_LOW_LATENCY; failure is logged, never fatal
    exclusive: bool = True  # flock the device so two processes cannot interleave transactions
    write_timeout_s: float = 0.1
    latency_window: int = 4096  # samples kept per latency ring

    def __post_init__(self) -> None:
        self.motor_ids = tuple(self.motor_ids)
        for i in self.motor_ids:
            if not 0 <= i <= _MAX_UNICAST_ID:
                raise ValueError(f"motor ids must be unicast ids 0..{_MAX_UNICAST_ID}, got {i}")
        if len(set(self.motor_ids)) != len(self.motor_ids):
            raise ValueError(f"motor ids must be unique on one bus, got {self.motor_ids}")
        if self.timeout_s <= 0:
            raise ValueError(f"timeout_s must be > 0, got {self.timeout_s}")
        if self.retries < 0:
            raise ValueError(f"retries must be >= 0, got {self.retries}")
        if self.gear_ratio <= 0:
            raise ValueError(f"gear_ratio must be > 0, got {self.gear_ratio}")


class GoM8010Bus:
    """One RS-485 bus of GO-M8010-6 motors. Thread-safe: one transaction at a time, guarded by a lock.

    Every value in and out is output-shaft side (rad, rad/s, N·m, N·m/rad, N·m·s/rad). ``command`` raises typed
    :class:`BusError` subclasses; ``command_all`` never raises for a single motor's failure and returns one
    :class:`MotorResult` per command instead, so a control loop can react per motor.
    """

    def __init__(self, port: str | GoM8010BusConfig, **overrides: object) -> None:
        config = port if isinstance(port, GoM8010BusConfig) else GoM8010BusConfig(port=port)
        self.config = dataclasses.replace(config, **overrides) if overrides else config
        r = self.config.gear_ratio
        self._r = r
        self._inv_r = 1.0 / r
        self._inv_r2 = 1.0 / (r * r)
        self._ser: serial.SerialBase | None = None
        self._lock = threading.Lock()
        self._rx = bytearray()
        self._counters = {i: MotorCounters() for i in range(BROADCAST_ID)}
        self._latency = {i: LatencyRing(self.config.latency_window) for i in range(BROADCAST_ID)}
        self._cycle = LatencyRing(self.config.latency_window)
        self.disconnects = 0

    # ------------------------------------------------------------------ connection
    @property
    def is_open(self) -> bool:
        return self._ser is not None

    def open(self) -> GoM8010Bus:
        """Open the port (idempotent). Raises :class:`BusDisconnectedError` if it cannot be opened."""
        with self._lock:
            if self._ser is not None:
                return self
            cfg = self.config
            try:
                ser = serial.serial_for_url(
                    cfg.port,
                    baudrate=cfg.baudrate,
                    bytesize=serial.EIGHTBITS,
                    parity=serial.PARITY_NONE,
                    stopbits=serial.STOPBITS_ONE,
                    timeout=cfg.timeout_s,
                    write_timeout=cfg.write_timeout_s,
                    exclusive=cfg.exclusive,
                )
            except (serial.SerialException, OSError, ValueError) as e:
                raise BusDisconnectedError(f"cannot open motor bus port {cfg.port!r}: {e}") from e
            if cfg.low_latency and hasattr(ser, "set_low_latency_mode"):
                try:
                    ser.set_low_latency_mode(True)
                except (OSError, ValueError, NotImplementedError, serial.SerialException) as e:
                    # ptys, sockets and WCH adapters have no TIOCSSERIAL; the bus still works, only slower on FTDI.
                    logger.debug("low-latency mode not available on %s: %s", cfg.port, e)
            self._ser = ser
            logger.info("opened GO-M8010-6 bus on %s at %d baud", cfg.port, cfg.baudrate)
            return self

    def close(self) -> None:
        with self._lock:
            self._close_port()

    def _close_port(self) -> None:
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except (serial.SerialException, OSError) as e:
                logger.debug("error while closing %s: %s", self.config.port, e)

    def __enter__(self) -> GoM8010Bus:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ public API
    def command(
        self,
        motor_id: int,
        q: float = 0.0,
        dq: float = 0.0,
        tau: float = 0.0,
        kp: float = 0.0,
        kd: float = 0.0,
        status: MotorStatus = MotorStatus.FOC,
    ) -> MotorState:
        """Send one command (output units) and return the motor's reply.

        Raises :class:`BusTimeoutError`, :class:`BusReplyError`, :class:`BusDisconnectedError`, or
        :class:`MotorFaultError` (its ``state`` holds the reply) when the motor reports a non-zero MError.
        """
        with self._lock:
            state = self._transact(motor_id, q, dq, tau, kp, kd, status)
        if state.error != MotorError.OK:
            raise MotorFaultError(motor_id, state.error, state)
        return state

    def passive(self, motor_id: int) -> MotorState:
        """Status 0 (BRAKE) with zero setpoints: the motor stops driving and still reports its state."""
        return self.command(motor_id, status=MotorStatus.BRAKE)

    ping = passive

    def command_all(self, commands: Sequence[MotorCommand]) -> list[MotorResult]:
        """Run one transaction per command, in order, and return one result per command (never raises BusError).

        After a disconnect the remaining motors are not attempted; their results carry the same error.
        """
        results: list[MotorResult] = []
        with self._lock:
            t0 = time.perf_counter()
            for i, c in enumerate(commands):
                try:
                    state = self._transact(c.motor_id, c.q, c.dq, c.tau, c.kp, c.kd, c.status)
                except BusDisconnectedError as e:
                    results.extend(MotorResult(x.motor_id, None, e) for x in commands[i:])
                    break
                except BusError as e:
                    results.append(MotorResult(c.motor_id, None, e))
                    continue
                err = None if state.error == MotorError.OK else MotorFaultError(c.motor_id, state.error, state)
                results.append(MotorResult(c.motor_id, state, err))
            self._cycle.add(time.perf_counter() - t0)
        return results

    def passive_all(self, motor_ids: Iterable[int] | None = None) -> list[MotorResult]:
        """Status-0 poll of every configured motor (or of ``motor_ids``)."""
        ids = self.config.motor_ids if motor_ids is None else tuple(motor_ids)
        return self.command_all([MotorCommand(i, status=MotorStatus.BRAKE) for i in ids])

    def broadcast(
        self,
        q: float = 0.0,
        dq: float = 0.0,
        tau: float = 0.0,
        kp: float = 0.0,
        kd: float = 0.0,
        status: MotorStatus = MotorStatus.BRAKE,
    ) -> None:
        """Send one command to id 15: every motor executes it and none replies (spec §1)."""
        frame = self._encode(BROADCAST_ID, q, dq, tau, kp, kd, status)
        with self._lock:
            ser = self._require_open()
            try:
                ser.write(frame)
            except _PORT_ERRORS as e:
                raise self._disconnected(BROADCAST_ID, e) from e

    def calibrate_encoder(self, motor_id: int, *, confirm: bool = False) -> None:
        """Start an encoder calibration (status 2). The motor must be unloaded; send nothing else for >= 5 s.

        Gated by ``confirm=True`` so a stray status value cannot start it; the reply, if any, is not awaited.
        """
        if not confirm:
            raise ValueError("encoder calibration needs confirm=True (motor unloaded, bus idle for >= 5 s after)")
        self._check_id(motor_id)
        frame = encode_command(
            motor_id, MotorStatus.CALIBRATE, 0.0, 0.0, 0.0, 0.0, 0.0, self.config.crc_init, allow_calibration=True
        )
        with self._lock:
            ser = self._require_open()
            try:
                ser.reset_input_buffer()
                ser.write(frame)
            except _PORT_ERRORS as e:
                raise self._disconnected(motor_id, e) from e
        logger.warning("encoder calibration started on motor %d", motor_id)

    # ------------------------------------------------------------------ statistics
    def counters(self, motor_id: int) -> MotorCounters:
        """A snapshot copy of one motor's counters."""
        with self._lock:
            c = self._counters[motor_id]
            return dataclasses.replace(c, motor_errors=dict(c.motor_errors))

    def latency(self, motor_id: int | None = None) -> LatencyStats:
        """Round-trip latency of successful transactions, of one motor or of all motors pooled."""
        with self._lock:
            if motor_id is not None:
                return self._latency[motor_id].stats()
            samples = [x for i in self.config.motor_ids for x in self._latency[i].values()]
            pooled = LatencyRing(max(1, len(samples)))
            for x in samples:
                pooled.add(x)
            return pooled.stats()

    def cycle_latency(self) -> LatencyStats:
        """Duration of ``command_all`` calls (one sample per batch)."""
        with self._lock:
            return self._cycle.stats()

    def reset_stats(self) -> None:
        with self._lock:
            for i in self._counters:
                self._counters[i] = MotorCounters()
                self._latency[i].clear()
            self._cycle.clear()

    # ------------------------------------------------------------------ internals
    def _check_id(self, motor_id: int) -> None:
        if not 0 <= motor_id <= _MAX_UNICAST_ID:
            raise ValueError(f"motor_id must be a unicast id 0..{_MAX_UNICAST_ID} (15 is broadcast), got {motor_id}")

    def _require_open(self) -> serial.SerialBase:
        ser = self._ser
        if ser is None:
            raise BusDisconnectedError(f"motor bus {self.config.port!r} is not open; call open() first")
        return ser

    def _disconnected(self, motor_id: int | None, e: BaseException) -> BusDisconnectedError:
        self.disconnects += 1
        self._close_port()
        logger.error("motor bus %s disconnected: %s", self.config.port, e)
        return BusDisconnectedError(f"motor bus {self.config.port!r} disconnected: {e}", motor_id)

    def _encode(self, motor_id: int, q: float, dq: float, tau: float, kp: float, kd: float, status: int) -> bytes:
        r = self._r
        return encode_command(
            motor_id,
            status,
            tau * self._inv_r,
            dq * r,
            q * r,
            kp * self._inv_r2,
            kd * self._inv_r2,
            self.config.crc_init,
        )

    def _transact(
        self, motor_id: int, q: float, dq: float, tau: float, kp: float, kd: float, status: int
    ) -> MotorState:
        """One request/reply with retries; caller holds the lock. Returns the state even when MError != OK."""
        self._check_id(motor_id)
        frame = self._encode(motor_id, q, dq, tau, kp, kd, status)
        ser = self._require_open()
        c = self._counters[motor_id]
        perf = time.perf_counter
        error: BusError | None = None
        for attempt in range(self.config.retries + 1):
            if attempt:
                c.retries += 1
            try:
                # Stale bytes (a late reply to an earlier, timed-out request) must not be read as this reply.
                ser.reset_input_buffer()
                t_sent = perf()
                ser.write(frame)
                fb, error = self._read_reply(ser, motor_id, frame, c)
            except _PORT_ERRORS as e:
                c.failures += 1
                raise self._disconnected(motor_id, e) from e
            if fb is not None:
                t_recv = perf()
                self._latency[motor_id].add(t_recv - t_sent)
                r = self._r
                code = fb.error
                c.last_temperature = fb.temperature
                if code:
                    c.faults += 1
                    c.motor_errors[code] = c.motor_errors.get(code, 0) + 1
                else:
                    c.ok += 1
                return MotorState(
                    motor_id,
                    fb.status,
                    fb.q * self._inv_r,
                    fb.dq * self._inv_r,
                    fb.tau * r,
                    fb.temperature,
                    MotorError(code),
                    fb.force,
                    t_sent,
                    t_recv,
                )
        c.failures += 1
        assert error is not None
        raise error

    def _read_reply(
        self, ser: serial.SerialBase, motor_id: int, sent: bytes, c: MotorCounters
    ) -> tuple[FeedbackFrame | None, BusError | None]:
        """Read until a valid reply of ``motor_id``, or fail. Returns (frame, None) or (None, error); no raise."""
        buf = self._rx
        buf.clear()
        deadline = time.perf_counter() + self.config.timeout_s
        timed_out = False
        crc_error: CRCError | None = None
        wrong_id: MotorIdMismatchError | None = None
        while True:
            need = self._scan(buf, sent, c)
            if need == 0:
                try:
                    fb = decode_feedback(bytes(buf[:FEEDBACK_LENGTH]), self.config.crc_init)
                except CRCError as e:
                    c.crc_errors += 1
                    crc_error = e
                    del buf[:1]
                    if buf.find(FEEDBACK_HEADER) < 0 and not ser.in_waiting:
                        # A motor sends one reply per request: once it arrived corrupt and nothing follows, waiting
                        # out the timeout would only delay the control loop. Bytes already waiting may hold the
                        # real reply behind a false header, so those are still scanned.
                        return None, BusReplyError(f"motor {motor_id}: corrupt reply ({e})", motor_id, e)
                    continue
                if fb.id != motor_id:
                    # Another motor's frame: most often its late reply to a request that timed out just before.
                    # Skip it and keep listening for ours; if ours never comes, the mismatch is the error.
                    c.wrong_id += 1
                    wrong_id = MotorIdMismatchError(
                        f"reply must come from motor {motor_id}, got one from motor {fb.id}"
                    )
                    del buf[:FEEDBACK_LENGTH]
                    continue
                return fb, None
            if timed_out or time.perf_counter() > deadline:
                break
            chunk = ser.read(need)
            buf += chunk
            if len(chunk) < need:
                timed_out = True  # pyserial returns short only at its timeout; scan what came, then give up
        timeout_ms = self.config.timeout_s * 1e3
        if buf[:2] == FEEDBACK_HEADER or buf == b"\xfd":
            c.truncated += 1
            return None, BusTimeoutError(
                f"motor {motor_id}: truncated reply, expected {FEEDBACK_LENGTH} bytes within {timeout_ms:.1f} ms, "
                f"got {len(buf)}",
                motor_id,
            )
        if wrong_id is not None:
            return None, BusReplyError(f"motor {motor_id}: {wrong_id}", motor_id, wrong_id)
        if crc_error is not None:
            return None, BusReplyError(f"motor {motor_id}: corrupt reply ({crc_error})", motor_id, crc_error)
        c.timeouts += 1
        return None, BusTimeoutError(f"motor {motor_id}: no reply within {timeout_ms:.1f} ms", motor_id)

    def _scan(self, buf: bytearray, sent: bytes, c: MotorCounters) -> int:
        """Drop echo and junk from the front of ``buf``; return how many more bytes a full frame needs (0: ready)."""
        skip_echo = self.config.skip_echo
        while True:
            n = len(buf)
            if n == 0:
                return FEEDBACK_LENGTH
            if skip_echo and buf[0] == 0xFE:
                m = n if n < COMMAND_LENGTH else COMMAND_LENGTH
                if buf[:m] == sent[:m]:
                    if m == COMMAND_LENGTH:
                        del buf[:COMMAND_LENGTH]
                        c.echoes += 1
                        continue
                    return COMMAND_LENGTH - m + FEEDBACK_LENGTH
            i = buf.find(FEEDBACK_HEADER)
            if i < 0:
                keep = 1 if buf[-1] == 0xFD else 0  # may be the first header byte of a frame still arriving
                if n > keep:
                    c.header_errors += 1
                    del buf[: n - keep]
                return FEEDBACK_LENGTH - keep
            if i > 0:
                c.header_errors += 1
                del buf[:i]
            return max(0, FEEDBACK_LENGTH - len(buf))
