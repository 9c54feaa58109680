"""Configuration of the IRIS goal-conditioned ACT policy with a CVAE (``--policy.type=act_goal_cvae``).

The numbers are the paper's (IRIS, policy section; summarised in ``iris_facts.md`` §5-7): history S = 8, chunk
H = 15, a frozen ResNet-18 with spatial softmax, a 4 + 4 layer transformer at d = 256, β = 0.01, λ = 0.01, AdamW
lr 1e-4 / wd 1e-4 at a constant rate; deployment with lookahead k = 1, clamp δmax = 0.2 rad and EMA α = 0.3.

This module is imported by every LeRobot CLI (plugin discovery): it imports only the config machinery, never torchvision
models or torch modules.
"""

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature, PreTrainedConfig

from lerobot_iris.policies.optim import FusedAdamWConfig

GOAL_IMAGE_KEY = "observation.images.goal"
# One extra observation index far past any episode end: LeRobot clamps it to the episode's last frame, which is the
# goal image (approach (a) of lerobot_integration.md). Any index larger than the longest episode works.
GOAL_DELTA_INDEX = 100_000


@PreTrainedConfig.register_subclass("act_goal_cvae")
@dataclass
class ActGoalCvaeConfig(PreTrainedConfig):
    """Goal-conditioned Action Chunking Transformer with a CVAE style latent, for the IRIS cinema arm.

    Inputs: ``observation.state`` (its first ``joint_dims`` entries: the 6 joint positions, rad; the real robot and the
    simulator also report velocities and torques after them, which the paper's policy does not use), one camera
    ``observation.images.<cam>`` (the wrist camera) and the goal image. Output: ``action``, a chunk of ``chunk_size``
    absolute joint targets.

    Goal image:
        - Training (stock ``lerobot-train``): ``observation_delta_indices`` is ``[-(S-1), ..., 0, GOAL_DELTA_INDEX]``.
          LeRobot clamps the last index to the episode's last frame, so every observation key arrives with S + 1
          frames and the last camera frame is the goal (its ``_is_pad`` flag is true and is ignored; the state of that
          frame is ignored too). If the batch carries ``observation.images.goal`` it is used instead.
        - Evaluation / deployment: the batch carries ``observation.images.goal`` (single step). Its features are
          computed once per episode and cached until ``reset()``.
        Both paths compute the goal features with the same function as the history frames.

    Args:
        n_obs_steps: History length S (frames of camera features + joints). Paper: 8.
        chunk_size: Prediction horizon H (future joint positions per forward pass). Paper: 15.
        n_action_steps: Kept at 1: each plan commands one target of its chunk, q̂_{t+k} (receding horizon; how
            often it plans is ``replan_every``).
        image_size: (H, W) the backbone sees; other sizes are resized inside the policy (bilinear). None: no resize.
        pretrained_backbone_weights: torchvision weights name (e.g. "ResNet18_Weights.IMAGENET1K_V1", loaded offline
            from ``$TORCH_HOME/hub/checkpoints/resnet18-f37072fd.pth``), a path to a local ``.pth`` / ``.safetensors``
            state dict of a torchvision ResNet-18, or None for a random (still frozen) backbone.
        dim_model, n_heads, dim_feedforward, n_encoder_layers, n_decoder_layers, dropout, feedforward_activation,
            pre_norm: the transformer (paper: 256, 8, 1024, 4, 4, 0.1).
        latent_dim: CVAE latent size (paper: 32). cvae_hidden_dim: width of the CVAE encoder MLP's two hidden layers.
        use_vae: train with the CVAE (z = 0 always at inference).
        kl_weight: β in loss = MSE + β·KL + λ·smoothness (paper: 0.01).
        smoothness_weight: λ, the weight of mean |q̂_{i+1} − q̂_i| over the predicted chunk (paper: 0.01).
        incremental_actions: ablation: predict q − q_now and add q_now back at the output (the paper: failed).
        use_joint_inputs: ablation: False feeds the camera history without joints ("RGB + goal").
        use_goal_image: ablation: False drops the goal token (with use_joint_inputs False: "RGB only").
        cache_backbone_features: at training, reuse the backbone keypoints of a frame seen before (keyed by backbone
            weights hash, dataset fingerprint and frame index, and checked against a thumbnail of the image so that
            augmented or changed images are recomputed). Outputs equal the uncached path.
        backbone_feature_cache_dir: optional folder where the feature cache is saved (with each checkpoint) and
            reloaded from, in a file named by the cache key.
        fast_cpu_dropout: draw the dropout masks of CPU training with NumPy (`lerobot_iris.policies.dropout`): the
            same distribution, seeded from torch's generator, at a third of torch's cost on CPU. False: torch's own.
        optimizer_fused: train with torch's fused AdamW kernel (`lerobot_iris.policies.optim`): the same update in
            one kernel instead of a Python loop over the parameters. False: LeRobot's AdamW as it builds it.
        lookahead: k in the paper's q̂_{t+k}: the chunk predicts q̂_{t+1} .. q̂_{t+H} (one dataset frame apart), and
            the command is q̂_{t+k}, i.e. chunk index k − 1 (paper: k = 1, the chunk's first target;
            1 <= k <= chunk_size). At 30 fps, k = 1 asks for one frame (33 ms) of motion beyond the measured joints:
            a few milliradians, less than the error of a policy trained on a CPU budget, and such a policy creeps and
            stops, whether it re-plans at 30 Hz or, as the paper, at 10 Hz (measured in the README, "Why the
            learned policy stops short"). ``iris-benchmark --lookahead`` evaluates another k.
        replan_every: the policy plans on every n-th ``select_action`` call (frame) after a ``reset()``, the first
            included, and repeats its last command on the calls between, clamped again near the joints measured
            then. Only the frames it plans on join the history. The paper plans at 10 Hz over 30 Hz frames, i.e.
            n = 3, which also keeps a CPU (50-70 ms per plan on 2 cores) within 33 ms per frame on average. The
            default is 1, every frame: the training clips' history frames are one frame apart, and so are the
            deployment history's only when the policy plans on every frame (at n = 3 they are three apart, as on the
            paper's arm). ``iris-benchmark --replan-every`` evaluates another n.
        ema_alpha: α of the command EMA, cmd = α·target + (1 − α)·cmd_prev (None: off). Paper: 0.3. After a
            reset the previous command is the measured joint position.
        max_joint_step: δmax (rad): the command is clamped to within this distance of the measured joints (None: off).
            Paper: 0.2.

    Order of the deployment filters: EMA first, then the clamp. The paper's text clamps then filters, its code filters
    then clamps; we clamp last because the clamp is the safety bound: with the clamp last, every command that leaves
    the policy is guaranteed to lie within ``max_joint_step`` of the measured joints, whatever the EMA's state. The EMA
    state is the command actually sent (after the clamp). Both run inside ``select_action`` in raw radians: the policy
    keeps the dataset's state/action mean and std as buffers (saved in the checkpoint, the same numbers the processors
    use), un-normalises the prediction and the measured joints, filters, and re-normalises the command so that the
    standard postprocessor (unnormaliser) returns it in radians.
    """

    # Input / output structure (iris_facts.md §5).
    n_obs_steps: int = 8
    # Joint positions are the first `joint_dims` values of observation.state (lerobot_iris.features.STATE_NAMES).
    joint_dims: int = 6
    chunk_size: int = 15
    n_action_steps: int = 1

    # Images reach the policy as the dataset stores them (float, [0, 1]); the policy applies the backbone's own
    # ImageNet mean/std to the frames it encodes, and only to those. During training most frames come from the
    # feature cache, and normalising all 10 frames of every sample in the preprocessor cost more than the model.
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MEAN_STD,
        }
    )

    # Vision backbone (iris_facts.md §6): ResNet-18 conv1..layer4, frozen, then a spatial softmax.
    vision_backbone: str = "resnet18"
    pretrained_backbone_weights: str | None = "ResNet18_Weights.IMAGENET1K_V1"
    image_size: tuple[int, int] | None = (224, 224)

    # Transformer.
    dim_model: int = 256
    n_heads: int = 8
    dim_feedforward: int = 1024
    feedforward_activation: str = "relu"
    n_encoder_layers: int = 4
    n_decoder_layers: int = 4
    dropout: float = 0.1
    pre_norm: bool = False

    # CVAE.
    use_vae: bool = True
    latent_dim: int = 32
    cvae_hidden_dim: int = 256

    # Loss (iris_facts.md §6).
    kl_weight: float = 0.01
    smoothness_weight: float = 0.01

    # Ablations (iris_facts.md §6).
    incremental_actions: bool = False
    use_joint_inputs: bool = True
    use_goal_image: bool = True

    # Training speed.
    cache_backbone_features: bool = True
    backbone_feature_cache_dir: str | None = None
    fast_cpu_dropout: bool = True
    optimizer_fused: bool = True

    # Deployment (iris_facts.md §7).
    lookahead: int = 1
    replan_every: int = 1
    ema_alpha: float | None = 0.3
    max_joint_step: float | None = 0.2

    # Training preset (iris_facts.md §6: AdamW, lr 1e-4, weight decay 1e-4, constant lr).
    optimizer_lr: float = 1e-4
    optimizer_weight_decay: float = 1e-4
    optimizer_grad_clip_norm: float = 10.0

    def __post_init__(self):
        super().__post_init__()
        if not self.vision_backbone.startswith("resnet"):
            raise ValueError(f"`vision_backbone` must be a torchvision ResNet. Got {self.vision_backbone}.")
        if self.normalization_mapping.get("VISUAL", NormalizationMode.IDENTITY) is not NormalizationMode.IDENTITY:
            raise ValueError(
                "`normalization_mapping['VISUAL']` must be IDENTITY: the policy normalises the images it encodes "
                f"itself (ImageNet mean/std, the backbone's convention). Got {self.normalization_mapping['VISUAL']}."
            )
        if self.n_obs_steps < 1:
            raise ValueError(f"`n_obs_steps` must be at least 1. Got {self.n_obs_steps}.")
        if self.n_action_steps != 1:
            raise ValueError(
                "`n_action_steps` must be 1: each plan commands one target, q̂_{t+k} (`replan_every` sets how often "
                f"the policy plans). Got {self.n_action_steps}."
            )
        self.validate_deployment()
        if self.dim_model % self.n_heads != 0:
            raise ValueError(f"`dim_model` ({self.dim_model}) must be divisible by `n_heads` ({self.n_heads}).")
        if self.image_size is not None:
            self.image_size = tuple(int(s) for s in self.image_size)

    def validate_deployment(self) -> None:
        """Check the deployment filters' settings; also for a loaded config whose settings were changed after it."""
        if not 1 <= self.lookahead <= self.chunk_size:
            raise ValueError(f"`lookahead` k must be in [1, chunk_size={self.chunk_size}]. Got {self.lookahead}.")
        if self.replan_every < 1:
            raise ValueError(f"`replan_every` must be at least 1 (plan on every n-th frame). Got {self.replan_every}.")
        if self.ema_alpha is not None and not 0.0 < self.ema_alpha <= 1.0:
            raise ValueError(f"`ema_alpha` must be in (0, 1] or None. Got {self.ema_alpha}.")
        if self.max_joint_step is not None and self.max_joint_step <= 0:
            raise ValueError(f"`max_joint_step` must be positive or None. Got {self.max_joint_step}.")

    def get_optimizer_preset(self) -> FusedAdamWConfig:
        return FusedAdamWConfig(
            lr=self.optimizer_lr,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
            fused=self.optimizer_fused,
        )

    def get_scheduler_preset(self) -> None:
        # Constant learning rate, as in the paper.
        return None

    @property
    def camera_key(self) -> str:
        """The (single) camera whose history the policy sees: the image feature that is not the goal."""
        keys = [k for k in self.image_features if k != GOAL_IMAGE_KEY]
        if len(keys) != 1:
            raise ValueError(f"act_goal_cvae needs exactly one camera besides the goal image. Got {keys}.")
        return keys[0]

    def validate_features(self) -> None:
        camera_key = self.camera_key
        if self.robot_state_feature is None:
            raise ValueError("act_goal_cvae needs `observation.state` (joint positions) among the inputs.")
        if self.action_feature is None:
            raise ValueError("act_goal_cvae needs an `action` output feature.")
        state_dim = self.robot_state_feature.shape[0]
        if not 1 <= self.joint_dims <= state_dim:
            raise ValueError(f"`joint_dims` ({self.joint_dims}) must be in [1, observation.state size {state_dim}].")
        if self.joint_dims != self.action_feature.shape[0]:
            raise ValueError(
                f"`joint_dims` ({self.joint_dims}) must equal the action size {self.action_feature.shape[0]}: the "
                "action is absolute joint positions, and the deployment clamp compares it with the measured ones."
            )
        # Declare the goal image as an input so that the normaliser (built from the input features) normalises it
        # like the camera when it arrives as its own key at evaluation / deployment.
        if self.use_goal_image and GOAL_IMAGE_KEY not in self.input_features:
            shape = self.input_features[camera_key].shape
            self.input_features[GOAL_IMAGE_KEY] = PolicyFeature(type=FeatureType.VISUAL, shape=shape)

    @property
    def observation_delta_indices(self) -> list[int]:
        indices = list(range(-(self.n_obs_steps - 1), 1))
        if self.use_goal_image:
            indices.append(GOAL_DELTA_INDEX)
        return indices

    @property
    def action_delta_indices(self) -> list[int]:
        # Targets q_{t+1} .. q_{t+H}. In a LeRobot dataset `action[t]` is the target commanded at frame t, i.e. the
        # next position, so the chunk starts at delta 0.
        return list(range(self.chunk_size))

    @property
    def reward_delta_indices(self) -> None:
        return None
