"""Checks and clips on commanded joint targets, applied before anything reaches the motors.

LeRobot's only built-in safety is an optional per-step clamp (``max_relative_target``); IRIS also rejects malformed
targets outright and clips every target to the joint limits stated in the MJCF.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_iris.control.errors import InvalidActionError


@dataclass(frozen=True)
class JointLimits:
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def from_model(cls, margin: float = 0.0) -> JointLimits:
        """The limits of description/iris.xml, shrunk by ``margin`` rad on each side."""
        from lerobot_iris.description import iris_chain

        chain = iris_chain()
        return cls(chain.lower + margin, chain.upper - margin)

    def clip(self, q: np.ndarray) -> np.ndarray:
        return np.clip(q, self.lower, self.upper)

    def contains(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))


def validate_target(q, n: int = 6) -> np.ndarray:
    """A float64 copy of ``q`` if it is ``n`` finite numbers; otherwise :class:`InvalidActionError`."""
    try:
        arr = np.asarray(q, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidActionError(f"joint target must be {n} numbers, got {q!r}") from exc
    if arr.shape != (n,):
        raise InvalidActionError(f"joint target must have {n} values, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        bad = [i + 1 for i in np.flatnonzero(~np.isfinite(arr))]
        raise InvalidActionError(f"joint target has non-finite values at joint(s) {bad}: {arr.tolist()}")
    return arr


def clip_relative(target: np.ndarray, reference: np.ndarray, max_step: float | np.ndarray | None) -> np.ndarray:
    """Limit each joint's distance from ``reference`` (usually the measured position) to ``max_step`` rad."""
    if max_step is None:
        return target
    step = np.asarray(max_step, dtype=float)
    return reference + np.clip(target - reference, -step, step)
