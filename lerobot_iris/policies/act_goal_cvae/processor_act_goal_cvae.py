"""Pre- and post-processors of the IRIS ACT-CVAE policy: LeRobot's default pipeline, as ACT's.

Pre: rename → add batch dim → device → normalise the state and the action (mean/std from the dataset stats). Images,
the camera's and the goal image (``observation.images.goal``, a separate key at evaluation and deployment), pass
through as they are: the policy normalises the frames it encodes itself (ImageNet mean/std, see the config's
``normalization_mapping``). Post: unnormalise the action → cpu.
"""

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from .configuration_act_goal_cvae import ActGoalCvaeConfig


def make_act_goal_cvae_pre_post_processors(
    config: ActGoalCvaeConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Create the pre- and post-processing pipelines for the ACT-CVAE policy (see the module docstring)."""
    return make_default_pre_post_processors(config, dataset_stats, normalizer_device=config.device)
