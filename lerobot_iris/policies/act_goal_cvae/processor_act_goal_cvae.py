"""Pre- and post-processors of the IRIS ACT-CVAE policy: LeRobot's default pipeline (as ACT's), plus goal-image stats.

Pre: rename → add batch dim → device → normalise (state and action mean/std from the dataset stats; images with the
camera's stats, which ``--dataset.use_imagenet_stats=true``, the default, sets to ImageNet's). Post: unnormalise the
action → cpu. The goal image (``observation.images.goal``, a separate key at evaluation and deployment) is normalised
with the camera's statistics: it is a frame of the same camera.
"""

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from .configuration_act_goal_cvae import GOAL_IMAGE_KEY, ActGoalCvaeConfig


def make_act_goal_cvae_pre_post_processors(
    config: ActGoalCvaeConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Create the pre- and post-processing pipelines for the ACT-CVAE policy (see the module docstring)."""
    if dataset_stats is not None and config.use_goal_image and GOAL_IMAGE_KEY not in dataset_stats:
        camera_stats = dataset_stats.get(config.camera_key)
        if camera_stats is not None:
            dataset_stats = {**dataset_stats, GOAL_IMAGE_KEY: dict(camera_stats)}
    return make_default_pre_post_processors(config, dataset_stats, normalizer_device=config.device)
