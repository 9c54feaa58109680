"""Bring up IRIS's 200 Hz controller for a robot config: open the bus, check the motors, start the control loop.

The loop runs in its own process by default (:class:`~.control_process.IrisControlProcess`), so that the work LeRobot
does in the robot's process (camera frames, image encoding, policy inference, all under one GIL) cannot delay a tick;
``IrisConfig.control_process=False`` runs it as a thread of the caller (:class:`~.control_thread.IrisControlThread`).
Both present the same interface to :class:`~.iris.Iris`. The functions here are what either backend runs where the
bus lives.
"""

from __future__ import annotations

import logging

from lerobot_iris.control import ImpedanceCommandLoop, IrisCalibration, ShapingParams, Watchdog
from lerobot_iris.description import JOINT_NAMES
from lerobot_iris.robots.iris.config_iris import IrisConfig

logger = logging.getLogger(__name__)


class BusConnectionError(ConnectionError):
    """The motor bus could not be opened, or a motor did not answer or reported a fault while connecting."""


def start_controller(config: IrisConfig, label: str, calibration: IrisCalibration | None, teach: tuple[bool, float]):
    """A running controller for ``config``: passive and bumpless until the first target. Raises BusConnectionError."""
    if config.control_process:
        import multiprocessing

        if not multiprocessing.current_process().daemon:
            from lerobot_iris.robots.iris.control_process import IrisControlProcess

            return IrisControlProcess(config, label, calibration, teach)
        # A daemonic process may not start children (multiprocessing forbids it): the loop runs as a thread here.
        logger.warning("%s: connected from a daemonic process; the 200 Hz loop runs as a thread of it", label)
    return start_control_thread(config, label, calibration, teach)


def start_control_thread(
    config: IrisConfig, label: str, calibration: IrisCalibration | None, teach: tuple[bool, float]
):
    """Open the bus, poll the motors and start the 200 Hz thread in this process; it owns the bus from then on."""
    from lerobot_iris.robots.iris.control_thread import IrisControlThread

    bus, first_reading = open_bus_and_poll(config, label)
    try:
        control = IrisControlThread(
            bus,
            config.motor_ids,
            make_command_loop(config),
            calibration,
            first_reading,
            rate_hz=config.control_rate_hz,
            max_consecutive_failures=config.max_consecutive_failures,
            max_temperature_c=config.max_temperature_c,
            safe_damping=config.safe_damping,
            realtime_priority=config.realtime_priority,
        )
        control.set_teach(*teach)
        control.start()
    except BaseException:
        bus.close()
        raise
    return control


def open_bus_and_poll(config: IrisConfig, label: str):
    """The opened bus and the six motors' first states; every motor must answer without an error."""
    bus = open_bus(config, label)
    results = []
    for _ in range(3):  # a first frame can be lost while an adapter settles; three polls, then judge
        results = bus.passive_all()
        if all(r.ok for r in results):
            break
    problems = []
    for joint, result in zip(JOINT_NAMES, results, strict=True):
        if result.state is None:
            problems.append(f"{joint} (motor id {result.motor_id}) does not answer: {result.error}")
        elif not result.ok:
            problems.append(f"{joint} (motor id {result.motor_id}) reports a fault: {result.error}")
    if problems:
        bus.close()
        raise BusConnectionError(f"{label} on {config.port}: " + "; ".join(problems))
    return bus, [r.state for r in results]


def open_bus(config: IrisConfig, label: str):
    from lerobot_iris.motors import BusError, GoM8010Bus, GoM8010BusConfig

    bus = GoM8010Bus(
        GoM8010BusConfig(
            port=config.port,
            motor_ids=config.motor_ids,
            gear_ratio=config.gear_ratio,
            crc_init=config.crc_init,
            timeout_s=config.bus_timeout_s,
            retries=config.bus_retries,
        )
    )
    try:
        bus.open()
    except BusError as exc:
        raise BusConnectionError(f"{label}: cannot open the motor bus at {config.port!r}: {exc}") from exc
    return bus


def make_command_loop(config: IrisConfig) -> ImpedanceCommandLoop:
    return ImpedanceCommandLoop(
        kp=config.kp,
        kd=config.kd,
        shaping=ShapingParams(
            alpha=config.lowpass_alpha, velocity_limits=config.velocity_limits, dt=1.0 / config.control_rate_hz
        ),
        watchdog=Watchdog(hold_after=config.hold_after_s, passive_after=config.passive_after_s),
    )
