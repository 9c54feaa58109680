"""Trajectory and framing metrics, pure NumPy.

Definitions (iris_facts.md §8):
- Cartesian jerk: end-effector positions by forward kinematics, third derivative by finite differences, mean norm.
  The true sample times are used (the reference divides by a fixed 0.1 s while sampling at 30 Hz, which makes its
  values about 27x too small in m/s³).
- Framing error: pixel distance from the image centre to the target's centre; on the last frame, and averaged over
  the frames in which the target is visible.
- Subject retention rate (SRR): fraction of frames whose target centre lies in the middle half of each image axis,
  x in (0.25 W, 0.75 W) and y in (0.25 H, 0.75 H); a frame without the target counts as a miss.
Targets are (u, v) pixels per frame with NaN where the target is not detected (or not in front of the camera).
"""

from __future__ import annotations

import numpy as np


def cartesian_jerk(positions: np.ndarray, timestamps: np.ndarray) -> float:
    """Mean norm of the third time derivative of positions (N, 3) in m/s³; NaN with fewer than 4 samples.

    Newton divided differences over each four consecutive samples: 3! · p[t_i .. t_i+3] is the third derivative,
    exact for a cubic at any (even uneven) sample spacing, and Δ³p / dt³ for even spacing.
    """
    values = np.asarray(positions, dtype=float)
    times = np.asarray(timestamps, dtype=float)
    if values.shape[0] != times.shape[0]:
        raise ValueError(f"{values.shape[0]} positions but {times.shape[0]} timestamps")
    if values.shape[0] < 4:
        return float("nan")
    if np.any(np.diff(times) <= 0):
        raise ValueError("timestamps must be strictly increasing")
    for order in (1, 2, 3):
        span = (times[order:] - times[:-order]).reshape(-1, *([1] * (values.ndim - 1)))
        values = np.diff(values, axis=0) / span
    return float(np.mean(np.linalg.norm(6.0 * values, axis=-1)))


def path_length(positions: np.ndarray) -> float:
    """Length of the polyline through positions (N, 3), in metres."""
    positions = np.asarray(positions, dtype=float)
    if positions.shape[0] < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(positions, axis=0), axis=-1)))


def framing_errors(target_px: np.ndarray, width: int, height: int) -> np.ndarray:
    """Per-frame distance (px) from the image centre to the target; NaN where the target is missing."""
    target_px = np.asarray(target_px, dtype=float).reshape(-1, 2)
    centre = np.array([width / 2.0, height / 2.0])
    return np.linalg.norm(target_px - centre, axis=-1)


def subject_retention_rate(target_px: np.ndarray, width: int, height: int) -> float:
    """Fraction of frames with the target in the middle half of each axis; missing targets are misses."""
    target_px = np.asarray(target_px, dtype=float).reshape(-1, 2)
    if target_px.shape[0] == 0:
        return float("nan")
    u, v = target_px[:, 0], target_px[:, 1]
    with np.errstate(invalid="ignore"):
        inside = (u > 0.25 * width) & (u < 0.75 * width) & (v > 0.25 * height) & (v < 0.75 * height)
    return float(np.mean(inside))  # NaN compares False: a missing target is a miss
