"""Value types of the bus driver, in OUTPUT-SHAFT units: commands, states, per-motor results, counters, latency.

Nothing here knows the wire format or the gear ratio; rotor-side values never appear in these types.
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass, field

from lerobot_iris.motors.errors import BusError
from lerobot_iris.motors.protocol import MotorError, MotorStatus

__all__ = ["LatencyRing", "LatencyStats", "MotorCommand", "MotorCounters", "MotorResult", "MotorState"]


@dataclass(frozen=True, slots=True)
class MotorCommand:
    """One motor's setpoint, output side: q rad, dq rad/s, tau N·m, kp N·m/rad, kd N·m·s/rad."""

    motor_id: int
    q: float = 0.0
    dq: float = 0.0
    tau: float = 0.0
    kp: float = 0.0
    kd: float = 0.0
    status: MotorStatus = MotorStatus.FOC


@dataclass(frozen=True, slots=True)
class MotorState:
    """One reply, output side. Times are ``time.perf_counter()`` seconds (same clock as the driver's stats)."""

    motor_id: int
    status: int
    q: float
    dq: float
    tau: float
    temperature: int
    error: MotorError
    force: int
    t_sent: float
    t_received: float

    @property
    def latency(self) -> float:
        """Round trip in seconds, from just before the write to the validated reply."""
        return self.t_received - self.t_sent

    @property
    def ok(self) -> bool:
        return self.error == MotorError.OK


@dataclass(frozen=True, slots=True)
class MotorResult:
    """Outcome of one motor's transaction in a batch: a state, an error, or both (a fault comes with its state).

    A control loop reads ``ok``/``state``/``error`` without try/except; ``unwrap()`` raises for those who prefer that.
    """

    motor_id: int
    state: MotorState | None
    error: BusError | None = None

    @property
    def ok(self) -> bool:
        return self.error is None

    def unwrap(self) -> MotorState:
        if self.error is not None:
            raise self.error
        assert self.state is not None
        return self.state


@dataclass(slots=True)
class MotorCounters:
    """Per-motor transaction counters. One transaction counts once in ``ok``/``faults``/``failures``."""

    ok: int = 0  # valid reply with MError OK
    faults: int = 0  # valid reply with a non-zero MError
    failures: int = 0  # transaction gave up (after retries)
    timeouts: int = 0  # attempts with no byte of a reply before the timeout
    truncated: int = 0  # attempts that ended on a partial frame
    crc_errors: int = 0  # FD EE frames with a wrong CRC
    header_errors: int = 0  # resyncs over bytes that were neither a reply nor our echo
    wrong_id: int = 0  # valid replies from another motor
    echoes: int = 0  # our own 17-byte command read back and skipped
    retries: int = 0
    motor_errors: dict[int, int] = field(default_factory=dict)  # MError code → replies carrying it
    last_temperature: int | None = None


@dataclass(frozen=True, slots=True)
class LatencyStats:
    """Summary of a latency ring, seconds. ``count`` is all samples ever; the percentiles cover the ring's window."""

    count: int
    mean: float
    p50: float
    p99: float
    max: float


class LatencyRing:
    """Fixed-size ring of float samples: O(1) append, no allocation on the hot path, summary on demand."""

    __slots__ = ("_buf", "_i", "_n", "count")

    def __init__(self, size: int = 4096) -> None:
        if size < 1:
            raise ValueError(f"ring size must be >= 1, got {size}")
        self._buf = array("d", bytes(8 * size))
        self._n = size
        self._i = 0
        self.count = 0

    def add(self, x: float) -> None:
        self._buf[self._i] = x
        self._i = (self._i + 1) % self._n
        self.count += 1

    def values(self) -> list[float]:
        """The samples in the window (oldest order not preserved)."""
        return self._buf[: min(self.count, self._n)].tolist()

    def clear(self) -> None:
        self._i = 0
        self.count = 0

    def stats(self) -> LatencyStats:
        xs = sorted(self.values())
        n = len(xs)
        if n == 0:
            return LatencyStats(0, math.nan, math.nan, math.nan, math.nan)
        # Nearest-rank percentiles: a reported p99 is a latency that really occurred.
        return LatencyStats(
            count=self.count,
            mean=sum(xs) / n,
            p50=xs[max(0, math.ceil(0.50 * n) - 1)],
            p99=xs[max(0, math.ceil(0.99 * n) - 1)],
            max=xs[-1],
        )
