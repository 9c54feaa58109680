"""The training update's CPU speed-ups: NumPy-drawn dropout masks and the fused AdamW preset, same maths as torch's."""

import draccus
import pytest
import torch
from lerobot.optim import OptimizerConfig
from test_act_goal_cvae_model import make_policy
from test_vanilla_bc import make_bc
from torch import nn

from lerobot_iris.policies import dropout
from lerobot_iris.policies.dropout import FastCpuDropout, use_fast_dropout
from lerobot_iris.policies.optim import FusedAdamWConfig

P = 0.1


def test_dropout_in_eval_mode_is_the_identity():
    x = torch.randn(64, 32)
    assert torch.equal(FastCpuDropout(P).eval()(x), x)


def test_dropout_zeroes_a_fraction_p_and_scales_the_rest_as_torch_does():
    n = 1_000_000
    y = FastCpuDropout(P).train()(torch.ones(1000, 1000))
    zeroed = (y == 0).float().mean().item()
    assert abs(zeroed - P) < 5 * (P * (1 - P) / n) ** 0.5  # 5 standard deviations: 0.0015
    torch_scale = nn.Dropout(P).train()(torch.ones(10_000)).max()
    assert torch.equal(y[y != 0].unique(), torch_scale.reshape(1))


def test_dropout_masks_follow_torchs_seed():
    d = FastCpuDropout(P).train()
    x = torch.ones(200, 300)
    torch.manual_seed(3)
    first = d(x)
    torch.manual_seed(3)
    assert torch.equal(d(x), first)
    torch.manual_seed(4)
    assert not torch.equal(d(x), first)
    assert not torch.equal(d(x), d(x))  # the generator moves on between calls


def test_dropout_gradient_is_the_same_mask():
    x = torch.randn(50, 40, requires_grad=True)
    torch.manual_seed(0)
    y = FastCpuDropout(P).train()(x)
    y.backward(torch.ones_like(y))
    assert torch.allclose(x.grad * x.detach(), y.detach(), atol=1e-6)  # grad = mask / (1 - p), y = x · mask / (1 - p)
    assert torch.equal(x.grad == 0, y.detach() == 0)


def test_dropout_keeps_the_input_dtype():
    assert FastCpuDropout(P).train()(torch.ones(100, dtype=torch.float64)).dtype == torch.float64


def test_dropout_leaves_other_devices_to_torch(monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError("NumPy masks drawn for a tensor that is not on the CPU")

    monkeypatch.setattr(dropout.np.random, "Generator", fail)
    y = FastCpuDropout(P).train()(torch.ones(10, 10, device="meta"))
    assert y.device.type == "meta"


@pytest.mark.parametrize("make", [make_policy, make_bc], ids=["act_goal_cvae", "vanilla_bc"])
def test_policies_use_the_fast_dropout_unless_switched_off(make):
    def dropout_types(policy):
        return {type(m) for m in policy.modules() if isinstance(m, nn.Dropout)}

    assert dropout_types(make()) == {FastCpuDropout}
    assert dropout_types(make(fast_cpu_dropout=False)) == {nn.Dropout}


def test_use_fast_dropout_keeps_p_and_the_state_dict():
    model = nn.Sequential(nn.Linear(4, 4), nn.Dropout(0.3), nn.Sequential(nn.Dropout(0.2)))
    before = model.state_dict()
    use_fast_dropout(model)
    assert [type(m) for m in (model[1], model[2][0])] == [FastCpuDropout, FastCpuDropout]
    assert (model[1].p, model[2][0].p) == (0.3, 0.2)
    assert before.keys() == model.state_dict().keys()


def test_the_training_preset_is_the_fused_adamw_with_the_papers_numbers():
    policy = make_policy()
    preset = policy.config.get_optimizer_preset()
    assert isinstance(preset, FusedAdamWConfig) and preset.fused
    optimizer = preset.build(policy.get_optim_params())
    assert isinstance(optimizer, torch.optim.AdamW)
    assert optimizer.defaults["fused"]
    assert (optimizer.defaults["lr"], optimizer.defaults["weight_decay"]) == (1e-4, 1e-4)
    looped = make_policy(optimizer_fused=False).config.get_optimizer_preset().build(policy.get_optim_params())
    assert not looped.defaults["fused"]


def test_fused_and_looped_adamw_make_the_same_update():
    torch.manual_seed(0)
    start = [torch.randn(30, 20), torch.randn(20)]
    params = {fused: [nn.Parameter(p.clone()) for p in start] for fused in (True, False)}
    optimizers = {fused: FusedAdamWConfig(lr=1e-2, fused=fused).build(ps) for fused, ps in params.items()}
    for _ in range(5):
        grads = [torch.randn_like(p) for p in params[True]]
        for fused, optimizer in optimizers.items():
            for p, g in zip(params[fused], grads, strict=True):
                p.grad = g.clone()
            optimizer.step()
    for a, b in zip(params[True], params[False], strict=True):
        assert torch.allclose(a, b, atol=1e-6)
    assert not torch.allclose(params[True][0], start[0], atol=1e-3)  # the steps moved the parameters


def test_the_optimizer_config_survives_a_saved_train_config():
    # lerobot-train writes train_config.json with draccus; a resumed run parses the optimizer back by its type name.
    preset = FusedAdamWConfig(lr=3e-4, fused=True)
    encoded = draccus.encode(preset, OptimizerConfig)
    assert encoded["type"] == "fused_adamw"
    decoded = draccus.decode(OptimizerConfig, encoded)
    assert decoded == preset
