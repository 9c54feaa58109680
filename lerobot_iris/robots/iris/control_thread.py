"""IRIS's 200 Hz control thread: each tick, shape the target, command all six motors, read their states, watch faults.

The maths of a tick (watchdog, low-pass, ramp, differential wrist) is
:class:`~lerobot_iris.control.ImpedanceCommandLoop`, shared with the simulator; this module adds the bus I/O,
calibration, fault detection, the safe state and timing.

Faults: a motor error code, a temperature at or above the limit, ``max_consecutive_failures`` failed transactions in
a row on one motor, a disconnected bus, or any exception inside the thread. Each one makes the arm safe at once
(damping only, kp = 0: it sinks slowly instead of dropping) and is kept as a :class:`SafetyError` that the robot raises
on the next call from LeRobot. The thread never swallows an exception.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lerobot_iris.control import ImpedanceCommandLoop, IrisCalibration, SafetyError
from lerobot_iris.control.wrist import motor_torques_to_joints, motors_to_joints
from lerobot_iris.motors.state import LatencyRing, LatencyStats

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ArmState:
    """A snapshot of the arm. Joint-space fields are None until the arm is calibrated."""

    time: float  # perf_counter seconds of the replies
    raw_positions: np.ndarray  # output-side motor angles as the bus reports them (rad)
    raw_velocities: np.ndarray
    raw_torques: np.ndarray
    temperatures: np.ndarray  # °C
    q: np.ndarray | None  # calibrated joint positions (rad)
    dq: np.ndarray | None  # joint velocities (rad/s)
    tau: np.ndarray | None  # estimated joint torques (N·m)
    mode: str  # "active", "hold", "passive", "teach", "fault"
    fault: SafetyError | None  # set once the arm was made safe: what happened


@dataclass(frozen=True)
class TickStats:
    period: LatencyStats  # time between tick starts (s)
    duration: LatencyStats  # time a tick's work took (s)
    ticks: int
    overruns: int  # ticks that started later than one period after their deadline


def damping_only_commands(motor_ids, damping, raw_positions=None) -> list:
    """The safe state's commands: kp = 0 and each motor's damping (the position only matters with kp > 0)."""
    from lerobot_iris.motors.state import MotorCommand

    positions = np.zeros(len(motor_ids)) if raw_positions is None else raw_positions
    return [
        MotorCommand(mid, q=float(q), kp=0.0, kd=float(kd))
        for mid, q, kd in zip(motor_ids, positions, damping, strict=True)
    ]


class IrisControlThread:
    """Owns the bus while running. ``start()`` after a first successful poll; ``stop()`` hands the bus back."""

    def __init__(
        self,
        bus,
        motor_ids: tuple[int, ...],
        loop: ImpedanceCommandLoop,
        calibration: IrisCalibration | None,
        first_reading: list,
        *,
        rate_hz: float,
        max_consecutive_failures: int,
        max_temperature_c: float,
        safe_damping: tuple[float, ...],
        realtime_priority: int | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ):
        from lerobot_iris.motors.state import MotorCommand

        self._motor_command = MotorCommand
        self.bus = bus
        self.motor_ids = tuple(motor_ids)
        self.loop = loop
        self.calibration = calibration
        self.period = 1.0 / rate_hz
        self.max_consecutive_failures = max_consecutive_failures
        self.max_temperature_c = max_temperature_c
        self.safe_damping = np.asarray(safe_damping, dtype=float)
        self.realtime_priority = realtime_priority
        self.clock = clock
        self.scheduling = "normal"  # what the loop got: "SCHED_FIFO <priority>" or "normal"

        self._lock = threading.Lock()
        self._raw_q = np.array([s.q for s in first_reading], dtype=float)
        self._raw_dq = np.array([s.dq for s in first_reading], dtype=float)
        self._raw_tau = np.array([s.tau for s in first_reading], dtype=float)
        self._temps = np.array([s.temperature for s in first_reading], dtype=float)
        self._state_time = clock()
        self._consecutive_failures = np.zeros(len(self.motor_ids), dtype=int)
        self._fault: SafetyError | None = None
        self._teach = False
        self._teach_damping = np.zeros(6)
        self._mode = "passive"
        self._release_until: float | None = None  # damping-only release before a stop

        self._stop = threading.Event()
        self._scheduled = threading.Event()
        self._thread: threading.Thread | None = None
        self._periods = LatencyRing(8192)
        self._durations = LatencyRing(8192)
        self._ticks = 0
        self._overruns = 0
        # Commands sent this run, calibrated joint space, for tests and diagnostics: the last one only.
        self.last_command = None

    # ------------------------------------------------------------------------------------------ life cycle
    def start(self) -> None:
        if self._thread is not None:
            raise RuntimeError("control thread already started")
        self._thread = threading.Thread(target=self._run, name="iris-control-200Hz", daemon=True)
        self._thread.start()
        self._scheduled.wait(timeout=1.0)  # so that ``scheduling`` says what the loop runs with once start() returns

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def stop(self, hold_s: float = 0.0, release_s: float = 0.0) -> None:
        """Hold the current setpoint for ``hold_s``, release through damping for ``release_s``, go passive, stop."""
        if self.running and self._fault is None:
            with self._lock:
                self.loop.hold()
            self._stop.wait(hold_s)
            with self._lock:
                self._release_until = self.clock() + release_s
            self._stop.wait(release_s)
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._send_passive()

    def shutdown(self, hold_s: float = 0.0, release_s: float = 0.0) -> None:
        """:meth:`stop`, then close the bus: what a robot's disconnect does."""
        try:
            self.stop(hold_s=hold_s, release_s=release_s)
        finally:
            self.bus.close()

    def _send_passive(self) -> None:
        """Zero gains to every motor (status FOC, kp = kd = 0, tau = 0): zero torque, motors still answer."""
        if not self.bus.is_open:
            return
        commands = [self._motor_command(mid, q=float(q)) for mid, q in zip(self.motor_ids, self._raw_q, strict=True)]
        results = self.bus.command_all(commands)
        failed = [r.motor_id for r in results if r.state is None]
        if failed:
            logger.error("could not command motors %s passive on stop: %s", failed, [str(r.error) for r in results])

    # ---------------------------------------------------------------------------------------- interface
    @property
    def fault(self) -> SafetyError | None:
        return self._fault

    def set_calibration(self, calibration: IrisCalibration | None) -> None:
        with self._lock:
            self.calibration = calibration
            self.loop.release()

    def set_target(self, q: np.ndarray) -> None:
        with self._lock:
            self.loop.set_target(q, self.clock())

    def set_teach(self, enabled: bool, damping: float = 0.0) -> None:
        with self._lock:
            self._teach = enabled
            self._teach_damping = np.full(6, float(damping))
            self.loop.release()

    def target_motor(self) -> np.ndarray | None:
        """The target the loop is shaping toward (calibrated motor space), None when nothing is commanded."""
        with self._lock:
            target = self.loop.target_motor
        return None if target is None else target.copy()

    def snapshot(self) -> ArmState:
        with self._lock:
            raw_q, raw_dq, raw_tau = self._raw_q.copy(), self._raw_dq.copy(), self._raw_tau.copy()
            temps, t, mode, cal, fault = self._temps.copy(), self._state_time, self._mode, self.calibration, self._fault
        if cal is None:
            q = dq = tau = None
        else:
            q = cal.raw_to_joints(raw_q)
            dq = motors_to_joints(cal.raw_rates_to_motors(raw_dq))
            tau = motor_torques_to_joints(cal.raw_rates_to_motors(raw_tau))
        return ArmState(t, raw_q, raw_dq, raw_tau, temps, q, dq, tau, mode, fault)

    def stats(self) -> TickStats:
        with self._lock:
            return TickStats(self._periods.stats(), self._durations.stats(), self._ticks, self._overruns)

    def reset_stats(self) -> None:
        with self._lock:
            self._periods.clear()
            self._durations.clear()
            self._ticks = self._overruns = 0

    # ---------------------------------------------------------------------------------------------- loop
    def _run(self) -> None:
        self._request_realtime()
        self._scheduled.set()
        next_tick = self.clock()
        previous_start: float | None = None
        try:
            while not self._stop.is_set():
                start = self.clock()
                if previous_start is not None:
                    self._periods.add(start - previous_start)
                previous_start = start
                self._tick(start)
                with self._lock:
                    self._durations.add(self.clock() - start)
                    self._ticks += 1
                if self._fault is not None and not self.bus.is_open:
                    return  # disconnected: nothing left to command
                next_tick += self.period
                delay = next_tick - self.clock()
                if delay > 0:
                    time.sleep(delay)
                elif delay < -self.period:
                    self._overruns += 1
                    next_tick = self.clock()  # fell behind by more than a tick: resynchronise, don't burst
        except BaseException as exc:  # noqa: BLE001 - recorded, made safe and surfaced, never swallowed
            logger.exception("IRIS control thread crashed")
            self._set_fault(f"control thread crashed: {exc!r}")
            self._safe_command()

    def _request_realtime(self) -> None:
        """SCHED_FIFO for this thread when asked for and allowed (Linux, root or an rtprio limit); else as it was.

        A real-time thread is woken on time even when the robot's process and others keep both cores busy. It cannot
        starve the machine: it sleeps most of each 5 ms period, and Linux caps real-time tasks at 95 % of a core.
        """
        if self.realtime_priority is None or not hasattr(os, "sched_setscheduler"):
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.realtime_priority))  # 0: the calling thread
        except (PermissionError, OSError) as exc:
            logger.warning(
                "IRIS control loop runs at normal priority (SCHED_FIFO %d refused: %s); grant it with "
                "`ulimit -r %d` (limits.conf rtprio) or CAP_SYS_NICE for steadier ticks under load",
                self.realtime_priority,
                exc,
                self.realtime_priority,
            )
            return
        self.scheduling = f"SCHED_FIFO {self.realtime_priority}"

    def _tick(self, now: float) -> None:
        with self._lock:
            kp, kd, raw_target, mode = self._decide(now)
        commands = [
            self._motor_command(mid, q=float(raw_target[i]), kp=float(kp[i]), kd=float(kd[i]))
            for i, mid in enumerate(self.motor_ids)
        ]
        results = self.bus.command_all(commands)
        self._absorb(results, mode)

    def _decide(self, now: float):
        """Gains and raw position targets for this tick (motor space, output side). Caller holds the lock."""
        cal = self.calibration
        if self._fault is not None:
            return np.zeros(6), self.safe_damping, self._raw_q.copy(), "fault"
        if self._release_until is not None:
            if now < self._release_until:
                return np.zeros(6), self.safe_damping, self._raw_q.copy(), "release"
            return np.zeros(6), np.zeros(6), self._raw_q.copy(), "passive"
        if cal is None:
            return np.zeros(6), np.zeros(6), self._raw_q.copy(), "passive"  # uncalibrated: never drive the arm
        if self._teach:
            return np.zeros(6), self._teach_damping, self._raw_q.copy(), "teach"
        command = self.loop.tick(now, cal.raw_to_motors(self._raw_q))
        self.last_command = command
        return command.kp, command.kd, cal.motors_to_raw(command.position), command.mode.value

    def _absorb(self, results, mode: str) -> None:
        from lerobot_iris.motors.errors import BusDisconnectedError, MotorFaultError

        problems: list[str] = []
        with self._lock:
            self._mode = mode
            for i, result in enumerate(results):
                joint = f"joint{i + 1} (motor id {self.motor_ids[i]})"
                if result.state is not None:
                    s = result.state
                    self._raw_q[i], self._raw_dq[i], self._raw_tau[i] = s.q, s.dq, s.tau
                    self._temps[i] = s.temperature
                    self._state_time = s.t_received
                if result.error is None:
                    self._consecutive_failures[i] = 0
                    if self._temps[i] >= self.max_temperature_c:
                        problems.append(f"{joint} at {self._temps[i]:.0f} °C, limit {self.max_temperature_c:.0f} °C")
                    continue
                if isinstance(result.error, MotorFaultError):
                    problems.append(f"{joint} reports motor error {result.error.error.name}")
                elif isinstance(result.error, BusDisconnectedError):
                    problems.append(f"motor bus disconnected: {result.error}")
                    break
                else:
                    self._consecutive_failures[i] += 1
                    if self._consecutive_failures[i] >= self.max_consecutive_failures:
                        problems.append(
                            f"{joint} failed {self._consecutive_failures[i]} transactions in a row "
                            f"(last: {result.error})"
                        )
        if problems and self._fault is None:
            self._set_fault("; ".join(problems))
            self._safe_command()

    def _set_fault(self, message: str) -> None:
        with self._lock:
            if self._fault is None:
                self._fault = SafetyError(f"IRIS made safe (damping only, then passive): {message}")
                self._mode = "fault"
                self.loop.release()
                logger.error("%s", self._fault)

    def _safe_command(self) -> None:
        """Damping only, at once, to every motor that still answers."""
        if not self.bus.is_open:
            return
        with self._lock:
            raw_q = self._raw_q.copy()
        commands = damping_only_commands(self.motor_ids, self.safe_damping, raw_q)
        try:
            self.bus.command_all(commands)
        except Exception:  # noqa: BLE001 - the fault is already recorded; this is a best effort on a failing bus
            logger.exception("could not send the safe-state command")

    @property
    def mode(self) -> str:
        return self._mode
