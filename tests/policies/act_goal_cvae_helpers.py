"""Helpers for the act_goal_cvae tests: a tiny synthetic LeRobot dataset with the IRIS feature contract.

Each episode shows a coloured square moving in a straight line across the wrist image; the joint positions are a fixed
function of the square's position, so the images determine the joint targets. Images are small (the policy resizes
nothing when `image_size=None`), which keeps the backbone cheap on a CPU.
"""

from __future__ import annotations

import numpy as np
import torch

import lerobot_iris.policies.act_goal_cvae.configuration_act_goal_cvae  # noqa: F401  (registers the policy type)
from lerobot_iris.features import ACTION_NAMES, STATE_NAMES

IMAGE_SIZE = 96
EPISODE_LENGTHS = (18, 22, 26, 30)


def iris_features(size: int = IMAGE_SIZE) -> dict:
    return {
        "observation.state": {"dtype": "float32", "shape": (18,), "names": list(STATE_NAMES)},
        "observation.images.wrist": {
            "dtype": "image",
            "shape": (size, size, 3),
            "names": ["height", "width", "channels"],
        },
        "action": {"dtype": "float32", "shape": (6,), "names": list(ACTION_NAMES)},
    }


def square_image(x: float, y: float, colour: tuple[int, int, int], size: int = IMAGE_SIZE) -> np.ndarray:
    """A grey image with a 16 px square centred at (x, y) in [0, 1]²."""
    img = np.full((size, size, 3), 60, dtype=np.uint8)
    half = size // 12
    cx, cy = int(x * (size - 2 * half)) + half, int(y * (size - 2 * half)) + half
    img[cy - half : cy + half, cx - half : cx + half] = colour
    return img


def state_of(x: float, y: float, rng: np.random.Generator) -> np.ndarray:
    """The robot's 18-value state: joint positions, then velocities and torques (noise the policy must ignore)."""
    return np.concatenate([joints_of(x, y), rng.normal(0, 1, 12).astype(np.float32)])


def joints_of(x: float, y: float) -> np.ndarray:
    return np.array([x - 0.5, y - 0.5, 0.5 * (x + y), x * y, 0.3 * x - 0.2, -0.4 * y + 0.1], dtype=np.float32)


def make_tiny_dataset(root, repo_id: str = "local/tiny", lengths=EPISODE_LENGTHS, size: int = IMAGE_SIZE, seed=0):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    rng = np.random.default_rng(seed)
    noise_rng = np.random.default_rng(seed + 1)  # a stream of its own: the scene draws stay those of `seed`
    ds = LeRobotDataset.create(
        repo_id=repo_id, root=root, fps=30, features=iris_features(size), use_videos=False, robot_type="iris"
    )
    colours = [(230, 40, 40), (40, 230, 40), (40, 40, 230), (230, 230, 40)]
    for ep, n in enumerate(lengths):
        start, end = rng.uniform(0.05, 0.95, 2), rng.uniform(0.05, 0.95, 2)
        path = [start + (end - start) * t / (n - 1) for t in range(n + 1)]
        for t in range(n):
            ds.add_frame(
                {
                    "observation.state": state_of(*path[t], noise_rng),
                    "observation.images.wrist": square_image(*path[t], colours[ep % len(colours)], size),
                    "action": joints_of(*path[t + 1]),
                    "task": "frame the subject",
                }
            )
        ds.save_episode()
    ds.finalize()
    return ds


def load_dataset(root, cfg=None, repo_id: str = "local/tiny"):
    """The dataset as lerobot-train builds it: delta timestamps from the policy config, ImageNet image stats."""
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.utils.constants import IMAGENET_STATS

    meta = LeRobotDatasetMetadata(repo_id, root=root)
    delta = resolve_delta_timestamps(cfg, meta) if cfg is not None else None
    ds = LeRobotDataset(repo_id, root=root, delta_timestamps=delta)
    for key in ds.meta.camera_keys:
        for stat, value in IMAGENET_STATS.items():
            ds.meta.stats[key][stat] = torch.tensor(value, dtype=torch.float32)
    return ds


def make_cfg(**overrides):
    from lerobot.policies.factory import make_policy_config

    kwargs = {"device": "cpu", "pretrained_backbone_weights": None, "image_size": None, "push_to_hub": False}
    kwargs.update(overrides)
    return make_policy_config("act_goal_cvae", **kwargs)


def make_policy_and_processors(ds, cfg):
    """Policy and processors exactly as lerobot-train makes them."""
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    policy = make_policy(cfg, ds_meta=ds.meta)
    pre, post = make_pre_post_processors(cfg, dataset_stats=ds.meta.stats)
    return policy, pre, post


def collate(ds, indices) -> dict:
    items = [ds[int(i)] for i in indices]
    out = {}
    for key, value in items[0].items():
        if isinstance(value, torch.Tensor):
            out[key] = torch.stack([it[key] for it in items])
        else:
            out[key] = [it[key] for it in items]
    return out


def assert_same_samples(expected: list[dict], actual: list[dict]) -> None:
    """Dataset samples equal key for key, tensors bit for bit and of the same dtype."""
    for a, b in zip(expected, actual, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            if isinstance(a[key], torch.Tensor):
                assert a[key].dtype == b[key].dtype
                torch.testing.assert_close(a[key], b[key], rtol=0, atol=0)
            else:
                assert a[key] == b[key]
