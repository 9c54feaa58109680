"""The vanilla BC baseline: an MLP from the history keypoints, joints and goal keypoints to the action chunk.

Everything but the model is the ACT-CVAE policy's (see configuration_vanilla_bc.py): the windows, the goal image,
the frozen backbone and its feature cache, normalisation, and the deployment filters in ``select_action``.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from lerobot_iris.policies.act_goal_cvae.modeling_act_goal_cvae import ActGoalCvaePolicy
from lerobot_iris.policies.vanilla_bc.configuration_vanilla_bc import VanillaBcConfig


class VanillaBcMlp(nn.Module):
    def __init__(self, config: VanillaBcConfig, keypoint_dim: int):
        super().__init__()
        self.config = config
        self.action_dim = config.action_feature.shape[0]
        inputs = config.n_obs_steps * keypoint_dim
        if config.use_joint_inputs:
            inputs += config.n_obs_steps * config.joint_dims
        if config.use_goal_image:
            inputs += keypoint_dim
        layers: list[nn.Module] = []
        for width in config.hidden_dims:
            layers += [nn.Linear(inputs, width), nn.ReLU(), nn.Dropout(config.dropout)]
            inputs = width
        layers.append(nn.Linear(inputs, config.chunk_size * self.action_dim))
        self.mlp = nn.Sequential(*layers)

    def forward(self, keypoints: Tensor, joints: Tensor | None, goal_keypoints: Tensor | None, z: Tensor) -> Tensor:
        """keypoints (B, S, K), joints (B, S, 6), goal (B, K) → (B, H, A); ``z`` is ignored (no latent)."""
        parts = [keypoints.flatten(1)]
        if self.config.use_joint_inputs:
            parts.append(joints.flatten(1))
        if self.config.use_goal_image:
            parts.append(goal_keypoints)
        out = self.mlp(torch.cat(parts, dim=1))
        return out.unflatten(1, (self.config.chunk_size, self.action_dim))


class VanillaBcPolicy(ActGoalCvaePolicy):
    config_class = VanillaBcConfig
    name = "vanilla_bc"

    def _build_model(self, config: VanillaBcConfig, keypoint_dim: int) -> nn.Module:
        return VanillaBcMlp(config, keypoint_dim)


__all__ = ["VanillaBcMlp", "VanillaBcPolicy"]
