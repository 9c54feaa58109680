"""Open-loop chunk error of a policy on recorded episodes: does it predict the motion better than holding still?

For frames drawn from a LeRobot dataset, the policy's predicted chunk (z = 0, through the checkpoint's own
processors, the windowed path that training uses) is compared with the recorded chunk of action targets, in radians:

- ``rmse``: the RMS error over every valid (non-padded) step and joint of the chunk;
- ``hold_rmse``: the same error of the *hold* baseline, which keeps the current joints for the whole chunk;
- ``displacement_r2[h]``: the R² of the predicted displacement q̂_{t+h} − q_t against the recorded one, per horizon
  step (pooled over joints; 1 is perfect, 0 is as good as predicting the mean displacement, below 0 is worse).

Why this exists: over one chunk the arm moves a few hundredths of a radian, while absolute joint targets spread over
about a radian between scenes. A policy whose chunk error is larger than ``hold_rmse`` does not know which way to
move, and in closed loop it creeps and stops short of the goal, which the success rate alone does not say. Run it on
the training episodes (can the policy fit them?) and on a dataset recorded with other seeds (does it generalise?).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class ChunkErrorReport:
    samples: int
    rmse: float  # rad
    hold_rmse: float  # rad
    displacement_r2: list[float]  # per horizon step h = 1 .. H

    def as_dict(self) -> dict:
        return asdict(self)

    def format(self) -> str:
        r2 = self.displacement_r2
        # Data in which nothing moves has no hold error to compare with: say so rather than divide by zero.
        ratio = f"ratio {self.rmse / self.hold_rmse:.2f}" if self.hold_rmse > 0 else "the data does not move"
        return (
            f"{self.samples} chunks: RMS error {self.rmse:.4f} rad (holding still: {self.hold_rmse:.4f} rad, "
            f"{ratio}); displacement R² {r2[0]:.2f} at h = 1, "
            f"{r2[len(r2) // 2]:.2f} at h = {len(r2) // 2 + 1}, {r2[-1]:.2f} at h = {len(r2)}"
        )


def summarize_chunks(
    q_now: np.ndarray, target: np.ndarray, predicted: np.ndarray, valid: np.ndarray
) -> ChunkErrorReport:
    """q_now (N, A), target and predicted (N, H, A) in rad; valid (N, H), False where a chunk ran past its episode."""
    q_now, target, predicted = (np.asarray(a, dtype=float) for a in (q_now, target, predicted))
    valid = np.asarray(valid, dtype=bool)
    if target.shape != predicted.shape or target.ndim != 3 or q_now.shape != (target.shape[0], target.shape[2]):
        raise ValueError(
            f"shapes do not match: q_now {q_now.shape}, target {target.shape}, predicted {predicted.shape}"
        )
    if not valid[:, 0].all():
        raise ValueError("every chunk needs a valid first step")
    rmse = float(np.sqrt(((predicted - target) ** 2)[valid].mean()))
    hold_rmse = float(np.sqrt(((q_now[:, None] - target) ** 2)[valid].mean()))
    true_disp = target - q_now[:, None]
    pred_disp = predicted - q_now[:, None]
    r2 = []
    for h in range(target.shape[1]):
        rows = valid[:, h]
        t, p = true_disp[rows, h], pred_disp[rows, h]
        spread = ((t - t.mean(axis=0)) ** 2).sum()
        r2.append(float(1.0 - ((p - t) ** 2).sum() / spread) if rows.any() and spread > 0 else float("nan"))
    return ChunkErrorReport(samples=int(target.shape[0]), rmse=rmse, hold_rmse=hold_rmse, displacement_r2=r2)


def policy_chunk_error(
    checkpoint: str | Path,
    dataset_root: str | Path,
    repo_id: str,
    samples: int = 96,
    episodes: list[int] | None = None,
    seed: int = 0,
    batch_size: int = 8,
    device: str = "cpu",
) -> ChunkErrorReport:
    """The report for ``samples`` frames drawn uniformly (seeded) from ``episodes`` (default: all) of a dataset."""
    import torch
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.utils.constants import ACTION, OBS_STATE

    from lerobot_iris.compat import dataset_columns
    from lerobot_iris.policies.loading import load_policy_and_processors

    dataset_columns.apply()  # a windowed sample then decodes its 10 frames, not 34 (see that module)
    policy, preprocessor, postprocessor = load_policy_and_processors(checkpoint, device)
    config = policy.config
    if ACTION not in config.output_features or getattr(config, "chunk_size", 0) < 1:
        raise ValueError(f"{checkpoint} does not predict action chunks")
    meta = LeRobotDatasetMetadata(repo_id, root=dataset_root)
    dataset = LeRobotDataset(
        repo_id, root=dataset_root, episodes=episodes, delta_timestamps=resolve_delta_timestamps(config, meta)
    )
    picked = np.random.default_rng(seed).choice(len(dataset), size=min(samples, len(dataset)), replace=False)
    # The current frame's position in the observation window (delta 0), whatever the policy's history length.
    now = config.observation_delta_indices.index(0) if config.observation_delta_indices else None
    joints = config.action_feature.shape[0]  # absolute joint targets: the first entries of observation.state

    q_now, target, predicted, valid = [], [], [], []
    for start in range(0, len(picked), batch_size):
        items = [dataset[int(i)] for i in picked[start : start + batch_size]]
        batch = {k: torch.stack([it[k] for it in items]) for k, v in items[0].items() if isinstance(v, torch.Tensor)}
        batch["task"] = [it.get("task", "") for it in items]
        state = batch[OBS_STATE]
        q_now.append((state[:, now] if now is not None else state)[..., :joints].numpy())
        target.append(batch[ACTION].numpy())
        valid.append((~batch[f"{ACTION}_is_pad"]).numpy())
        with torch.inference_mode():
            chunk = policy.predict_action_chunk(preprocessor(batch))
            predicted.append(postprocessor(chunk).cpu().numpy())
    return summarize_chunks(*(np.concatenate(a) for a in (q_now, target, predicted, valid)))


def write_report(report: ChunkErrorReport, path: str | Path) -> None:
    Path(path).write_text(json.dumps(report.as_dict(), indent=2) + "\n")
