"""IRIS's 200 Hz control loop in a process of its own, driven from the robot's process through a pipe.

Why a process: ``lerobot-record`` runs the robot, the cameras, image writing and the dataset in one Python process,
and every one of them takes the GIL. With the loop as a thread there, its p99 tick period reached 7 ms while
recording at 30 fps (target: within 1 ms of 5 ms); the tick's own work, six bus round trips, was waiting for the GIL.
In its own process the loop has its own GIL (``benchmarks/bench_robot_loop.py`` measures both, side by side).

The child runs the same :class:`~.control_thread.IrisControlThread` that the thread backend runs, and owns the bus:
it opens it, checks the motors and answers requests from :class:`IrisControlProcess` one at a time, in order, each
``(name, args)`` with ``("ok", value)`` or ``("error", exception)``. Only the names in ``_REQUESTS`` exist.

Either side can die without leaving the arm stiff on a stale setpoint:

- the robot's process goes away (a crash, ``kill -9``): the child reads EOF on the pipe and does what
  ``disconnect()`` does (hold, release through damping, passive), closes the bus and exits;
- the child goes away or stops answering: the next call in the robot's process raises a :class:`SafetyError`, after
  that process has opened the bus itself once and sent damping only (kp = 0) to every motor.

The child ignores Ctrl-C (the robot's process handles it, and disconnects); SIGTERM stops it as a disconnect would.
"""

from __future__ import annotations

import dataclasses
import gc
import logging
import multiprocessing
import signal
import threading
from collections.abc import Callable
from typing import Any

from lerobot_iris.control import IrisCalibration, SafetyError
from lerobot_iris.motors.realtime import keep_import_time_heap_out_of_gc
from lerobot_iris.robots.iris.config_iris import IrisConfig
from lerobot_iris.robots.iris.control_thread import IrisControlThread, damping_only_commands
from lerobot_iris.robots.iris.controller import BusConnectionError, open_bus, start_control_thread

logger = logging.getLogger(__name__)

# How long the child may take to open the bus and poll the motors (a first forkserver start imports LeRobot: seconds).
START_TIMEOUT_S = 60.0
# How long a request may wait for its answer before the child is taken for hung.
REPLY_TIMEOUT_S = 5.0

_REQUESTS: dict[str, Callable[..., Any]] = {
    "set_target": IrisControlThread.set_target,
    "set_teach": IrisControlThread.set_teach,
    "set_calibration": IrisControlThread.set_calibration,
    "snapshot": IrisControlThread.snapshot,
    "stats": IrisControlThread.stats,
    "reset_stats": IrisControlThread.reset_stats,
    "target_motor": IrisControlThread.target_motor,
    "fault": lambda control: control.fault,
    "mode": lambda control: control.mode,
    "last_command": lambda control: control.last_command,
    "scheduling": lambda control: control.scheduling,
    "objects_out_of_gc": lambda control: gc.get_freeze_count(),
}


class IrisControlProcess:
    """The robot process's handle on the control loop's process: the interface of :class:`IrisControlThread`.

    Constructing it starts the process and returns once the motors have answered (or raises the child's
    :class:`BusConnectionError`). Safe to call from several threads (the kinesthetic teleoperator and the robot).
    """

    def __init__(
        self,
        config: IrisConfig,
        label: str,
        calibration: IrisCalibration | None,
        teach: tuple[bool, float],
    ):
        self._config = dataclasses.replace(config, cameras={})  # the child needs the bus and the loop, no cameras
        self._label = label
        self._lock = threading.Lock()
        self._died: SafetyError | None = None
        context = _context()
        self._conn, child_conn = context.Pipe(duplex=True)
        self._process = context.Process(
            target=_serve,
            args=(child_conn, self._config, label, calibration, teach),
            name=f"iris-control {config.port}",
            daemon=True,  # never outlives the robot's process; SIGTERM from multiprocessing at exit is a disconnect
        )
        self._process.start()
        child_conn.close()
        try:
            ready = self._conn.poll(START_TIMEOUT_S)
            status, value = self._conn.recv() if ready else ("error", None)
        except (EOFError, OSError):
            status, value = "error", None
        if status != "ok":
            self._process.join(timeout=2.0)
            if self._process.is_alive():
                self._process.kill()
            self._conn.close()
            if isinstance(value, BaseException):
                raise value
            raise BusConnectionError(
                f"{label}: the control process did not come up within {START_TIMEOUT_S:.0f} s "
                f"(exit code {self._process.exitcode}; its error, if any, is on stderr). multiprocessing imports the "
                "main module in the new process: a script that connects the robot needs an "
                "`if __name__ == '__main__':` guard (or IrisConfig.control_process=False)."
            )

    # ---------------------------------------------------------------------------------------- interface
    def set_target(self, q) -> None:
        self._call("set_target", q)

    def set_teach(self, enabled: bool, damping: float = 0.0) -> None:
        self._call("set_teach", enabled, damping)

    def set_calibration(self, calibration: IrisCalibration | None) -> None:
        self._call("set_calibration", calibration)

    def snapshot(self):
        return self._call("snapshot")

    def stats(self):
        return self._call("stats")

    def reset_stats(self) -> None:
        self._call("reset_stats")

    def target_motor(self):
        return self._call("target_motor")

    @property
    def fault(self) -> SafetyError | None:
        try:
            return self._call("fault")
        except SafetyError as exc:  # the process itself is gone: that is the fault
            return exc

    @property
    def mode(self) -> str:
        return self._call("mode")

    @property
    def last_command(self):
        return self._call("last_command")

    @property
    def scheduling(self) -> str:
        return self._call("scheduling")

    @property
    def objects_out_of_gc(self) -> int:
        """How many objects of the loop's process the garbage collector skips (its import-time heap)."""
        return self._call("objects_out_of_gc")

    @property
    def running(self) -> bool:
        return self._died is None and self._process.is_alive()

    @property
    def pid(self) -> int | None:
        return self._process.pid

    def shutdown(self, hold_s: float = 0.0, release_s: float = 0.0) -> None:
        """Hold, release through damping, go passive, close the bus, end the process (as the thread's shutdown)."""
        budget = hold_s + release_s + REPLY_TIMEOUT_S
        with self._lock:
            if self._died is None and self._process.is_alive():
                try:
                    self._conn.send(("shutdown", (hold_s, release_s)))
                    if self._conn.poll(budget):
                        self._conn.recv()
                except (EOFError, OSError):
                    pass  # it ended on its own; the join below says how
            self._process.join(timeout=budget)
            if self._process.is_alive():
                self._process.kill()
                self._process.join(timeout=2.0)
                self._make_safe_from_here("did not stop when asked")
            self._conn.close()

    # ------------------------------------------------------------------------------------------ plumbing
    def _call(self, name: str, *args):
        with self._lock:
            if self._died is not None:
                raise self._died
            try:
                self._conn.send((name, args))
                if not self._conn.poll(REPLY_TIMEOUT_S):
                    raise TimeoutError(f"no answer to {name!r} within {REPLY_TIMEOUT_S} s")
                status, value = self._conn.recv()
            except (EOFError, OSError, TimeoutError) as exc:
                self._process.join(timeout=0.5)
                if self._process.is_alive():
                    self._process.kill()
                how = f"exited (code {self._process.exitcode})" if self._process.exitcode is not None else str(exc)
                self._make_safe_from_here(how)
                raise self._died from exc
        if status == "error":
            raise value
        return value

    def _make_safe_from_here(self, how: str) -> None:
        """The loop is gone: open the bus from this process and send damping only, once. Caller holds the lock."""
        config = self._config
        commands = damping_only_commands(config.motor_ids, config.safe_damping)
        try:
            bus = open_bus(config, self._label)  # no poll first: a poll is a zero-torque command
            try:
                silent = [r.motor_id for r in bus.command_all(commands) if r.state is None]
            finally:
                bus.close()
            sent = "damping only was sent to every motor from the robot's process"
            if silent:
                sent += f", but motors {silent} did not answer"
        except Exception as exc:  # noqa: BLE001 - reported in the fault itself
            sent = f"the robot's process could not reach the motors to make them safe ({exc})"
        self._died = SafetyError(f"IRIS made safe: the 200 Hz control process {how}; {sent}")
        logger.error("%s", self._died)


def _context():
    """forkserver where there is one (a clean, single-threaded parent for every fork; fast after the first start),
    spawn elsewhere. Never plain fork: the robot's process has camera and torch threads, and open file descriptors
    (an emulator's pty in tests) that a forked child would keep alive."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload([__name__])  # each child then starts with this module already imported
        return context
    return multiprocessing.get_context("spawn")


def _stop_on_sigterm(signum, frame):
    raise SystemExit(0)


def _serve(conn, config: IrisConfig, label: str, calibration: IrisCalibration | None, teach: tuple[bool, float]):
    """The child: open the bus, start the loop, answer requests until told to shut down or the parent is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop_on_sigterm)
    keep_import_time_heap_out_of_gc()  # else a full collection of LeRobot's and torch's objects stalls the loop
    try:
        control = start_control_thread(config, label, calibration, teach)
    except BaseException as exc:  # noqa: BLE001 - handed to the parent, which raises it
        _send(conn, ("error", exc))
        return
    _send(conn, ("ok", None))
    hold_s, release_s = config.disconnect_hold_s, config.disconnect_release_s
    answer_shutdown = False
    try:
        while True:
            try:
                name, args = conn.recv()
            except (EOFError, OSError):
                logger.error("%s: the robot's process is gone; stopping the arm as a disconnect does", label)
                break
            if name == "shutdown":
                (hold_s, release_s), answer_shutdown = args, True
                break
            try:
                reply = ("ok", _REQUESTS[name](control, *args))
            except Exception as exc:  # noqa: BLE001 - raised in the parent, where the call came from
                reply = ("error", exc)
            _send(conn, reply)
    finally:
        control.shutdown(hold_s=hold_s, release_s=release_s)
        if answer_shutdown:
            _send(conn, ("ok", None))
        conn.close()


def _send(conn, reply) -> None:
    try:
        conn.send(reply)
    except (EOFError, OSError):
        pass  # the parent is gone; the request loop notices on its next read
    except Exception as exc:  # noqa: BLE001 - an answer that cannot be pickled still reaches the parent as an error
        conn.send(("error", RuntimeError(f"unpicklable answer from the control process: {exc!r}")))
