"""Goal-conditioned ACT with a CVAE for IRIS: the network, its loss, the training feature cache and deployment.

Architecture (IRIS paper, policy section; iris_facts.md §6):

    wrist frames I_{t-7..t} ──┐                       goal image I_g
                              ▼                              ▼
                  frozen ResNet-18 (conv1..layer4) ── same function ──┐
                              ▼                                       ▼
                  spatial softmax: 512 (x, y) keypoints = 1024 values (no weights)
                              ▼                                       ▼
      rgb_t = Linear(1024→256)   j_t = Linear(6→256)        goal = the same rgb projection
      fused_t = GELU(Linear(512→256)[rgb_t; j_t])
                              ▼
      [style = Linear(32→256)(z), fused_1..8, goal] + learned positions → transformer encoder (4 layers)
      15 learned queries → transformer decoder (4 layers) → Linear(256→6) → 15 × 6 joint positions

    CVAE encoder (training only): MLP(90 → 256 → 256 → 64) over the normalised ground-truth chunk → μ, log σ²;
    z ~ N(μ, σ²) in training, z = μ in evaluation mode, z = 0 at inference.

Loss = MSE(chunk) + β·KL + λ·mean |q̂_{i+1} − q̂_i| (β = λ = 0.01), over non-padded action steps.

Speed: the backbone is frozen and spatial softmax has no weights, so a frame's 1024 keypoints never change. During
training they are cached per dataset frame (see `BackboneFeatureCache`); at deployment the policy keeps a history of
keypoints, so each new camera frame goes through the backbone once and the goal image once per episode.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections import deque
from pathlib import Path

import torch
import torch.nn.functional as F  # noqa: N812
from lerobot.configs import NormalizationMode
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, IMAGENET_STATS, OBS_STATE
from torch import Tensor, nn

from ..dropout import use_fast_dropout
from .configuration_act_goal_cvae import GOAL_IMAGE_KEY, ActGoalCvaeConfig

logger = logging.getLogger(__name__)


class BackboneWeightsUnavailableError(FileNotFoundError):
    """The requested pretrained backbone weights are not on this machine (and cannot be downloaded offline)."""


# --------------------------------------------------------------------------------------------------------------------
# Vision: frozen ResNet trunk + spatial softmax
# --------------------------------------------------------------------------------------------------------------------


def _load_backbone_state_dict(weights: str) -> dict[str, Tensor]:
    """Resolve `pretrained_backbone_weights` to a state dict without touching the network."""
    import torchvision

    path = Path(os.path.expanduser(weights))
    if path.is_file():
        if path.suffix == ".safetensors":
            from safetensors.torch import load_file

            return load_file(str(path))
        state = torch.load(str(path), map_location="cpu", weights_only=True)
        return state.get("state_dict", state) if isinstance(state, dict) else state
    try:
        weights_enum = torchvision.models.get_weight(weights)
    except (ValueError, KeyError, AttributeError) as e:
        raise BackboneWeightsUnavailableError(
            f"`pretrained_backbone_weights={weights!r}` is neither a file nor a torchvision weights name "
            "(e.g. 'ResNet18_Weights.IMAGENET1K_V1'). Pass a path to a ResNet state dict, a torchvision weights "
            "name, or null for a random frozen backbone."
        ) from e
    file_name = os.path.basename(weights_enum.url)
    cached = Path(torch.hub.get_dir()) / "checkpoints" / file_name
    if not cached.is_file():
        # Try the download once (it works online); offline it fails and we say how to fix it.
        try:
            return weights_enum.get_state_dict(progress=False, check_hash=True)
        except Exception as e:  # network errors come in many types (URLError, OSError, HTTPError, ...)
            raise BackboneWeightsUnavailableError(
                f"The backbone weights {weights} are not available offline: expected the file {cached} "
                f"(download {weights_enum.url} and place it there, or set $TORCH_HOME), or pass a local file with "
                f"`--policy.pretrained_backbone_weights=/path/to/{file_name}`, or use a random frozen backbone with "
                f"`--policy.pretrained_backbone_weights=null`. Download error: {e}"
            ) from e
    return weights_enum.get_state_dict(progress=False, check_hash=False)


def make_backbone(config: ActGoalCvaeConfig, load_weights: bool = True) -> nn.Sequential:
    """torchvision ResNet conv1 … layer4 (512 × 7 × 7 at 224 px for ResNet-18), frozen."""
    import torchvision

    resnet = getattr(torchvision.models, config.vision_backbone)(weights=None)
    if load_weights and config.pretrained_backbone_weights is not None:
        state = _load_backbone_state_dict(config.pretrained_backbone_weights)
        state = {k: v for k, v in state.items() if not k.startswith("fc.")}
        missing, unexpected = resnet.load_state_dict(state, strict=False)
        missing = [k for k in missing if not k.startswith("fc.")]
        if missing or unexpected:
            raise ValueError(
                f"Backbone weights {config.pretrained_backbone_weights!r} do not fit {config.vision_backbone}: "
                f"missing {missing[:5]}, unexpected {unexpected[:5]}."
            )
    trunk = nn.Sequential(*(getattr(resnet, n) for n in ("conv1", "bn1", "relu", "maxpool")))
    trunk.extend([resnet.layer1, resnet.layer2, resnet.layer3, resnet.layer4])
    trunk.requires_grad_(False)
    trunk.eval()
    # Channels-last (NHWC) convolutions and max-pooling run about 20 % faster on CPU (oneDNN) than NCHW, at batch
    # 1 and 9 alike (measured here: 19.3 vs 23.9 ms per 224 px frame); encode_images feeds it NHWC too.
    return trunk.to(memory_format=torch.channels_last)


def spatial_softmax(feature_map: Tensor) -> Tensor:
    """(N, C, h, w) → (N, 2C): per channel, the softmax-weighted expected (x, y) over the grid, on [−1, 1]."""
    n, c, h, w = feature_map.shape
    attention = torch.softmax(feature_map.flatten(2).float(), dim=-1)  # (N, C, h·w)
    ys = torch.linspace(-1.0, 1.0, h, device=feature_map.device)
    xs = torch.linspace(-1.0, 1.0, w, device=feature_map.device)
    grid_y, grid_x = torch.meshgrid(ys, xs, indexing="ij")
    grid = torch.stack([grid_x.reshape(-1), grid_y.reshape(-1)], dim=-1)  # (h·w, 2)
    keypoints = attention @ grid  # (N, C, 2)
    return keypoints.reshape(n, 2 * c)


def image_thumbnail(images: Tensor, size: int = 16) -> Tensor:
    """A cheap signature of (N, C, H, W) images for cache validation: their pixels on a size × size grid.

    Sampled, not average-pooled: pooling every frame of a training batch read all of it (a tenth of a training
    step); the samples still change with any augmentation, crop or edit of the image.
    """
    h, w = images.shape[-2:]
    rows = torch.linspace(0, h - 1, size, device=images.device).round().long()
    cols = torch.linspace(0, w - 1, size, device=images.device).round().long()
    return images[..., rows[:, None], cols[None, :]].float().flatten(1)


# --------------------------------------------------------------------------------------------------------------------
# Training-time feature cache
# --------------------------------------------------------------------------------------------------------------------


class BackboneFeatureCache:
    """Backbone keypoints of dataset frames, filled lazily during training.

    Entries are keyed by ("frame", global dataset index) or ("goal", episode index) inside a namespace `key` that hashes
    the backbone weights, the dataset fingerprint, the camera key and the image size: a changed backbone or dataset gets
    a fresh cache. Each entry also stores the image's thumbnail (a grid of its pixels); on a hit the thumbnail of the
    incoming image is compared with it and the frame is recomputed if it differs (image augmentation, an edited dataset
    with the same fingerprint), so the cache can never serve features of a different image.
    """

    SIGNATURE_ATOL = 1e-4

    def __init__(self, key: str, feature_dim: int):
        self.key = key
        self.feature_dim = feature_dim
        self.rows: dict[tuple[str, int], int] = {}
        self.features = torch.empty(0, feature_dim)
        self.signatures = torch.empty(0, 0)
        self.hits = 0
        self.misses = 0
        self.mismatches = 0
        self._warned = False

    def __len__(self) -> int:
        return len(self.rows)

    def _store(self, keys: list[tuple[str, int]], features: Tensor, signatures: Tensor) -> None:
        features, signatures = features.detach().float().cpu(), signatures.detach().float().cpu()
        if self.signatures.numel() == 0:
            self.signatures = torch.empty(0, signatures.shape[1])
        new_keys = [k for k in keys if k not in self.rows]
        n_old = self.features.shape[0]
        if new_keys:
            need = n_old + len(new_keys)
            cap = max(need, 2 * n_old, 1024)
            if self.features.shape[0] < need:
                self.features = torch.cat([self.features, torch.zeros(cap - n_old, self.feature_dim)])[:need]
                self.signatures = torch.cat([self.signatures, torch.zeros(cap - n_old, signatures.shape[1])])[:need]
            for i, k in enumerate(new_keys):
                self.rows[k] = n_old + i
        idx = torch.tensor([self.rows[k] for k in keys], dtype=torch.long)
        self.features[idx] = features
        self.signatures[idx] = signatures

    def lookup(self, keys: list[tuple[str, int]], signatures: Tensor, encode_at) -> Tensor:
        """Features of the N images whose dataset identities are `keys` and thumbnails `signatures` (N, D).

        ``encode_at(positions)`` returns the features of the images at those positions (a list of ints) and is only
        called for the misses, so that the caller never has to gather all N images into one tensor.
        """
        signatures = signatures.cpu()
        rows = torch.tensor([self.rows.get(k, -1) for k in keys], dtype=torch.long)
        found = rows >= 0
        valid = found.clone()
        if found.any() and self.signatures.numel():
            diff = (self.signatures[rows[found]] - signatures[found]).abs().amax(dim=1)
            valid[found] = diff <= self.SIGNATURE_ATOL
        n_mismatch = int((found & ~valid).sum())
        if n_mismatch:
            self.mismatches += n_mismatch
            if not self._warned:
                logger.warning(
                    "act_goal_cvae feature cache: %d cached frame(s) came back with different images (image "
                    "augmentation?); they are recomputed. With augmentation, set --policy.cache_backbone_features="
                    "false: the cache cannot help.",
                    n_mismatch,
                )
                self._warned = True
        out = torch.empty(len(keys), self.feature_dim)
        if valid.any():
            out[valid] = self.features[rows[valid]]
        todo = (~valid).nonzero().flatten().tolist()
        self.hits += len(keys) - len(todo)
        if todo:
            # One backbone pass per distinct (key, image) among the misses: the history of a sample overlaps with its
            # neighbours' and the episode start is repeated as padding.
            representative: dict[tuple[str, int], int] = {}
            compute: list[int] = []
            for i in todo:
                r = representative.get(keys[i])
                if r is None or (signatures[i] - signatures[r]).abs().amax() > self.SIGNATURE_ATOL:
                    if r is None:
                        representative[keys[i]] = i
                    compute.append(i)
            features = encode_at(compute).detach().float().cpu()
            self.misses += len(compute)
            out[compute] = features
            pos = {i: j for j, i in enumerate(compute)}
            for i in todo:
                if i not in pos:
                    out[i] = features[pos[representative[keys[i]]]]
            self._store([keys[i] for i in compute], features, signatures[compute])
        return out

    def state_dict(self) -> dict:
        keys = sorted(self.rows, key=self.rows.get)
        return {
            "key": self.key,
            "kinds": [k[0] for k in keys],
            "ids": torch.tensor([k[1] for k in keys], dtype=torch.long),
            "features": self.features[: len(keys)].clone(),
            "signatures": self.signatures[: len(keys)].clone(),
        }

    def load_state_dict(self, state: dict) -> None:
        if state["key"] != self.key:
            raise ValueError(f"Feature cache file is for key {state['key']}, not {self.key}.")
        keys = list(zip(state["kinds"], state["ids"].tolist(), strict=True))
        if keys:
            self._store(keys, state["features"], state["signatures"])


# --------------------------------------------------------------------------------------------------------------------
# The network
# --------------------------------------------------------------------------------------------------------------------


class ActGoalCvae(nn.Module):
    """The trainable part: input projections, transformer, action head and CVAE encoder (see the module docstring)."""

    def __init__(self, config: ActGoalCvaeConfig, keypoint_dim: int):
        super().__init__()
        self.config = config
        d = config.dim_model
        state_dim = config.joint_dims
        self.action_dim = config.action_feature.shape[0]

        # Input layers.
        self.rgb_proj = nn.Linear(keypoint_dim, d)
        if config.use_joint_inputs:
            self.joint_proj = nn.Linear(state_dim, d)
        self.fuse_proj = nn.Linear(2 * d if config.use_joint_inputs else d, d)
        self.style_proj = nn.Linear(config.latent_dim, d)

        n_tokens = 1 + config.n_obs_steps + (1 if config.use_goal_image else 0)
        self.encoder_pos_embed = nn.Embedding(n_tokens, d)

        encoder_layer = nn.TransformerEncoderLayer(
            d,
            config.n_heads,
            config.dim_feedforward,
            config.dropout,
            activation=config.feedforward_activation,
            batch_first=True,
            norm_first=config.pre_norm,
        )
        self.encoder = nn.TransformerEncoder(
            encoder_layer,
            config.n_encoder_layers,
            norm=nn.LayerNorm(d) if config.pre_norm else None,
            enable_nested_tensor=False,
        )
        decoder_layer = nn.TransformerDecoderLayer(
            d,
            config.n_heads,
            config.dim_feedforward,
            config.dropout,
            activation=config.feedforward_activation,
            batch_first=True,
            norm_first=config.pre_norm,
        )
        self.decoder = nn.TransformerDecoder(decoder_layer, config.n_decoder_layers, norm=nn.LayerNorm(d))
        self.decoder_queries = nn.Embedding(config.chunk_size, d)
        self.action_head = nn.Linear(d, self.action_dim)

        # CVAE encoder: the flattened chunk → (μ, log σ²).
        if config.use_vae:
            h = config.cvae_hidden_dim
            self.cvae_encoder = nn.Sequential(
                nn.Linear(config.chunk_size * self.action_dim, h),
                nn.ReLU(),
                nn.Linear(h, h),
                nn.ReLU(),
                nn.Linear(h, 2 * config.latent_dim),
            )

        for p in list(self.encoder.parameters()) + list(self.decoder.parameters()):
            if p.dim() > 1:
                nn.init.xavier_uniform_(p)

    def encode_latent(self, target_chunk: Tensor) -> tuple[Tensor, Tensor]:
        mu_logvar = self.cvae_encoder(target_chunk.flatten(1))
        return mu_logvar.chunk(2, dim=-1)

    def forward(self, keypoints: Tensor, joints: Tensor | None, goal_keypoints: Tensor | None, z: Tensor) -> Tensor:
        """keypoints (B, S, K), joints (B, S, 6), goal_keypoints (B, K), z (B, L) → (B, H, A) normalised outputs."""
        tokens_t = self.rgb_proj(keypoints)
        if self.config.use_joint_inputs:
            tokens_t = torch.cat([tokens_t, self.joint_proj(joints)], dim=-1)
        tokens = [self.style_proj(z).unsqueeze(1), F.gelu(self.fuse_proj(tokens_t))]
        if self.config.use_goal_image:
            tokens.append(self.rgb_proj(goal_keypoints).unsqueeze(1))
        encoder_in = torch.cat(tokens, dim=1) + self.encoder_pos_embed.weight.unsqueeze(0)
        memory = self.encoder(encoder_in)
        queries = self.decoder_queries.weight.unsqueeze(0).expand(encoder_in.shape[0], -1, -1)
        return self.action_head(self.decoder(queries, memory))


# --------------------------------------------------------------------------------------------------------------------
# The policy
# --------------------------------------------------------------------------------------------------------------------


def _affine_from_stats(stats: dict | None, mode: NormalizationMode, dim: int) -> tuple[Tensor, Tensor]:
    """(offset, scale) with normalised = (raw − offset) / scale, matching LeRobot's (un)normaliser; NaN if unknown."""
    nan = torch.full((dim,), float("nan"))
    if mode == NormalizationMode.IDENTITY:
        return torch.zeros(dim), torch.ones(dim)
    if not stats:
        return nan, nan.clone()

    def get(name):
        return torch.as_tensor(stats[name], dtype=torch.float32).reshape(dim)

    if mode == NormalizationMode.MEAN_STD and "mean" in stats and "std" in stats:
        return get("mean"), get("std")
    if mode == NormalizationMode.MIN_MAX and "min" in stats and "max" in stats:
        lo, hi = get("min"), get("max")
        return (hi + lo) / 2, (hi - lo) / 2
    return nan, nan.clone()


class ActGoalCvaePolicy(PreTrainedPolicy):
    """Goal-conditioned ACT-CVAE policy for IRIS (see the module docstring and `ActGoalCvaeConfig`)."""

    config_class = ActGoalCvaeConfig
    name = "act_goal_cvae"

    # Set by `from_pretrained`: the checkpoint holds the backbone weights, so the torchvision ones are not loaded.
    _skip_backbone_weights = False

    def __init__(self, config: ActGoalCvaeConfig, dataset_stats: dict | None = None, dataset_meta=None, **kwargs):
        super().__init__(config)
        config.validate_features()
        if dataset_meta is not None:  # built for training on a dataset: read it without LeRobot's extra decoding
            from lerobot_iris.compat import dataset_columns

            dataset_columns.apply()
        self.config = config
        self.camera_key = config.camera_key

        self.backbone = make_backbone(config, load_weights=not type(self)._skip_backbone_weights)
        # ImageNet's channel mean and std, which torchvision's ResNet weights expect (constants: not saved).
        self.register_buffer("image_mean", torch.tensor(IMAGENET_STATS["mean"]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("image_std", torch.tensor(IMAGENET_STATS["std"]).view(1, 3, 1, 1), persistent=False)
        with torch.no_grad():
            size = config.image_size or tuple(config.input_features[self.camera_key].shape[-2:])
            probe = self.backbone(torch.zeros(1, 3, *size))
        self.keypoint_dim = 2 * probe.shape[1]
        self.model = self._build_model(config, self.keypoint_dim)
        if config.fast_cpu_dropout:  # cheaper CPU masks, the same distribution (see `policies/dropout.py`)
            use_fast_dropout(self.model)

        # Joint (un)normalisation in raw radians, for the deployment clamp/EMA and incremental actions. The same
        # numbers as the processors' (both come from the dataset stats); saved with the weights.
        state_dim = config.robot_state_feature.shape[0]
        action_dim = config.action_feature.shape[0]
        stats = dataset_stats or {}
        s_off, s_scale = _affine_from_stats(
            stats.get(OBS_STATE), config.normalization_mapping.get("STATE", NormalizationMode.IDENTITY), state_dim
        )
        s_off, s_scale = s_off[: config.joint_dims].clone(), s_scale[: config.joint_dims].clone()  # joint positions
        a_off, a_scale = _affine_from_stats(
            stats.get(ACTION), config.normalization_mapping.get("ACTION", NormalizationMode.IDENTITY), action_dim
        )
        self.register_buffer("state_offset", s_off)
        self.register_buffer("state_scale", s_scale)
        self.register_buffer("action_offset", a_off)
        self.register_buffer("action_scale", a_scale)

        self._dataset_fingerprint = self._fingerprint_dataset(dataset_meta)
        self._backbone_hash: str | None = None
        self._feature_cache: BackboneFeatureCache | None = None
        self.register_load_state_dict_post_hook(lambda module, incompatible: module._invalidate_backbone_cache())

        self.reset()

    # ---------------------------------------------------------------- LeRobot API

    def _build_model(self, config: ActGoalCvaeConfig, keypoint_dim: int) -> nn.Module:
        """The trainable head over (keypoints, joints, goal keypoints, z); subclasses (vanilla BC) swap it."""
        return ActGoalCvae(config, keypoint_dim)

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, *args, **kwargs):
        cls._skip_backbone_weights = True
        try:
            return super().from_pretrained(pretrained_name_or_path, *args, **kwargs)
        finally:
            cls._skip_backbone_weights = False

    def get_optim_params(self) -> list:
        return [p for p in self.parameters() if p.requires_grad]

    def train(self, mode: bool = True):
        super().train(mode)
        # Frozen for real: BatchNorm running statistics of the backbone never update.
        self.backbone.eval()
        return self

    def reset(self):
        """Clear the observation history, the goal features and the command filter (start of every episode)."""
        self._history: deque[tuple[Tensor, Tensor]] = deque(maxlen=self.config.n_obs_steps)
        self._goal_keypoints: Tensor | None = None
        self._last_command: Tensor | None = None  # radians, the filters' state (None while both are off)
        self._last_output: Tensor | None = None  # the normalised command last returned
        self._calls_since_reset = 0
        # Whether the last select_action call ran the model (False on the calls between plans; see `replan_every`).
        self.planned_last_step = False

    # inference_mode, not just no_grad: no version counters or views tracked, ~15 % off the transformer's time on CPU.
    # lerobot-eval and lerobot-rollout call select_action inside inference_mode too. (encode_images stays no_grad:
    # training feeds its keypoints to layers that autograd must save inputs of.)
    @torch.inference_mode()
    def predict_action_chunk(self, batch: dict[str, Tensor]) -> Tensor:
        """The (B, H, A) chunk of normalised absolute joint targets for the current observation (z = 0).

        A single-step batch (camera (B, C, H, W)) is one new observation: its keypoints are appended to the history.
        A windowed batch (camera (B, S[+1], C, H, W), as the dataset yields) is predicted from its own frames.
        """
        if self.training:  # a walk over every submodule: not on each deployment step
            self.eval()
        if batch[self.camera_key].dim() == 5:
            keypoints, joints, goal = self._window_inputs(batch, use_cache=False)
        else:
            keypoints, joints, goal = self._step_inputs(batch)
        z = torch.zeros(keypoints.shape[0], self.config.latent_dim, device=keypoints.device)
        return self._decode(keypoints, joints, goal, z)

    @torch.inference_mode()
    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        """One normalised joint command: q̂_{t+k} of a fresh chunk, EMA-filtered, then clamped near the measured joints.

        The policy plans on every ``replan_every``-th call after a ``reset()`` (the first included); on the calls
        between, the observation is not used and the last command is repeated, clamped again near the joints measured
        now. The filters run in radians (see `ActGoalCvaeConfig`); the returned command is normalised with the action
        stats so that the standard postprocessor turns it back into radians.
        """
        self.planned_last_step = self._calls_since_reset % self.config.replan_every == 0
        self._calls_since_reset += 1
        if self.planned_last_step:
            self._last_output = self._plan_command(batch)
        elif self.config.max_joint_step is not None:
            self._last_command = self.clamp_near(self._last_command, self._measured_joints(batch))
            self._last_output = self._action_from_raw(self._last_command)
        return self._last_output

    def _plan_command(self, batch: dict[str, Tensor]) -> Tensor:
        chunk = self.predict_action_chunk(batch)
        target = chunk[:, self.config.lookahead - 1]
        if self.config.ema_alpha is None and self.config.max_joint_step is None:
            return target
        command = self.filter_command(self._action_to_raw(target), self._measured_joints(batch))
        return self._action_from_raw(command)

    def _measured_joints(self, batch: dict[str, Tensor]) -> Tensor:
        """The current joint positions in radians (the last history frame of a windowed batch)."""
        state = batch[OBS_STATE][..., : self.config.joint_dims]
        return self._state_to_raw(state[:, self.config.n_obs_steps - 1] if state.dim() == 3 else state)

    def filter_command(self, target: Tensor, measured: Tensor) -> Tensor:
        """The deployment filters in radians: cmd = clamp(α·target + (1 − α)·cmd_prev, measured ± δmax).

        After `reset()` cmd_prev is the measured position. The filter state is the command actually sent.
        """
        command = target
        if self.config.ema_alpha is not None:
            previous = measured if self._last_command is None else self._last_command
            command = self.config.ema_alpha * target + (1.0 - self.config.ema_alpha) * previous
        if self.config.max_joint_step is not None:
            command = self.clamp_near(command, measured)
        self._last_command = command
        return command

    def clamp_near(self, command: Tensor, measured: Tensor) -> Tensor:
        """The safety bound: ``command`` clamped to within ``max_joint_step`` (rad) of the measured joints."""
        step = self.config.max_joint_step
        return torch.maximum(torch.minimum(command, measured + step), measured - step)

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict]:
        """Training / validation loss on a windowed batch from the dataset."""
        keypoints, joints, goal = self._window_inputs(batch, use_cache=self.config.cache_backbone_features)
        target = batch[ACTION]
        b = target.shape[0]
        valid = ~batch["action_is_pad"] if "action_is_pad" in batch else torch.ones(target.shape[:2], dtype=torch.bool)
        valid = valid.to(target.device)

        offset = self._incremental_offset(joints) if self.config.incremental_actions else None
        mu = log_var = None
        if self.config.use_vae:
            cvae_target = target if offset is None else target - offset
            mu, log_var = self.model.encode_latent(cvae_target)
            z = mu + torch.exp(0.5 * log_var) * torch.randn_like(mu) if self.training else mu
        else:
            z = torch.zeros(b, self.config.latent_dim, device=target.device)
        pred = self.model(keypoints, joints, goal, z)
        if offset is not None:
            pred = pred + offset

        mask = valid.unsqueeze(-1).to(pred.dtype)
        mse = (((pred - target) ** 2) * mask).sum(dim=(1, 2)) / (mask.sum(dim=(1, 2)) * pred.shape[-1]).clamp_min(1)
        pair_mask = (valid[:, 1:] & valid[:, :-1]).unsqueeze(-1).to(pred.dtype)
        smooth = ((pred[:, 1:] - pred[:, :-1]).abs() * pair_mask).sum(dim=(1, 2)) / (
            pair_mask.sum(dim=(1, 2)) * pred.shape[-1]
        ).clamp_min(1)
        per_sample = mse + self.config.smoothness_weight * smooth
        if mu is not None:
            kld = (-0.5 * (1 + log_var - mu.pow(2) - log_var.exp())).sum(-1)
            per_sample = per_sample + self.config.kl_weight * kld
        else:
            kld = torch.zeros_like(mse)

        loss_dict = {
            "mse_loss": mse.mean().item(),
            "kld_loss": kld.mean().item(),
            "smooth_loss": smooth.mean().item(),
        }
        if reduction == "none":
            return per_sample, loss_dict
        loss = per_sample.mean()
        loss_dict["loss"] = loss.item()
        return loss, loss_dict

    # ---------------------------------------------------------------- features

    def encode_images(self, images: Tensor) -> Tensor:
        """(N, C, H, W) normalised images → (N, K) spatial-softmax keypoints. The one path for frames and goals."""
        images = images.float()
        if self.config.image_size is not None and tuple(images.shape[-2:]) != tuple(self.config.image_size):
            images = F.interpolate(images, size=self.config.image_size, mode="bilinear", align_corners=False)
        images = (images - self.image_mean) / self.image_std  # the backbone's ImageNet convention (see the config)
        images = images.contiguous(memory_format=torch.channels_last)
        with torch.no_grad():
            return spatial_softmax(self.backbone(images))

    def _encode_windows(self, images: Tensor) -> Tensor:
        """(B, T, C, H, W) → (B, T, K)."""
        b, t = images.shape[:2]
        return self.encode_images(images.flatten(0, 1)).unflatten(0, (b, t))

    def _window_inputs(self, batch: dict[str, Tensor], use_cache: bool) -> tuple[Tensor, Tensor, Tensor | None]:
        """Keypoints (B, S, K), joints (B, S, 6) and goal keypoints (B, K) of a windowed (dataset) batch."""
        s = self.config.n_obs_steps
        images = batch[self.camera_key]
        if images.shape[1] < s:
            raise ValueError(f"{self.camera_key} has {images.shape[1]} frames; the policy needs {s} (history S).")
        # Joint positions only; the state of the goal index (if any) is not an input.
        joints = batch[OBS_STATE][:, :s, : self.config.joint_dims]
        goal_images = None
        if self.config.use_goal_image:
            if GOAL_IMAGE_KEY in batch:
                goal_images = batch[GOAL_IMAGE_KEY]
                goal_images = goal_images[:, -1] if goal_images.dim() == 5 else goal_images
            elif images.shape[1] == s + 1:
                goal_images = images[:, s]  # the GOAL_DELTA_INDEX frame: the episode's last frame
            else:
                raise ValueError(
                    f"No goal image: the batch has no {GOAL_IMAGE_KEY} and {self.camera_key} has no goal frame "
                    f"(expected {s + 1} frames from observation_delta_indices, got {images.shape[1]})."
                )
        history = images[:, :s]

        cache_keys = self._cache_keys(batch) if use_cache else None
        if cache_keys is None:
            keypoints = self._encode_windows(history)
            goal = self.encode_images(goal_images) if goal_images is not None else None
            return keypoints, joints, goal

        # Thumbnails and the images of the misses are taken from the batch's tensors in place: gathering the whole
        # (B, S + 1, 3, 224, 224) batch into one flat copy would cost more than the model's forward pass.
        frame_keys, goal_keys = cache_keys
        b, t = images.shape[:2]
        keys = [("frame", int(i)) for i in frame_keys.flatten().tolist()]
        # Thumbnails of all T frames at once: `images` is contiguous, so this reshape is a view (of `history`, a
        # slice, it would be a copy).
        thumbnails = image_thumbnail(images.reshape(b * t, *images.shape[2:])).unflatten(0, (b, t))
        signatures = thumbnails[:, :s].flatten(0, 1)
        if goal_images is not None:
            keys += [("goal", int(e)) for e in goal_keys.tolist()]
            goal_signatures = thumbnails[:, s] if GOAL_IMAGE_KEY not in batch else image_thumbnail(goal_images)
            signatures = torch.cat([signatures, goal_signatures])

        def encode_at(positions: list[int]) -> Tensor:
            picked = [history[p // s, p % s] if p < b * s else goal_images[p - b * s] for p in positions]
            return self.encode_images(torch.stack(picked))

        feats = self._get_feature_cache().lookup(keys, signatures, encode_at).to(images.device)
        keypoints = feats[: b * s].unflatten(0, (b, s))
        goal = feats[b * s :] if goal_images is not None else None
        return keypoints, joints, goal

    def _cache_keys(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor] | None:
        """Global dataset frame indices (B, S) of the history and episode indices (B,) of the goals, if derivable.

        The dataset clamps history indices below the episode start to the first frame and flags them in `_is_pad`;
        the padded offsets are the leading ones, so frame(d) = index + max(d, first non-padded offset).
        """
        pad_key = f"{self.camera_key}_is_pad"
        if "index" not in batch or "episode_index" not in batch or pad_key not in batch:
            return None
        s = self.config.n_obs_steps
        index = batch["index"].reshape(-1).long().cpu()
        pad = batch[pad_key][:, :s].bool().cpu()
        offsets = torch.arange(-(s - 1), 1)
        first_valid = -(s - 1) + pad.sum(dim=1)
        frames = index[:, None] + torch.maximum(offsets[None, :], first_valid[:, None])
        return frames, batch["episode_index"].reshape(-1).long().cpu()

    def _step_inputs(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor, Tensor | None]:
        """Append one observation to the history; return the padded history and the episode's goal keypoints."""
        keypoints = self.encode_images(batch[self.camera_key])
        joints = batch[OBS_STATE][..., : self.config.joint_dims]
        if not self._history:
            for _ in range(self.config.n_obs_steps - 1):
                self._history.append((keypoints, joints))  # pad the episode start by repeating the first frame
        self._history.append((keypoints, joints))
        goal = None
        if self.config.use_goal_image:
            if self._goal_keypoints is None:
                if GOAL_IMAGE_KEY not in batch:
                    raise KeyError(
                        f"act_goal_cvae needs the goal image `{GOAL_IMAGE_KEY}` in the observation at inference (the "
                        "simulator provides it; on the arm, give the robot a picture of the goal framing: "
                        "--robot.goal_image=goal.png, e.g. from iris-goal-frame)."
                    )
                self._goal_keypoints = self.encode_images(batch[GOAL_IMAGE_KEY])
            goal = self._goal_keypoints
        return (
            torch.stack([h[0] for h in self._history], dim=1),
            torch.stack([h[1] for h in self._history], dim=1),
            goal,
        )

    def _decode(self, keypoints: Tensor, joints: Tensor, goal: Tensor | None, z: Tensor) -> Tensor:
        pred = self.model(keypoints, joints, goal, z)
        if self.config.incremental_actions:
            pred = pred + self._incremental_offset(joints)
        return pred

    # ---------------------------------------------------------------- units

    def _require_stats(self) -> None:
        if not (torch.isfinite(self.state_scale).all() and torch.isfinite(self.action_scale).all()):
            raise ValueError(
                "act_goal_cvae has no state/action statistics (build it with dataset_stats, e.g. through make_policy "
                "with the dataset metadata, or load a trained checkpoint): they are needed for incremental actions "
                "and for the deployment clamp/EMA in radians."
            )

    def _state_to_raw(self, state: Tensor) -> Tensor:
        self._require_stats()
        return state * (self.state_scale + 1e-8) + self.state_offset  # inverse of the normaliser

    def _action_to_raw(self, action: Tensor) -> Tensor:
        self._require_stats()
        return action * self.action_scale + self.action_offset  # what the unnormaliser does

    def _action_from_raw(self, action: Tensor) -> Tensor:
        scale = torch.where(self.action_scale == 0, torch.ones_like(self.action_scale), self.action_scale)
        return (action - self.action_offset) / scale  # exact inverse of the unnormaliser

    def _incremental_offset(self, joints: Tensor) -> Tensor:
        """The current joints q_now in normalised action units, (B, 1, A), added to the predicted increments."""
        q_now = self._state_to_raw(joints[:, -1])
        return self._action_from_raw(q_now).unsqueeze(1)

    # ---------------------------------------------------------------- cache plumbing

    @staticmethod
    def _fingerprint_dataset(dataset_meta) -> str:
        if dataset_meta is None:
            return "unknown-dataset"
        info = getattr(dataset_meta, "info", {})
        try:
            info = info.to_dict() if hasattr(info, "to_dict") else dict(info)
            info_text = json.dumps(info, sort_keys=True, default=str)
        except (TypeError, ValueError):
            info_text = repr(info)
        parts = [str(getattr(dataset_meta, "repo_id", "")), str(getattr(dataset_meta, "root", "")), info_text]
        return hashlib.sha1("|".join(parts).encode()).hexdigest()

    def _invalidate_backbone_cache(self) -> None:
        self._backbone_hash = None
        self._feature_cache = None

    def backbone_hash(self) -> str:
        if self._backbone_hash is None:
            h = hashlib.sha1()
            for name, tensor in self.backbone.state_dict().items():
                h.update(name.encode())
                h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
            self._backbone_hash = h.hexdigest()
        return self._backbone_hash

    # Bumped when what a cache file holds changes meaning (3: 16 × 16 pixel samples of the images as stored, [0, 1]).
    FEATURE_CACHE_FORMAT = "3"

    def feature_cache_key(self) -> str:
        parts = [self.backbone_hash(), self._dataset_fingerprint, self.camera_key, str(self.config.image_size)]
        parts.append(self.FEATURE_CACHE_FORMAT)
        return hashlib.sha1("|".join(parts).encode()).hexdigest()[:16]

    def _feature_cache_file(self, key: str) -> Path | None:
        if not self.config.backbone_feature_cache_dir:
            return None
        return Path(self.config.backbone_feature_cache_dir) / f"act_goal_cvae_features_{key}.pt"

    def _get_feature_cache(self) -> BackboneFeatureCache:
        key = self.feature_cache_key()
        if self._feature_cache is None or self._feature_cache.key != key:
            self._feature_cache = BackboneFeatureCache(key, self.keypoint_dim)
            path = self._feature_cache_file(key)
            if path is not None and path.is_file():
                self._feature_cache.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
                logger.info("Loaded %d cached backbone features from %s", len(self._feature_cache), path)
        return self._feature_cache

    def save_feature_cache(self) -> Path | None:
        """Write the feature cache to `backbone_feature_cache_dir` (also done with every `save_pretrained`)."""
        cache = self._feature_cache
        path = self._feature_cache_file(cache.key) if cache is not None else None
        if path is None or len(cache) == 0:
            return None
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        torch.save(cache.state_dict(), tmp)
        tmp.replace(path)
        return path

    def _save_pretrained(self, save_directory: Path, *args, **kwargs) -> None:
        super()._save_pretrained(save_directory, *args, **kwargs)
        self.save_feature_cache()


def count_parameters(policy: ActGoalCvaePolicy) -> dict[str, int]:
    """Parameter counts by part, as the paper reports them (frozen backbone, input layers, CVAE, transformer)."""

    def n(module: nn.Module | None) -> int:
        return sum(p.numel() for p in module.parameters()) if module is not None else 0

    m = policy.model
    input_layers = n(m.rgb_proj) + n(getattr(m, "joint_proj", None)) + n(m.fuse_proj) + n(m.style_proj)
    counts = {
        "backbone_frozen": n(policy.backbone),
        "input_layers": input_layers,
        "cvae_encoder": n(getattr(m, "cvae_encoder", None)),
        "transformer": n(m.encoder) + n(m.decoder),
        "embeddings_and_head": n(m.encoder_pos_embed) + n(m.decoder_queries) + n(m.action_head),
    }
    counts["trainable"] = sum(p.numel() for p in policy.parameters() if p.requires_grad)
    counts["total"] = sum(p.numel() for p in policy.parameters())
    return counts


__all__ = ["ActGoalCvae", "ActGoalCvaePolicy", "BackboneFeatureCache", "count_parameters"]
