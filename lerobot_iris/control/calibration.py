"""Calibration maths: raw motor readings (output shaft, as the bus reports them) <-> calibrated joint angles.

The GO-M8010-6's position is not absolute across power cycles, so IRIS is homed (iris_facts.md §3): the operator
puts the arm fully upright with wrist pitch = roll = 0, and the raw output-side motor angles at that moment become the
offsets. Then, per motor, m_i = direction_i · (raw_i - offset_i); joints 1-4 are m_1..m_4 and the wrist goes through
the differential transform of :mod:`lerobot_iris.control.wrist`. A calibrated arm at home therefore reads all zeros.

The calibration file (JSON, at LeRobot's calibration path for the robot id) records the offsets, the directions, the
gear ratio the bus applied and the wrist convention. Loading checks all of it: a missing, unreadable or inconsistent
file raises :class:`CalibrationError`, never a guess.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from lerobot_iris.control.errors import CalibrationError
from lerobot_iris.control.wrist import WRIST_CONVENTION, joints_to_motors, motors_to_joints

CALIBRATION_FORMAT = "lerobot-iris/calibration/v1"


@dataclass(frozen=True)
class IrisCalibration:
    offsets: tuple[float, ...]  # raw output-side motor angles at the home pose (rad)
    gear_ratio: float
    directions: tuple[int, ...] = (1, 1, 1, 1, 1, 1)
    wrist_convention: str = WRIST_CONVENTION
    format: str = field(default=CALIBRATION_FORMAT)

    def __post_init__(self):
        if len(self.offsets) != 6 or not all(math.isfinite(v) for v in self.offsets):
            raise CalibrationError(f"expected 6 finite offsets, got {self.offsets!r}")
        if len(self.directions) != 6 or any(d not in (1, -1) for d in self.directions):
            raise CalibrationError(f"expected 6 directions of +1 or -1, got {self.directions!r}")
        if not (math.isfinite(self.gear_ratio) and self.gear_ratio > 0):
            raise CalibrationError(f"expected a positive gear ratio, got {self.gear_ratio!r}")

    # ------------------------------------------------------------------------------------------- homing
    @classmethod
    def from_home_reading(
        cls, raw_at_home: np.ndarray, gear_ratio: float, directions: tuple[int, ...] = (1, 1, 1, 1, 1, 1)
    ) -> IrisCalibration:
        """The calibration that makes ``raw_at_home`` (the arm upright, wrist at zero) read as all-zero joints."""
        return cls(offsets=tuple(float(v) for v in raw_at_home), gear_ratio=float(gear_ratio), directions=directions)

    # --------------------------------------------------------------------------------------- conversions
    @property
    def _offsets(self) -> np.ndarray:
        return np.asarray(self.offsets, dtype=float)

    @property
    def _directions(self) -> np.ndarray:
        return np.asarray(self.directions, dtype=float)

    def raw_to_motors(self, raw: np.ndarray) -> np.ndarray:
        """Raw motor angles to calibrated motor angles m (joint 1-4 angles, and the two wrist motors' m5, m6)."""
        return self._directions * (np.asarray(raw, dtype=float) - self._offsets)

    def motors_to_raw(self, m: np.ndarray) -> np.ndarray:
        return self._directions * np.asarray(m, dtype=float) + self._offsets

    def raw_to_joints(self, raw: np.ndarray) -> np.ndarray:
        return motors_to_joints(self.raw_to_motors(raw))

    def joints_to_raw(self, q: np.ndarray) -> np.ndarray:
        return self.motors_to_raw(joints_to_motors(q))

    def raw_rates_to_motors(self, raw_rate: np.ndarray) -> np.ndarray:
        """Velocities or torques: the direction applies, the offset does not."""
        return self._directions * np.asarray(raw_rate, dtype=float)

    def motor_rates_to_raw(self, m_rate: np.ndarray) -> np.ndarray:
        return self._directions * np.asarray(m_rate, dtype=float)

    # ------------------------------------------------------------------------------------------------ files
    def save(self, path: Path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(asdict(self), indent=2) + "\n")
        tmp.replace(path)  # atomic: an interrupted save never leaves a half-written calibration behind

    @classmethod
    def load(cls, path: Path, expected_gear_ratio: float | None = None) -> IrisCalibration:
        path = Path(path)
        if not path.is_file():
            raise CalibrationError(
                f"no calibration at {path}: home the arm first (lerobot-calibrate --robot.type=iris --robot.id=...)"
            )
        try:
            raw = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise CalibrationError(f"calibration file {path} is unreadable: {exc}") from exc
        if not isinstance(raw, dict) or raw.get("format") != CALIBRATION_FORMAT:
            found = raw.get("format") if isinstance(raw, dict) else type(raw).__name__
            raise CalibrationError(
                f"{path} is not an IRIS calibration: format {found!r}, expected {CALIBRATION_FORMAT!r}"
            )
        try:
            calibration = cls(
                offsets=tuple(float(v) for v in raw["offsets"]),
                gear_ratio=float(raw["gear_ratio"]),
                directions=tuple(int(d) for d in raw["directions"]),
                wrist_convention=str(raw["wrist_convention"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f"calibration file {path} is incomplete or malformed: {exc!r}") from exc
        if calibration.wrist_convention != WRIST_CONVENTION:
            raise CalibrationError(
                f"{path} uses wrist convention {calibration.wrist_convention!r}, this software {WRIST_CONVENTION!r}"
            )
        if expected_gear_ratio is not None and not math.isclose(calibration.gear_ratio, expected_gear_ratio):
            raise CalibrationError(
                f"{path} was made with gear ratio {calibration.gear_ratio}, the robot is configured with "
                f"{expected_gear_ratio}: recalibrate"
            )
        return calibration
