"""Virtual GO-M8010-6 motors for tests, benchmarks and the ``iris-emulator`` CLI (no hardware needed).

mujoco is imported only when an :class:`ArmPlant` is built.
"""

from lerobot_iris.motors.emulator.plant import ArmPlant, IndependentMotorsPlant, Plant, make_plant
from lerobot_iris.motors.emulator.server import EmulatorConfig, MotorEmulator
from lerobot_iris.motors.emulator.transport import PtyTransport, SocketTransport
from lerobot_iris.motors.emulator.virtual_motor import OVER_TEMPERATURE_C, FaultKind, VirtualMotor

__all__ = [
    "OVER_TEMPERATURE_C",
    "ArmPlant",
    "EmulatorConfig",
    "FaultKind",
    "IndependentMotorsPlant",
    "MotorEmulator",
    "Plant",
    "PtyTransport",
    "SocketTransport",
    "VirtualMotor",
    "make_plant",
]
