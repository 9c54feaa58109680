"""The vanilla BC baseline: a policy type of its own that shares the ACT-CVAE's inputs, with an MLP head."""

import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.factory import get_policy_class, make_policy_config, make_pre_post_processors
from test_act_goal_cvae_model import CAM, step_obs, window_batch

from lerobot_iris.policies.vanilla_bc.modeling_vanilla_bc import VanillaBcMlp, VanillaBcPolicy

SIZE = 64


def make_bc(**overrides) -> VanillaBcPolicy:
    torch.manual_seed(0)
    cfg = make_policy_config(
        "vanilla_bc",
        input_features={
            "observation.state": PolicyFeature(FeatureType.STATE, (18,)),
            CAM: PolicyFeature(FeatureType.VISUAL, (3, SIZE, SIZE)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (6,))},
        device="cpu",
        pretrained_backbone_weights=None,
        image_size=None,
        push_to_hub=False,
        **overrides,
    )
    stats = {
        "observation.state": {"mean": torch.zeros(18), "std": torch.ones(18)},
        "action": {"mean": torch.zeros(6), "std": torch.ones(6)},
    }
    return VanillaBcPolicy(cfg, dataset_stats=stats)


def test_factory_lookup_and_mlp_head():
    assert get_policy_class("vanilla_bc") is VanillaBcPolicy
    policy = make_bc()
    assert policy.config.type == "vanilla_bc"
    assert isinstance(policy.model, VanillaBcMlp)
    pre, post = make_pre_post_processors(policy.config, dataset_stats=None)
    assert pre is not None and post is not None
    # Trainable parameters are the MLP's only: the backbone stays frozen.
    trainable = {n for n, p in policy.named_parameters() if p.requires_grad}
    assert trainable and all(n.startswith("model.mlp") for n in trainable)


def test_training_loss_is_mse_only_and_falls():
    policy = make_bc(optimizer_lr=1e-3, dropout=0.0)
    batch = window_batch()
    optimizer = policy.config.get_optimizer_preset().build(policy.get_optim_params())
    policy.train()
    losses = []
    for _ in range(40):
        loss, out = policy.forward(batch)
        assert out["kld_loss"] == 0.0
        assert out["loss"] == pytest.approx(out["mse_loss"], rel=1e-5)  # MSE only
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] / 5


def test_select_action_runs_and_save_load_round_trip(tmp_path):
    policy = make_bc()
    policy.reset()
    first = policy.select_action(step_obs())
    assert first.shape == (1, 6)
    policy.save_pretrained(tmp_path)
    loaded = VanillaBcPolicy.from_pretrained(tmp_path)
    policy.reset()
    loaded.reset()
    torch.testing.assert_close(policy.select_action(step_obs(seed=3)), loaded.select_action(step_obs(seed=3)))
