"""One virtual GO-M8010-6: latched command, the in-motor control law, faults, and the reply it would send.

The law is spec §5's ``tau = tau_ff + kp (q_des − q) + kd (dq_des − dq)`` evaluated ROTOR side on the quantised
command the motor decoded, then turned into output torque (× 6.33) and clamped to the motor's peak, 23.7 N·m at the
output (iris_facts §3). Status 0 gives zero torque (optionally short-circuit damping); the spec leaves the real
behaviour open. The reported rotor position is 6.33 · output angle + a power-up encoder offset, because the position
is not absolute across power cycles (spec §5, iris_facts §3). Over-temperature trips at 90 °C (spec §3).
"""

from __future__ import annotations

import enum
import threading
from collections import deque
from collections.abc import Callable

from lerobot_iris.motors.protocol import CommandFrame, MotorError, MotorStatus, encode_feedback

__all__ = ["OVER_TEMPERATURE_C", "FaultKind", "VirtualMotor"]

OVER_TEMPERATURE_C = 90.0


class FaultKind(enum.Enum):
    """Reply-level faults, applied to one reply each (``count``) or to every reply until cleared."""

    DROP_REPLY = "drop"  # the command is executed, no reply is sent
    TRUNCATE_REPLY = "truncate"  # only the first half of the reply is sent
    BAD_CRC = "bad_crc"  # one CRC bit flipped
    WRONG_ID = "wrong_id"  # the frame another motor would send (its id, its state)
    ECHO = "echo"  # the 17-byte command is sent back before the reply, as an echoing adapter would
    ERROR_CODE = "error_code"  # one reply carries a non-zero MError (random 1..4); torque is not affected


class VirtualMotor:
    """State and behaviour of one motor; the server calls ``latch`` (IO thread) and ``torque`` (physics thread)."""

    def __init__(
        self,
        motor_id: int,
        index: int,
        *,
        gear_ratio: float = 6.33,
        torque_limit: float = 23.7,
        encoder_offset: float = 0.0,
        temperature: float | Callable[[float], float] = 35.0,
        brake_damping: float = 0.0,
        force: int = 0,
    ) -> None:
        self.motor_id = motor_id
        self.index = index
        self.gear_ratio = gear_ratio
        self.torque_limit = torque_limit
        self.encoder_offset = encoder_offset
        self.temperature = temperature
        self.brake_damping = brake_damping
        self.force = force
        self.command: CommandFrame = CommandFrame(motor_id, MotorStatus.BRAKE, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.error = MotorError.OK  # injected persistent fault; the motor stops producing torque while it is set
        self.stuck = False
        self._stuck_q = 0.0  # rotor position frozen at the moment the motor seized
        self.tau_out = 0.0  # last output torque applied (physics thread)
        self.commands_received = 0
        self._faults: deque[FaultKind] = deque()
        self._persistent: set[FaultKind] = set()
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ faults
    def inject(self, kind: FaultKind, count: int | None = 1) -> None:
        """Apply ``kind`` to the next ``count`` replies, or to every reply when ``count`` is None."""
        with self._lock:
            if count is None:
                self._persistent.add(kind)
            else:
                self._faults.extend([kind] * count)

    def take_reply_fault(self) -> FaultKind | None:
        with self._lock:
            if self._faults:
                return self._faults.popleft()
            if self._persistent:
                return next(iter(self._persistent))
            return None

    def clear_faults(self) -> None:
        with self._lock:
            self._faults.clear()
            self._persistent.clear()
        self.error = MotorError.OK
        self.stuck = False

    def set_stuck(self, stuck: bool, q_out: float) -> None:
        self._stuck_q = self.rotor_q(q_out)
        self.stuck = stuck

    # ------------------------------------------------------------------ behaviour
    def latch(self, cmd: CommandFrame) -> None:
        self.command = cmd
        self.commands_received += 1

    def temperature_at(self, t: float) -> float:
        temp = self.temperature
        return temp(t) if callable(temp) else temp

    def fault_code(self, t: float) -> MotorError:
        if self.error != MotorError.OK:
            return self.error
        if self.temperature_at(t) >= OVER_TEMPERATURE_C:
            return MotorError.OVER_TEMPERATURE
        return MotorError.OK

    def rotor_q(self, q_out: float) -> float:
        return self.gear_ratio * q_out + self.encoder_offset

    def torque(self, q_out: float, dq_out: float, t: float) -> float:
        """Output torque for this physics step (N·m), from the latched command and the measured output state."""
        cmd = self.command
        if self.stuck or self.fault_code(t) != MotorError.OK:
            tau = 0.0
        elif cmd.status == MotorStatus.FOC:
            r = self.gear_ratio
            tau_rotor = cmd.tau + cmd.kp * (cmd.q - self.rotor_q(q_out)) + cmd.kd * (cmd.dq - r * dq_out)
            tau = r * tau_rotor
        else:
            tau = -self.brake_damping * dq_out
        lim = self.torque_limit
        tau = lim if tau > lim else -lim if tau < -lim else tau
        self.tau_out = tau
        return tau

    def reply(self, q_out: float, dq_out: float, t: float, crc_init: int = 0, error: MotorError | None = None) -> bytes:
        """The 16-byte reply for the current state (rotor side, as on the wire)."""
        r = self.gear_ratio
        if self.stuck:
            q, dq, tau = self._stuck_q, 0.0, 0.0
        else:
            q, dq, tau = self.rotor_q(q_out), r * dq_out, self.tau_out / r
        code = self.fault_code(t) if error is None else error
        return encode_feedback(
            self.motor_id, self.command.status, tau, dq, q, self.temperature_at(t), int(code), self.force, crc_init
        )
