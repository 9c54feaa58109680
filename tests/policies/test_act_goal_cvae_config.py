"""act_goal_cvae: registration, factory lookup by name, delta indices, cheap import, processors."""

import subprocess
import sys

import pytest
import torch
from act_goal_cvae_helpers import load_dataset, make_cfg

from lerobot_iris.policies.act_goal_cvae.configuration_act_goal_cvae import (
    GOAL_DELTA_INDEX,
    GOAL_IMAGE_KEY,
    ActGoalCvaeConfig,
)


def test_factory_finds_config_policy_and_processors_by_name(tiny_dataset_root):
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from lerobot_iris.policies.act_goal_cvae.modeling_act_goal_cvae import ActGoalCvaePolicy

    cfg = make_cfg()
    assert isinstance(cfg, ActGoalCvaeConfig) and cfg.type == "act_goal_cvae"
    assert get_policy_class("act_goal_cvae") is ActGoalCvaePolicy

    ds = load_dataset(tiny_dataset_root, cfg)
    from lerobot.policies.factory import make_policy

    make_policy(cfg, ds_meta=ds.meta)  # fills the features
    pre, post = make_pre_post_processors(cfg, dataset_stats=ds.meta.stats)
    step_names = [type(s).__name__ for s in pre.steps]
    assert "NormalizerProcessorStep" in step_names
    assert [type(s).__name__ for s in post.steps][0] == "UnnormalizerProcessorStep"

    # Images, the goal image included (a separate key at eval), pass through unnormalised: the policy applies the
    # backbone's ImageNet mean/std to the frames it encodes.
    img = torch.rand(3, 96, 96)
    out = pre({"observation.state": torch.zeros(18), "observation.images.wrist": img, GOAL_IMAGE_KEY: img.clone()})
    torch.testing.assert_close(out[GOAL_IMAGE_KEY][0], img)
    torch.testing.assert_close(out["observation.images.wrist"][0], img)


def test_images_are_normalised_inside_the_policy_only():
    from lerobot.configs import NormalizationMode

    with pytest.raises(ValueError, match="VISUAL.*must be IDENTITY"):
        make_cfg(normalization_mapping={"VISUAL": NormalizationMode.MEAN_STD})


def test_defaults_match_the_paper():
    cfg = make_cfg(pretrained_backbone_weights="ResNet18_Weights.IMAGENET1K_V1", image_size=(224, 224))
    assert cfg.observation_delta_indices == [-7, -6, -5, -4, -3, -2, -1, 0, GOAL_DELTA_INDEX]
    assert cfg.action_delta_indices == list(range(15))
    assert (cfg.dim_model, cfg.n_heads, cfg.dim_feedforward, cfg.n_encoder_layers, cfg.n_decoder_layers) == (
        256,
        8,
        1024,
        4,
        4,
    )
    assert (cfg.kl_weight, cfg.smoothness_weight, cfg.latent_dim, cfg.dropout) == (0.01, 0.01, 32, 0.1)
    assert (cfg.lookahead, cfg.ema_alpha, cfg.max_joint_step) == (1, 0.3, 0.2)
    assert cfg.replan_every == 1  # every frame, as the training clips' history (the paper's arm: 3, see the docs)
    opt = cfg.get_optimizer_preset()
    assert (opt.lr, opt.weight_decay) == (1e-4, 1e-4)
    assert cfg.get_scheduler_preset() is None
    assert ActGoalCvaeConfig.__dataclass_fields__["pretrained_backbone_weights"].default == (
        "ResNet18_Weights.IMAGENET1K_V1"
    )
    # Without the goal image there is no extra index.
    assert make_cfg(use_goal_image=False).observation_delta_indices == list(range(-7, 1))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"lookahead": 0},
        {"lookahead": 16},
        {"replan_every": 0},
        {"ema_alpha": 0.0},
        {"max_joint_step": -0.1},
        {"n_action_steps": 2},
    ],
)
def test_invalid_config_is_rejected(kwargs):
    with pytest.raises(ValueError):
        make_cfg(**kwargs)


def test_importing_the_config_is_cheap():
    """LeRobot imports plugins in every CLI: the config module must not import the model (or build anything)."""
    code = (
        "import sys; import lerobot_iris.policies.act_goal_cvae as p; "
        "import lerobot_iris.policies.act_goal_cvae.configuration_act_goal_cvae; "
        "bad = [m for m in sys.modules if m.endswith(('modeling_act_goal_cvae', 'processor_act_goal_cvae'))]; "
        "assert not bad, bad; print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "ok" in out.stdout


def test_train_config_file_parses_as_a_train_pipeline_config():
    from pathlib import Path

    import draccus
    from lerobot.configs.train import TrainPipelineConfig

    path = Path(__file__).parents[2] / "configs" / "train_act_goal_cvae.json"
    cfg = draccus.parse(TrainPipelineConfig, config_path=str(path), args=["--policy.pretrained_backbone_weights=null"])
    cfg.validate()
    assert cfg.policy.type == "act_goal_cvae" and cfg.policy.device == "cpu" and not cfg.policy.push_to_hub
    assert (cfg.optimizer.lr, cfg.optimizer.weight_decay, cfg.scheduler) == (1e-4, 1e-4, None)
