"""Cinematography metrics of the paper (iris_facts.md §8), computed from an episode record the same way for every
method, in simulation or on the real arm: visual alignment, success, Cartesian jerk, framing error, subject retention,
inference latency, path length, collisions and clearance, final camera pose error."""

from lerobot_iris.metrics.episode import EpisodeMetrics, EpisodeRecord, compute_episode_metrics, summarize
from lerobot_iris.metrics.trajectory import (
    cartesian_jerk,
    framing_errors,
    path_length,
    subject_retention_rate,
)

__all__ = [
    "EpisodeMetrics",
    "EpisodeRecord",
    "cartesian_jerk",
    "compute_episode_metrics",
    "framing_errors",
    "path_length",
    "subject_retention_rate",
    "summarize",
]
