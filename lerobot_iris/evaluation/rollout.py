"""Run one method on one seeded trial of the simulator and keep what the metrics need, the same way for every method.

Metrics read the simulator's ground truth: true joint positions (not the noisy sensors a policy sees), the cup's
true projection into the wrist image, the true camera pose and the arm's clearance to the set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lerobot_iris.metrics import EpisodeRecord


@dataclass
class Trial:
    record: EpisodeRecord
    camera_positions: np.ndarray  # (T, 3) true wrist-camera positions, for the path plots
    framing_errors: np.ndarray  # (T,) px, NaN when the cup is out of frame
    wrist_frames: list = field(default_factory=list)  # kept for videos only when asked
    overview_frames: list = field(default_factory=list)
    terminated_by: str = ""
    note: str = ""


def run_trial(env, method, seed: int, max_steps: int, keep_frames: bool = False) -> Trial:
    """Reset ``env`` with ``seed``, let ``method`` act until success, collision or ``max_steps``."""
    observation, info = env.reset(seed=seed)
    base = env.unwrapped
    method.start(env, seed)
    fps = base.fps
    width, height = base.width, base.height
    goal_image = observation["pixels"]["goal"].copy()

    joints, pixels, cameras, clearances = [], [], [], []
    wrist_frames, overview_frames = [], []
    terminated_by = "time limit"

    def keep(info, observation):
        joints.append(base.data.qpos[:6].copy())
        u, v = info["cup_pixel"]
        pixels.append((u, v) if info["cup_in_frame"] else (math.nan, math.nan))
        cameras.append(np.asarray(info["camera_pose"])[:3, 3].copy())
        clearances.append(float(info.get("clearance", math.nan)))
        if keep_frames:
            wrist_frames.append(observation["pixels"]["wrist"].copy())
            overview_frames.append(env.render())

    keep(info, observation)
    for _ in range(max_steps):
        action = method.act(observation)
        observation, _, terminated, truncated, info = env.step(action)
        keep(info, observation)
        if terminated or truncated:
            terminated_by = "success" if info["is_success"] else ("collision" if info["collision"] else "time limit")
            break

    target_px = np.asarray(pixels, dtype=float)
    record = EpisodeRecord(
        method=method.name,
        task=base.task,
        seed=seed,
        timestamps=np.arange(len(joints)) / fps,
        joint_positions=np.asarray(joints),
        target_px=target_px,
        width=width,
        height=height,
        success=bool(info["is_success"]),
        collision=bool(info["collision"]),
        min_clearance=float(np.nanmin(clearances)) if np.isfinite(clearances).any() else math.nan,
        final_position_error=float(info["position_error"]),
        final_direction_error_deg=float(info["direction_error_deg"]),
        latencies_s=np.asarray(method.latencies, dtype=float),
        last_frame=observation["pixels"]["wrist"].copy(),
        goal_image=goal_image,
    )
    centre = np.array([width / 2, height / 2])
    return Trial(
        record=record,
        camera_positions=np.asarray(cameras),
        framing_errors=np.linalg.norm(target_px - centre, axis=1),
        wrist_frames=wrist_frames,
        overview_frames=overview_frames,
        terminated_by=terminated_by,
        note=method.note,
    )
