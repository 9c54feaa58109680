"""Command shaping shared by the real robot and the simulator: limits, filter and ramp, watchdog, the differential
wrist and calibration maths. Pure NumPy, no I/O, so the same code runs in the 200 Hz thread and in MuJoCo."""

from lerobot_iris.control.calibration import IrisCalibration
from lerobot_iris.control.errors import CalibrationError, InvalidActionError, SafetyError
from lerobot_iris.control.limits import JointLimits, clip_relative, validate_target
from lerobot_iris.control.loop import ImpedanceCommandLoop, MotorCommand
from lerobot_iris.control.shaping import CommandShaper, ShapingParams
from lerobot_iris.control.watchdog import ControlMode, Watchdog
from lerobot_iris.control.wrist import joints_to_motors, motors_to_joints

__all__ = [
    "CalibrationError",
    "CommandShaper",
    "ControlMode",
    "ImpedanceCommandLoop",
    "InvalidActionError",
    "IrisCalibration",
    "JointLimits",
    "MotorCommand",
    "SafetyError",
    "ShapingParams",
    "Watchdog",
    "clip_relative",
    "joints_to_motors",
    "motors_to_joints",
    "validate_target",
]
