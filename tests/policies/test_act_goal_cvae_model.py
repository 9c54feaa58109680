"""act_goal_cvae: sizes, frozen backbone, feature cache, save/load, ablations, deployment history and filters."""

import json

import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature

from lerobot_iris.policies.act_goal_cvae.configuration_act_goal_cvae import GOAL_IMAGE_KEY, ActGoalCvaeConfig
from lerobot_iris.policies.act_goal_cvae.modeling_act_goal_cvae import (
    ActGoalCvaePolicy,
    BackboneWeightsUnavailableError,
    count_parameters,
    make_backbone,
)

CAM = "observation.images.wrist"
SIZE = 64  # small images keep the backbone cheap; 2 × 2 feature grid


def make_policy(size=SIZE, stats=None, **overrides) -> ActGoalCvaePolicy:
    torch.manual_seed(0)
    kwargs = {"device": "cpu", "pretrained_backbone_weights": None, "image_size": None, "push_to_hub": False}
    kwargs.update(overrides)
    cfg = ActGoalCvaeConfig(
        input_features={
            # The robot's 18-value state: 6 joint positions, then velocities and torques.
            "observation.state": PolicyFeature(FeatureType.STATE, (18,)),
            CAM: PolicyFeature(FeatureType.VISUAL, (3, size, size)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (6,))},
        **kwargs,
    )
    if stats is None:
        stats = {
            "observation.state": {"mean": torch.linspace(-0.5, 0.5, 18), "std": torch.linspace(0.5, 1.0, 18)},
            "action": {"mean": torch.linspace(-0.4, 0.6, 6), "std": torch.linspace(0.4, 0.9, 6)},
        }
    return ActGoalCvaePolicy(cfg, dataset_stats=stats)


def window_batch(b=3, s=8, size=SIZE, seed=0):
    g = torch.Generator().manual_seed(seed)
    pad = torch.zeros(b, s + 1, dtype=torch.bool)
    pad[:, -1] = True
    pad[0, :3] = True
    images = torch.randn(b, s + 1, 3, size, size, generator=g)
    images[0, :3] = images[0, 3]  # what the dataset's clamp does at an episode start
    return {
        CAM: images,
        f"{CAM}_is_pad": pad,
        "observation.state": torch.randn(b, s + 1, 18, generator=g),
        "action": torch.randn(b, 15, 6, generator=g),
        "action_is_pad": torch.zeros(b, 15, dtype=torch.bool),
        "index": torch.tensor([5, 40, 90][:b]),
        "episode_index": torch.tensor([0, 1, 2][:b]),
    }


def step_obs(size=SIZE, seed=0, goal_seed=100):
    g = torch.Generator().manual_seed(seed)
    return {
        CAM: torch.randn(1, 3, size, size, generator=g),
        "observation.state": torch.randn(1, 18, generator=g) * 0.1,
        GOAL_IMAGE_KEY: torch.randn(1, 3, size, size, generator=torch.Generator().manual_seed(goal_seed)),
    }


def test_parameter_counts_match_the_paper():
    """Paper: frozen backbone 11.2 M, input layers 404 k, CVAE encoder 105 k, transformer 7.4 M, trainable 7.9 M."""
    counts = count_parameters(make_policy(size=224, image_size=(224, 224)))
    print(counts)
    for part, paper, rel in [
        ("backbone_frozen", 11.2e6, 0.01),
        ("input_layers", 404e3, 0.01),
        ("cvae_encoder", 105e3, 0.01),
        ("transformer", 7.4e6, 0.01),
        ("trainable", 7.9e6, 0.01),
        ("total", 19.1e6, 0.01),
    ]:
        assert abs(counts[part] - paper) <= rel * paper, (part, counts[part], paper)
    assert counts["trainable"] + counts["backbone_frozen"] == counts["total"]


def test_backbone_stays_frozen_through_training_steps():
    policy = make_policy(cache_backbone_features=False)
    before = {k: v.clone() for k, v in policy.backbone.state_dict().items()}
    optim_params = policy.get_optim_params()
    backbone_ids = {id(p) for p in policy.backbone.parameters()}
    assert not any(id(p) in backbone_ids for p in optim_params)
    opt = torch.optim.AdamW(optim_params, lr=1e-3)
    policy.train()
    assert policy.training and not policy.backbone.training
    assert all(not m.training for m in policy.backbone.modules())
    for seed in range(3):
        loss, _ = policy.forward(window_batch(seed=seed))
        opt.zero_grad()
        loss.backward()
        opt.step()
    for k, v in policy.backbone.state_dict().items():
        assert torch.equal(v, before[k]), k  # weights and BatchNorm running stats (and num_batches_tracked)
    assert all(p.grad is None and not p.requires_grad for p in policy.backbone.parameters())


def test_cached_and_uncached_paths_agree():
    cached = make_policy(cache_backbone_features=True)
    uncached = make_policy(cache_backbone_features=False)
    uncached.load_state_dict(cached.state_dict())
    cached.eval()
    uncached.eval()
    for seed in (0, 0, 1):  # the repeat is served from the cache
        batch = window_batch(seed=seed)
        kc = cached._window_inputs(batch, use_cache=True)
        ku = uncached._window_inputs(batch, use_cache=False)
        for a, b in zip(kc, ku, strict=True):
            torch.testing.assert_close(a, b, atol=1e-5, rtol=0)
        torch.manual_seed(0)
        loss_c, _ = cached.forward(batch)
        torch.manual_seed(0)
        loss_u, _ = uncached.forward(batch)
        assert abs(loss_c.item() - loss_u.item()) <= 1e-5
    cache = cached._feature_cache
    # Per image set: 3 samples × 8 history frames, of which sample 0 shows its first frame 4 times (3 padded by the
    # dataset's clamp): 21 distinct frames + 3 goals; seed 1 reuses the same indices with other images (recomputed).
    assert len(cache) == 21 + 3
    assert cache.misses == 2 * (21 + 3)
    assert cache.hits == 4 * (3 * 8 + 3)  # 27 lookups per call; 4 of the 6 calls were served


def test_cache_never_serves_stale_features():
    policy = make_policy()
    policy.eval()
    batch = window_batch(seed=0)
    policy.forward(batch)
    key = policy._feature_cache.key
    # Same frame indices, different images (e.g. augmentation or an edited dataset): recomputed, not served.
    other = window_batch(seed=7)
    other["index"], other["episode_index"] = batch["index"], batch["episode_index"]
    kc = policy._window_inputs(other, use_cache=True)
    ku = policy._window_inputs(other, use_cache=False)
    torch.testing.assert_close(kc[0], ku[0], atol=1e-5, rtol=0)
    assert policy._feature_cache.mismatches > 0
    # New backbone weights: a new cache key.
    state = policy.state_dict()
    state["backbone.0.weight"] = state["backbone.0.weight"] + 0.01
    policy.load_state_dict(state)
    policy.forward(batch)
    assert policy._feature_cache.key != key


def test_on_disk_feature_cache_round_trip(tmp_path):
    policy = make_policy(backbone_feature_cache_dir=str(tmp_path / "feats"))
    policy.eval()
    batch = window_batch()
    policy.forward(batch)
    path = policy.save_feature_cache()
    assert path is not None and path.is_file() and policy._feature_cache.key in path.name
    fresh = make_policy(backbone_feature_cache_dir=str(tmp_path / "feats"))
    fresh.eval()
    fresh.forward(batch)
    assert fresh._feature_cache.misses == 0 and fresh._feature_cache.hits > 0


def test_save_and_load_round_trip_gives_identical_actions(tmp_path, monkeypatch):
    policy = make_policy()
    policy.save_pretrained(tmp_path / "ckpt")
    # A checkpoint whose config names the ImageNet weights loads offline: the weights come from the checkpoint.
    cfg_path = tmp_path / "ckpt" / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["pretrained_backbone_weights"] = "ResNet18_Weights.IMAGENET1K_V1"
    cfg_path.write_text(json.dumps(cfg))
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "empty_torch_home"))
    loaded = ActGoalCvaePolicy.from_pretrained(tmp_path / "ckpt")
    for k, v in policy.state_dict().items():
        assert torch.equal(v, loaded.state_dict()[k]), k
    policy.reset()
    loaded.reset()
    for t in range(4):
        obs = step_obs(seed=t)
        torch.testing.assert_close(policy.select_action(obs), loaded.select_action(obs), atol=0, rtol=0)


def test_missing_imagenet_weights_fail_with_a_fix(tmp_path, monkeypatch):
    import torchvision

    def no_network(*args, **kwargs):
        raise OSError("network unreachable")

    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    monkeypatch.setattr(torchvision.models._api.WeightsEnum, "get_state_dict", no_network)
    cfg = ActGoalCvaeConfig(device="cpu", pretrained_backbone_weights="ResNet18_Weights.IMAGENET1K_V1")
    with pytest.raises(BackboneWeightsUnavailableError) as e:
        make_backbone(cfg)
    msg = str(e.value)
    assert "resnet18-f37072fd.pth" in msg and "pretrained_backbone_weights=null" in msg


def test_backbone_weights_from_a_local_file(tmp_path):
    import torchvision

    torch.manual_seed(3)
    resnet = torchvision.models.resnet18(weights=None)
    path = tmp_path / "resnet18.pth"
    torch.save(resnet.state_dict(), path)
    backbone = make_backbone(ActGoalCvaeConfig(device="cpu", pretrained_backbone_weights=str(path)))
    assert torch.equal(backbone[0].weight, resnet.conv1.weight)
    assert torch.equal(backbone[7][1].conv2.weight, resnet.layer4[1].conv2.weight)


def _chunk(policy, batch):
    policy.eval()
    return policy.predict_action_chunk(batch)


def test_ablation_switches_change_what_the_model_sees():
    batch = window_batch()
    moved_state = dict(batch, **{"observation.state": batch["observation.state"] + 1.0})
    other_goal = dict(batch)
    other_goal[CAM] = batch[CAM].clone()
    other_goal[CAM][:, -1] = torch.randn_like(batch[CAM][:, -1])

    full = make_policy()
    assert not torch.allclose(_chunk(full, batch), _chunk(full, moved_state))
    assert not torch.allclose(_chunk(full, batch), _chunk(full, other_goal))

    no_joints = make_policy(use_joint_inputs=False)
    assert not hasattr(no_joints.model, "joint_proj")
    torch.testing.assert_close(_chunk(no_joints, batch), _chunk(no_joints, moved_state))
    assert not torch.allclose(_chunk(no_joints, batch), _chunk(no_joints, other_goal))

    rgb_only = make_policy(use_joint_inputs=False, use_goal_image=False)
    assert rgb_only.model.encoder_pos_embed.num_embeddings == 1 + 8
    no_goal_batch = {k: (v[:, :8] if k in (CAM, "observation.state") else v) for k, v in batch.items()}
    moved_no_goal = dict(no_goal_batch, **{"observation.state": no_goal_batch["observation.state"] + 1.0})
    torch.testing.assert_close(_chunk(rgb_only, no_goal_batch), _chunk(rgb_only, moved_no_goal))

    # Incremental actions: the output is q_now + a prediction that (without joint inputs) ignores q_now, so moving
    # the measured joints by c radians moves the whole predicted chunk by exactly c radians.
    inc = make_policy(incremental_actions=True, use_joint_inputs=False)
    c = 0.25
    state_std = inc.state_scale + 1e-8
    shift = torch.zeros(18)
    shift[:6] = c / state_std  # move the joint positions only (the first 6 entries of the state)
    shifted = dict(batch, **{"observation.state": batch["observation.state"] + shift})
    raw = inc._action_to_raw(_chunk(inc, batch))
    raw_shifted = inc._action_to_raw(_chunk(inc, shifted))
    torch.testing.assert_close(raw_shifted - raw, torch.full_like(raw, c), atol=1e-5, rtol=0)


def test_filter_command_ema_then_clamp_with_known_numbers():
    policy = make_policy()  # α = 0.3, δmax = 0.2
    policy.reset()
    zero = torch.zeros(1, 6)
    # Step 1: previous command = measured (0): EMA 0.3·1.0 = 0.3, clamped to 0 + 0.2.
    out = policy.filter_command(torch.full((1, 6), 1.0), zero)
    torch.testing.assert_close(out, torch.full((1, 6), 0.2))
    # Step 2: EMA 0.3·1.0 + 0.7·0.2 = 0.44, measured 0.1 → clamp to 0.3.
    out = policy.filter_command(torch.full((1, 6), 1.0), torch.full((1, 6), 0.1))
    torch.testing.assert_close(out, torch.full((1, 6), 0.3))
    # Step 3, within the bound: EMA 0.3·0.2 + 0.7·0.3 = 0.27, measured 0.25 → unclamped.
    out = policy.filter_command(torch.full((1, 6), 0.2), torch.full((1, 6), 0.25))
    torch.testing.assert_close(out, torch.full((1, 6), 0.27))
    # Downward clamp.
    out = policy.filter_command(torch.full((1, 6), -5.0), torch.full((1, 6), 0.25))
    torch.testing.assert_close(out, torch.full((1, 6), 0.05))
    policy.reset()
    assert policy._last_command is None


def test_select_action_filters_in_radians(monkeypatch):
    """select_action un-normalises with the dataset stats, filters, and returns what the unnormaliser maps to cmd."""
    policy = make_policy(lookahead=2)
    raw_chunk = torch.linspace(0, 1.4, 15)[:, None].expand(15, 6).unsqueeze(0)  # q̂_{t+k} = 0.1 rad at k = 2
    monkeypatch.setattr(policy, "predict_action_chunk", lambda batch: policy._action_from_raw(raw_chunk))
    measured_raw = torch.full((1, 6), 0.5)
    state_norm = (measured_raw - policy.state_offset) / (policy.state_scale + 1e-8)  # what the preprocessor sends
    policy.reset()
    cmd = policy.select_action({"observation.state": state_norm})
    cmd_raw = cmd * policy.action_scale + policy.action_offset  # what the postprocessor does
    # EMA: 0.3·0.1 + 0.7·0.5 = 0.38 (within 0.2 of 0.5).
    torch.testing.assert_close(cmd_raw, torch.full((1, 6), 0.38), atol=1e-5, rtol=0)


class BackboneCounter:
    def __init__(self, policy):
        self.images = 0
        policy.backbone.register_forward_hook(self)

    def __call__(self, module, args, output):
        self.images += args[0].shape[0]


def test_select_action_history_runs_each_frame_through_the_backbone_once():
    policy = make_policy()
    counter = BackboneCounter(policy)
    policy.reset()
    frames = [step_obs(seed=t) for t in range(11)]
    for t, obs in enumerate(frames):
        policy.select_action(obs)
        assert counter.images == t + 2  # one per frame, plus the goal once per episode
    # The history path gives the same chunk as recomputing the last 8 frames (the naive path).
    chunk_hist = policy.predict_action_chunk(frames[-1])  # pushes frames[-1] once more
    window = torch.stack([f[CAM][0] for f in frames[-7:] + frames[-1:]]).unsqueeze(0)
    states = torch.stack([f["observation.state"][0] for f in frames[-7:] + frames[-1:]]).unsqueeze(0)
    naive = {CAM: window, "observation.state": states, GOAL_IMAGE_KEY: frames[0][GOAL_IMAGE_KEY]}
    torch.testing.assert_close(chunk_hist, policy.predict_action_chunk(naive), atol=1e-5, rtol=0)

    # After reset: the history is padded by repeating the first frame (as the dataset's clamp does) and the goal
    # is taken afresh.
    policy.reset()
    new_goal = step_obs(seed=50, goal_seed=200)
    chunk0 = policy.predict_action_chunk(new_goal)
    window0 = new_goal[CAM].unsqueeze(1).expand(1, 8, 3, SIZE, SIZE)
    states0 = new_goal["observation.state"].unsqueeze(1).expand(1, 8, 18)
    naive0 = {CAM: window0, "observation.state": states0, GOAL_IMAGE_KEY: new_goal[GOAL_IMAGE_KEY]}
    torch.testing.assert_close(chunk0, policy.predict_action_chunk(naive0), atol=1e-5, rtol=0)


def test_replanning_every_third_frame_repeats_the_command_clamped_near_the_joints(monkeypatch):
    policy = make_policy(replan_every=3, ema_alpha=None)  # δmax = 0.2
    plans = []

    def chunk_of_the_plan(batch):
        plans.append(len(plans))
        return policy._action_from_raw(torch.full((1, 15, 6), 1.0 + len(plans)))  # targets 2, 3, ... rad

    monkeypatch.setattr(policy, "predict_action_chunk", chunk_of_the_plan)

    def command_at(measured):  # one select_action call at these measured joints (rad) → the command in rad
        state = (torch.full((1, 6), measured) - policy.state_offset) / (policy.state_scale + 1e-8)
        cmd = policy.select_action({"observation.state": state})
        return float((cmd * policy.action_scale + policy.action_offset).mean())

    policy.reset()
    commands = [command_at(m) for m in (1.7, 1.8, 1.95, 2.5, 2.6)]
    # Plans on calls 1 and 4 only; call 1 commands target 2.0 (within 0.2 of 1.7 → 1.9); calls 2 and 3 repeat it,
    # clamped near the joints measured then (1.9 stays; 1.95 - 0.2 = 1.75 < 1.9 stays); call 4 plans target 3.0,
    # clamped to 2.5 + 0.2; call 5 repeats 2.7 (within 0.2 of 2.6).
    assert plans == [0, 1]
    assert commands == pytest.approx([1.9, 1.9, 1.9, 2.7, 2.7], abs=1e-5)
    policy.reset()
    command_at(0.0)
    assert plans == [0, 1, 2] and policy.planned_last_step  # a reset starts a new cycle with a plan
    # The repeated command is re-clamped when the joints move away from it (a disturbance: the safety bound holds).
    assert command_at(-0.5) == pytest.approx(-0.3, abs=1e-5) and not policy.planned_last_step


def test_replanning_every_third_frame_puts_only_the_planned_frames_in_the_history():
    policy = make_policy(replan_every=3)
    counter = BackboneCounter(policy)
    policy.reset()
    frames = [step_obs(seed=t) for t in range(7)]
    for obs in frames:
        policy.select_action(obs)
    assert counter.images == 3 + 1  # frames 0, 3 and 6, and the goal
    history = torch.stack([h[0] for h in policy._history], dim=1)
    planned = torch.cat([policy.encode_images(frames[t][CAM]) for t in (0, 0, 0, 0, 0, 0, 3, 6)])  # one at a time
    torch.testing.assert_close(history[0], planned, atol=1e-6, rtol=0)


def test_goal_image_is_required_at_inference():
    policy = make_policy()
    obs = step_obs()
    del obs[GOAL_IMAGE_KEY]
    with pytest.raises(KeyError, match="goal"):
        policy.select_action(obs)


def test_images_are_resized_to_the_configured_size():
    policy = make_policy(image_size=(96, 96))
    img = torch.randn(2, 3, 64, 80)
    resized = torch.nn.functional.interpolate(img, size=(96, 96), mode="bilinear", align_corners=False)
    torch.testing.assert_close(policy.encode_images(img), policy.encode_images(resized))
    assert policy.encode_images(img).shape == (2, 1024)


def test_the_policy_normalises_the_frames_it_encodes_with_imagenet_statistics():
    from lerobot_iris.policies.act_goal_cvae.modeling_act_goal_cvae import spatial_softmax

    policy = make_policy()
    img = torch.rand(2, 3, SIZE, SIZE)
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    with torch.no_grad():
        expected = spatial_softmax(policy.backbone((img - mean) / std))
    torch.testing.assert_close(policy.encode_images(img), expected)
    assert "image_mean" not in policy.state_dict()  # constants, not weights


def test_only_the_joint_positions_of_the_state_are_seen():
    """observation.state carries positions, velocities and torques (18 values); the policy reads the 6 positions."""
    policy = make_policy()
    batch = window_batch()
    noisy = dict(batch, **{"observation.state": batch["observation.state"].clone()})
    noisy["observation.state"][..., 6:] += 5.0
    torch.testing.assert_close(_chunk(policy, batch), _chunk(policy, noisy))
    moved = dict(batch, **{"observation.state": batch["observation.state"].clone()})
    moved["observation.state"][..., :6] += 1.0
    assert not torch.allclose(_chunk(policy, batch), _chunk(policy, moved))
