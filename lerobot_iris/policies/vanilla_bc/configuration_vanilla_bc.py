"""Configuration of the vanilla behaviour-cloning baseline (``--policy.type=vanilla_bc``).

The paper's baseline (iris_facts.md §6): the ResNet features of the 8 history frames and of the goal image, plus the
8 joint vectors, through an MLP that regresses the 15 × 6 chunk of absolute joint positions, trained with MSE only.

It is the goal-conditioned ACT-CVAE with its transformer and CVAE replaced by that MLP: it inherits the observation
handling of ``ActGoalCvaeConfig`` unchanged (history S, the goal image from the episode's last frame at training and
``observation.images.goal`` at inference, the frozen ResNet-18 with spatial-softmax keypoints and its feature cache,
the joint positions as the first ``joint_dims`` entries of the state) and the same deployment filters, so the two
differ only in the model. The transformer fields it inherits (``dim_model``, ``n_heads``, ...) are unused.
"""

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_iris.policies.act_goal_cvae.configuration_act_goal_cvae import ActGoalCvaeConfig


@PreTrainedConfig.register_subclass("vanilla_bc")
@dataclass
class VanillaBcConfig(ActGoalCvaeConfig):
    hidden_dims: tuple[int, ...] = (512, 512)
    # MSE only: no latent, no smoothness term.
    use_vae: bool = False
    kl_weight: float = 0.0
    smoothness_weight: float = 0.0

    def __post_init__(self):
        super().__post_init__()
        if self.use_vae or self.kl_weight or self.smoothness_weight:
            raise ValueError("vanilla_bc is trained with MSE only: use_vae, kl_weight and smoothness_weight stay off")
        if not self.hidden_dims or any(h < 1 for h in self.hidden_dims):
            raise ValueError(f"`hidden_dims` must be positive layer widths. Got {self.hidden_dims}.")
        self.hidden_dims = tuple(int(h) for h in self.hidden_dims)
