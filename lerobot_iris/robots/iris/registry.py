"""Which IRIS robot is connected on which port, in this process.

``lerobot-record`` builds the robot and the teleoperator separately and connects the teleoperator first. The
kinesthetic teleoperator must read the same arm without opening its serial port a second time, so it asks for teach
mode here by port, and reads the robot found here once the robot has connected.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from lerobot_iris.robots.iris.iris import Iris

_lock = threading.Lock()
_robots: dict[str, Iris] = {}
_teach_requests: dict[str, float] = {}  # port -> damping


def register(port: str, robot: Iris) -> None:
    with _lock:
        if port in _robots and _robots[port] is not robot:
            raise RuntimeError(f"another IRIS robot is already connected on {port!r} in this process")
        _robots[port] = robot


def unregister(port: str, robot: Iris) -> None:
    with _lock:
        if _robots.get(port) is robot:
            del _robots[port]


def robot_on(port: str) -> Iris | None:
    with _lock:
        return _robots.get(port)


def request_teach(port: str, damping: float) -> None:
    """Ask the robot on ``port`` (connected now or later) to be in teach mode."""
    with _lock:
        _teach_requests[port] = damping
        robot = _robots.get(port)
    if robot is not None:
        robot.set_teach_mode(True, damping)


def withdraw_teach(port: str) -> None:
    with _lock:
        _teach_requests.pop(port, None)


def teach_requested(port: str) -> bool:
    with _lock:
        return port in _teach_requests


def teach_damping(port: str) -> float:
    with _lock:
        return _teach_requests.get(port, 0.0)
