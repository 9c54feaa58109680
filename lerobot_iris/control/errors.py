"""Exception types of the control layer: one per failure domain, each saying what was expected and what was found."""


class InvalidActionError(ValueError):
    """A commanded joint target is malformed: wrong length, non-finite, or not a number."""


class CalibrationError(RuntimeError):
    """Calibration is missing, unreadable, or inconsistent with the robot's configuration."""


class SafetyError(RuntimeError):
    """The arm was put in its safe state (passive) because of a fault; the message says which and why."""
