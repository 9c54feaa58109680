"""An episode record (what any method produced in one trial) and the metrics computed from it, the same way for
every method. Records come from the simulator's rollouts here, and can be built from real-arm recordings with a
detector supplying the target's pixel position per frame."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from lerobot_iris.metrics.trajectory import cartesian_jerk, framing_errors, path_length, subject_retention_rate


@dataclass
class EpisodeRecord:
    method: str
    task: str
    seed: int
    timestamps: np.ndarray  # (T,) s
    joint_positions: np.ndarray  # (T, 6) measured, rad
    target_px: np.ndarray  # (T, 2) target centre (u, v) in the frame, NaN where not visible
    width: int
    height: int
    success: bool  # the task's own success test (pose, framing, no collision)
    collision: bool
    min_clearance: float = math.nan  # m, closest approach of the arm to an obstacle
    final_position_error: float = math.nan  # m, camera to goal pose
    final_direction_error_deg: float = math.nan
    latencies_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per decision, observation -> command
    last_frame: np.ndarray | None = None  # HWC uint8
    goal_image: np.ndarray | None = None  # HWC uint8


@dataclass
class EpisodeMetrics:
    method: str
    task: str
    seed: int
    success: bool
    s_vis: float | None  # None when ImageNet weights are unavailable
    jerk: float  # m/s³, mean norm
    framing_error_last: float  # px, NaN if the target is not visible in the last frame
    framing_error_mean: float  # px over frames with the target visible
    srr: float  # subject retention rate, 0..1
    latency_ms: float  # median, NaN for open-loop methods
    path_length: float  # m
    collision: bool
    min_clearance: float
    position_error: float
    direction_error_deg: float

    def as_dict(self) -> dict:
        return asdict(self)


def compute_episode_metrics(record: EpisodeRecord, kinematics, visual_alignment=None) -> EpisodeMetrics:
    """Metrics of one episode. ``kinematics`` is an :class:`~lerobot_iris.kinematics.IrisKinematics`."""
    positions = kinematics.position(np.asarray(record.joint_positions, dtype=float), "ee")
    errors = framing_errors(record.target_px, record.width, record.height)
    visible = errors[~np.isnan(errors)]
    s_vis = None
    if visual_alignment is not None and record.last_frame is not None and record.goal_image is not None:
        s_vis = visual_alignment.score(record.last_frame, record.goal_image)
    latencies = np.asarray(record.latencies_s, dtype=float)
    return EpisodeMetrics(
        method=record.method,
        task=record.task,
        seed=record.seed,
        success=bool(record.success),
        s_vis=s_vis,
        jerk=cartesian_jerk(positions, record.timestamps),
        framing_error_last=float(errors[-1]) if errors.size else math.nan,
        framing_error_mean=float(visible.mean()) if visible.size else math.nan,
        srr=subject_retention_rate(record.target_px, record.width, record.height),
        latency_ms=float(np.median(latencies) * 1e3) if latencies.size else math.nan,
        path_length=path_length(positions),
        collision=bool(record.collision),
        min_clearance=float(record.min_clearance),
        position_error=float(record.final_position_error),
        direction_error_deg=float(record.final_direction_error_deg),
    )


def _nanmean(values) -> float:
    arr = np.asarray([v for v in values if v is not None], dtype=float)
    arr = arr[~np.isnan(arr)]
    return float(arr.mean()) if arr.size else math.nan


def summarize(metrics: list[EpisodeMetrics]) -> dict:
    """One table row: rates and means over the episodes of one method on one task."""
    if not metrics:
        raise ValueError("summarize() needs at least one episode")
    s_vis = [m.s_vis for m in metrics]
    return {
        "method": metrics[0].method,
        "task": metrics[0].task,
        "episodes": len(metrics),
        "success_rate": float(np.mean([m.success for m in metrics])),
        "s_vis": None if any(v is None for v in s_vis) else _nanmean(s_vis),
        "jerk": _nanmean(m.jerk for m in metrics),
        "framing_error_last": _nanmean(m.framing_error_last for m in metrics),
        "framing_error_mean": _nanmean(m.framing_error_mean for m in metrics),
        "srr": _nanmean(m.srr for m in metrics),
        "latency_ms": _nanmean(m.latency_ms for m in metrics),
        "path_length": _nanmean(m.path_length for m in metrics),
        "collision_rate": float(np.mean([m.collision for m in metrics])),
        "min_clearance": _nanmean(m.min_clearance for m in metrics),
        "position_error": _nanmean(m.position_error for m in metrics),
        "direction_error_deg": _nanmean(m.direction_error_deg for m in metrics),
    }
