"""Time-parameterise a joint path for open-loop execution: a minimum-jerk time law along the path's arc length,
slow enough that no joint exceeds ``max_velocity`` (kept under the low-level ramp limits of 0.6-1.0 rad/s)."""

from __future__ import annotations

import numpy as np


def min_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile 10 s³ - 15 s⁴ + 6 s⁵ on [0, 1]."""
    return s**3 * (10 - 15 * s + 6 * s**2)


def time_parameterize(path: np.ndarray, fps: float, max_velocity: float = 0.45) -> np.ndarray:
    """Resample ``path`` (N, 6) into targets at ``fps`` with a minimum-jerk time law; returns (M, 6).

    The peak speed of the minimum-jerk law is 1.875x its mean, so the duration is chosen so that the fastest joint,
    moving at that peak along the steepest part of the path, stays under ``max_velocity``.
    """
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return path.copy()
    steps = np.diff(path, axis=0)
    seg = np.linalg.norm(steps, axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    total = arc[-1]
    if total < 1e-9:
        return path[:1].copy()
    # Joint speed per unit arc length on each segment; the law's peak arc speed is 1.875 · total / duration.
    joint_per_arc = np.max(np.abs(steps) / np.maximum(seg[:, None], 1e-12))
    duration = 1.875 * total * joint_per_arc / max_velocity
    n = max(2, int(np.ceil(duration * fps)) + 1)
    s = min_jerk(np.linspace(0.0, 1.0, n)) * total
    return np.stack([np.interp(s, arc, path[:, j]) for j in range(path.shape[1])], axis=1)
