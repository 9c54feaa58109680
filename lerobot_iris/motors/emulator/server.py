"""MotorEmulator: six virtual GO-M8010-6 motors on one emulated bus, byte-exact on the wire, with a physics thread.

Bus rules follow ``shared/reference/go_m8010_protocol.md`` §7: only 17-byte ``FE EE`` frames with a valid CRC and
an id that a motor owns (or 15, broadcast) are accepted, everything else is ignored silently (the protocol has no
NAK); a broadcast is executed by every motor and answered by none. Physics runs at the plant's step (1 ms) in real
time, or only when a test calls :meth:`MotorEmulator.advance` (``realtime=False``, fully deterministic).
"""

from __future__ import annotations

import dataclasses
import logging
import random
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from lerobot_iris.motors.emulator.plant import Plant, make_plant
from lerobot_iris.motors.emulator.transport import PtyTransport, SocketTransport, Transport
from lerobot_iris.motors.emulator.virtual_motor import FaultKind, VirtualMotor
from lerobot_iris.motors.protocol import (
    BROADCAST_ID,
    COMMAND_HEADER,
    COMMAND_LENGTH,
    CommandFrame,
    MotorError,
    ProtocolError,
    decode_command,
)

__all__ = ["EmulatorConfig", "MotorEmulator"]

logger = logging.getLogger(__name__)

# Faults drawn by ``fault_rate``: the reply-level ones (persistent faults would end a soak, not test it).
_RANDOM_FAULTS = tuple(FaultKind)
# How far the physics thread may fall behind the wall clock and still catch up in a burst (at ~50 µs a step, 0.25 s of
# debt costs ~12 ms). Beyond it the debt is dropped and counted in ``physics_overruns``.
MAX_CATCH_UP_S = 0.25
# How long a catch-up burst runs before it hands the GIL over. Handing it over after every step made a burst crawl
# whenever another Python thread of the process was busy: each hand-over can cost CPython's 5 ms switch interval, for
# 1 ms of simulated time, so the plant ran at a fifth of real time or less. A slice of ~20 steps keeps the burst fast
# and adds at most this much to a reply's wait, well inside the driver's 20 ms timeout. (The MuJoCo plant still
# releases the GIL inside every mj_step, so beside a busy thread it ran at ~0.5x: iris-emulator gives it a process.)
CATCH_UP_SLICE_S = 0.001


@dataclass
class EmulatorConfig:
    """Emulator settings. Positions are output side (rad); encoder offsets rotor side (rad), as the motor counts."""

    motor_ids: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
    plant: str = "arm"  # "arm" (MuJoCo IRIS model) or "independent"; ignored when a Plant is passed in
    gear_ratio: float = 6.33
    torque_limit: float = 23.7  # N·m at the output, GO-M8010-6 peak (iris_facts §3)
    encoder_offsets: tuple[float, ...] | None = None  # rotor rad added to 6.33·q; None = 0 (absolute)
    initial_positions: tuple[float, ...] | None = None  # joint rad; None = the plant's zero pose
    temperatures: float | tuple[float | Callable[[float], float], ...] = 35.0  # °C, or f(sim time) per motor
    brake_damping: float = 0.0  # N·m·s/rad at the output in status 0; 0 = free shaft
    force: int = 0
    reply_delay_s: float = 0.0
    crc_init: int = 0
    echo: bool = False  # echo every command before its reply, as a half-duplex adapter that hears itself
    fault_rate: float = 0.0  # probability that a reply gets a random reply-level fault
    seed: int = 0
    realtime: bool = True
    pty: bool = True
    link: str | None = None  # symlink to the pty slave
    socket_port: int | None = None  # also serve on socket://127.0.0.1:PORT (0 = any free port)

    def __post_init__(self) -> None:
        self.motor_ids = tuple(self.motor_ids)
        n = len(self.motor_ids)
        if len(set(self.motor_ids)) != n or any(not 0 <= i <= 14 for i in self.motor_ids):
            raise ValueError(f"motor ids must be unique unicast ids 0..14, got {self.motor_ids}")
        for name in ("encoder_offsets", "initial_positions"):
            v = getattr(self, name)
            if v is not None and len(v) != n:
                raise ValueError(f"{name} must have {n} values (one per motor), got {len(v)}")
        if not isinstance(self.temperatures, int | float) and len(self.temperatures) != n:
            raise ValueError(f"temperatures must be one value or {n}, got {len(self.temperatures)}")
        if not 0.0 <= self.fault_rate <= 1.0:
            raise ValueError(f"fault_rate must be in [0, 1], got {self.fault_rate}")
        if not self.pty and self.socket_port is None:
            raise ValueError("the emulator needs a pty or a socket port to serve on")


class MotorEmulator:
    """Virtual motors behind a pty and/or a loopback socket. Use as a context manager or ``start()``/``stop()``."""

    def __init__(
        self, config: EmulatorConfig | None = None, *, plant: Plant | str | None = None, **overrides: object
    ) -> None:
        if isinstance(plant, str):  # a plant by name is a config setting; a Plant object replaces the config's
            overrides["plant"], plant = plant, None
        config = config or EmulatorConfig()
        self.config = dataclasses.replace(config, **overrides) if overrides else config
        cfg = self.config
        n = len(cfg.motor_ids)
        init = list(cfg.initial_positions) if cfg.initial_positions is not None else None
        self.plant: Plant = plant if plant is not None else make_plant(cfg.plant, n, init)
        if plant is not None and init is not None:
            plant.set_joint_positions(init)
        if self.plant.n != n:
            raise ValueError(f"plant has {self.plant.n} motors, config has {n} ids")
        temps = cfg.temperatures
        self.motors: list[VirtualMotor] = [
            VirtualMotor(
                mid,
                i,
                gear_ratio=cfg.gear_ratio,
                torque_limit=cfg.torque_limit,
                encoder_offset=cfg.encoder_offsets[i] if cfg.encoder_offsets is not None else 0.0,
                temperature=temps if isinstance(temps, int | float) else temps[i],
                brake_damping=cfg.brake_damping,
                force=cfg.force,
            )
            for i, mid in enumerate(cfg.motor_ids)
        ]
        self._by_id = {m.motor_id: m for m in self.motors}
        self._rng = random.Random(cfg.seed)
        self._plant_lock = threading.Lock()
        self._q = self.plant.motor_positions()
        self._dq = self.plant.motor_velocities()
        self.sim_time = 0.0
        self.transports: list[Transport] = []
        self._threads: list[threading.Thread] = []
        self._stop = threading.Event()
        self.frames_accepted = 0
        self.frames_rejected = 0
        self.replies_sent = 0
        self.physics_overruns = 0
        self._physics_started: float | None = None
        self.error: BaseException | None = None  # an exception that killed a server thread, surfaced to tests

    # ------------------------------------------------------------------ life cycle
    @property
    def port(self) -> str:
        """What the driver opens: the pty (or its symlink), else the socket URL."""
        if not self.transports:
            raise RuntimeError("emulator not started")
        return self.transports[0].port

    @property
    def socket_url(self) -> str | None:
        for t in self.transports:
            if isinstance(t, SocketTransport):
                return t.port
        return None

    @property
    def pty_name(self) -> str | None:
        for t in self.transports:
            if isinstance(t, PtyTransport):
                return t.slave_name
        return None

    def start(self) -> MotorEmulator:
        if self._threads:
            return self
        cfg = self.config
        self._stop.clear()
        if cfg.pty:
            self.transports.append(PtyTransport(cfg.link))
        if cfg.socket_port is not None:
            self.transports.append(SocketTransport(cfg.socket_port))
        for t in self.transports:
            th = threading.Thread(target=self._guard, args=(self._serve, t), name="iris-emu-io", daemon=True)
            self._threads.append(th)
        if cfg.realtime:
            th = threading.Thread(target=self._guard, args=(self._physics_loop,), name="iris-emu-physics", daemon=True)
            self._threads.append(th)
        for th in self._threads:
            th.start()
        logger.info("emulator serving %d motors on %s", len(self.motors), ", ".join(t.port for t in self.transports))
        return self

    def stop(self) -> None:
        self._stop.set()
        for t in self.transports:
            t.wake()
        for th in self._threads:
            th.join(timeout=2.0)
        for t in self.transports:
            t.close()
        self._threads.clear()
        self.transports.clear()

    def __enter__(self) -> MotorEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _guard(self, fn: Callable[..., None], *args: object) -> None:
        try:
            fn(*args)
        except BaseException as e:  # recorded and surfaced through .error, never swallowed
            self.error = e
            logger.exception("emulator thread died")

    # ------------------------------------------------------------------ test / fault API
    def motor(self, motor_id: int) -> VirtualMotor:
        return self._by_id[motor_id]

    def inject(self, motor_id: int, kind: FaultKind, count: int | None = 1) -> None:
        """Apply a reply-level fault to the next ``count`` replies of one motor (None: until ``clear_faults``)."""
        self._by_id[motor_id].inject(kind, count)

    def set_error(self, motor_id: int, error: MotorError) -> None:
        """Latch an MError in one motor: it reports it and produces no torque until cleared."""
        self._by_id[motor_id].error = MotorError(error)

    def set_stuck(self, motor_id: int, stuck: bool = True) -> None:
        """Seize one motor: its reported position freezes, its speed and torque read 0, it produces no torque."""
        m = self._by_id[motor_id]
        with self._plant_lock:
            m.set_stuck(stuck, self._q[m.index])
            self.plant.lock(m.index, stuck)

    def set_temperature(self, motor_id: int, temperature: float | Callable[[float], float]) -> None:
        self._by_id[motor_id].temperature = temperature

    def clear_faults(self, motor_id: int | None = None) -> None:
        for m in self.motors if motor_id is None else [self._by_id[motor_id]]:
            m.clear_faults()
            with self._plant_lock:
                self.plant.lock(m.index, False)

    def disconnect(self) -> None:
        """Drop the line: the pty is closed (hung up) and socket clients are dropped."""
        for t in self.transports:
            t.request("disconnect")

    def reconnect(self) -> None:
        """Bring the line back: a new pty (the symlink, if any, is re-pointed) / accept socket clients again."""
        for t in self.transports:
            t.request("reconnect")

    def true_motor_positions(self) -> list[float]:
        """Output-side motor angles, rad (the plant's truth, without encoder offsets)."""
        return list(self._q)

    def true_motor_velocities(self) -> list[float]:
        return list(self._dq)

    def true_joint_positions(self) -> list[float]:
        with self._plant_lock:
            return self.plant.joint_positions()

    def set_joint_positions(self, q: Sequence[float]) -> None:
        with self._plant_lock:
            self.plant.set_joint_positions(q)
            self._q = self.plant.motor_positions()
            self._dq = self.plant.motor_velocities()

    def advance(self, seconds: float) -> None:
        """Step the physics by ``seconds`` in the caller's thread (for ``realtime=False``)."""
        if self.config.realtime and self._threads:
            raise RuntimeError("advance() is for realtime=False; the physics thread is running")
        for _ in range(max(1, round(seconds / self.plant.dt))):
            self._step()

    # ------------------------------------------------------------------ physics
    def _step(self) -> None:
        with self._plant_lock:
            q, dq, t = self._q, self._dq, self.sim_time
            taus = [m.torque(q[m.index], dq[m.index], t) for m in self.motors]
            self.plant.step(taus)
            # New lists (not in-place updates) so the IO thread always reads one consistent snapshot.
            self._q = self.plant.motor_positions()
            self._dq = self.plant.motor_velocities()
            self.sim_time = t + self.plant.dt

    def real_time_factor(self) -> float | None:
        """Simulated seconds per wall-clock second since the physics thread started (None before it has).

        Below 1, the emulated arm moved in slow motion compared with the commands the driver timed by the wall clock:
        figures measured on it (settling, tracking) are then worse than the model's.
        """
        if self._physics_started is None:
            return None
        elapsed = time.perf_counter() - self._physics_started
        return self.sim_time / elapsed if elapsed > 0 else None

    def _physics_loop(self) -> None:
        dt = self.plant.dt
        perf = time.perf_counter
        self._physics_started = next_t = running_since = perf()
        while not self._stop.is_set():
            self._step()
            next_t += dt
            now = perf()
            slack = next_t - now
            if slack > 0:
                time.sleep(slack)
                running_since = perf()
            elif slack < -MAX_CATCH_UP_S:
                # Stalled for longer than a catch-up burst should cover (a suspended process): drop the debt, counted.
                self.physics_overruns += 1
                next_t = now
            elif now - running_since > CATCH_UP_SLICE_S:
                # Behind by less: step again at once. A burst of catch-up steps is what keeps simulated time on the
                # wall clock when a loaded core or another thread delays this one; the motors' own PD runs inside
                # each step, so the burst is physically what the arm would have done, with the commands it had.
                # sleep(0) once a slice hands the GIL to the bus thread, so that replies do not wait for the burst.
                time.sleep(0)
                running_since = perf()

    # ------------------------------------------------------------------ bus
    def _serve(self, transport: Transport) -> None:
        buf = bytearray()
        while not self._stop.is_set():
            data = transport.recv(0.2)
            if not data:
                continue
            buf += data
            while True:
                i = buf.find(COMMAND_HEADER)
                if i < 0:
                    keep = 1 if buf and buf[-1] == 0xFE else 0
                    if len(buf) > keep:
                        self.frames_rejected += 1
                    del buf[: len(buf) - keep]
                    break
                if i:
                    self.frames_rejected += 1
                    del buf[:i]
                if len(buf) < COMMAND_LENGTH:
                    break
                frame = bytes(buf[:COMMAND_LENGTH])
                try:
                    cmd = decode_command(frame, self.config.crc_init)
                except ProtocolError:
                    self.frames_rejected += 1
                    del buf[:1]  # resync: a real frame may start inside the rejected bytes
                    continue
                del buf[:COMMAND_LENGTH]
                self._dispatch(cmd, frame, transport)

    def _dispatch(self, cmd: CommandFrame, frame: bytes, transport: Transport) -> None:
        if cmd.id == BROADCAST_ID:
            self.frames_accepted += 1
            for m in self.motors:
                m.latch(cmd)
            return
        m = self._by_id.get(cmd.id)
        if m is None:
            return  # nobody on the bus owns this id: silence, as on a real bus
        self.frames_accepted += 1
        m.latch(cmd)
        fault = m.take_reply_fault()
        if fault is None and self.config.fault_rate and self._rng.random() < self.config.fault_rate:
            fault = self._rng.choice(_RANDOM_FAULTS)
        if fault is FaultKind.DROP_REPLY:
            return
        q, dq, t = self._q, self._dq, self.sim_time
        cfg = self.config
        if fault is FaultKind.WRONG_ID and len(self.motors) > 1:
            other = self.motors[(m.index + 1) % len(self.motors)]
            reply = other.reply(q[other.index], dq[other.index], t, cfg.crc_init)
        elif fault is FaultKind.ERROR_CODE:
            reply = m.reply(q[m.index], dq[m.index], t, cfg.crc_init, error=MotorError(self._rng.randint(1, 4)))
        else:
            reply = m.reply(q[m.index], dq[m.index], t, cfg.crc_init)
        if fault is FaultKind.BAD_CRC:
            reply = reply[:-1] + bytes([reply[-1] ^ 0x01])
        elif fault is FaultKind.TRUNCATE_REPLY:
            reply = reply[: len(reply) // 2]
        if cfg.echo or fault is FaultKind.ECHO:
            reply = frame + reply
        if cfg.reply_delay_s > 0:
            time.sleep(cfg.reply_delay_s)
        transport.send(reply)
        self.replies_sent += 1

    def __repr__(self) -> str:
        ports = ", ".join(t.port for t in self.transports) or "not started"
        return f"MotorEmulator({len(self.motors)} motors, plant={type(self.plant).__name__}, {ports})"
