"""act_goal_cvae on a real (tiny, synthetic) LeRobot dataset: goal handling, cache keys, overfitting."""

import numpy as np
import pytest
import torch
from act_goal_cvae_helpers import collate, load_dataset, make_cfg, make_policy_and_processors

from lerobot_iris.policies.act_goal_cvae.configuration_act_goal_cvae import GOAL_IMAGE_KEY

CAM = "observation.images.wrist"


def episode_bounds(ds, ep):
    row = ds.meta.episodes[ep]
    return int(row["dataset_from_index"]), int(row["dataset_to_index"])


def test_extra_delta_index_is_the_episodes_last_frame(tiny_dataset_root):
    """Pins LeRobot's clamp: the far index becomes the episode's last frame, flagged as padding."""
    cfg = make_cfg()
    ds = load_dataset(tiny_dataset_root, cfg)
    plain = load_dataset(tiny_dataset_root)
    for ep in range(ds.meta.total_episodes):
        start, end = episode_bounds(ds, ep)
        last = plain[end - 1]
        for i in (start, start + 3, end - 1):
            item = ds[i]
            assert item[CAM].shape[0] == 9 and item["observation.state"].shape == (9, 18)
            assert torch.equal(item[CAM][-1], last[CAM])
            assert torch.equal(item["observation.state"][-1], last["observation.state"])
            assert bool(item[f"{CAM}_is_pad"][-1])
            # History: index-7..index clamped to the episode start, padded flags on the clamped ones.
            for j, d in enumerate(range(-7, 1)):
                assert torch.equal(item[CAM][j], plain[max(start, i + d)][CAM])
                assert bool(item[f"{CAM}_is_pad"][j]) == (i + d < start)


def test_cache_keys_are_the_clamped_frame_indices(tiny_dataset_root):
    cfg = make_cfg()
    ds = load_dataset(tiny_dataset_root, cfg)
    policy, pre, _ = make_policy_and_processors(ds, cfg)
    idx = [0, 2, 17, 18, 25, 60, len(ds) - 1]
    batch = pre(collate(ds, idx))
    frames, episodes = policy._cache_keys(batch)
    for row, i in enumerate(idx):
        ep = int(ds[i]["episode_index"])
        start, _ = episode_bounds(ds, ep)
        assert frames[row].tolist() == [max(start, i + d) for d in range(-7, 1)]
        assert int(episodes[row]) == ep


def test_goal_features_are_the_same_at_training_and_inference(tiny_dataset_root):
    """Train: the goal is the extra delta frame. Eval: `observation.images.goal`. Same image, same features."""
    cfg = make_cfg()
    ds = load_dataset(tiny_dataset_root, cfg)
    plain = load_dataset(tiny_dataset_root)
    policy, pre, _ = make_policy_and_processors(ds, cfg)
    policy.eval()
    for ep in range(ds.meta.total_episodes):
        start, end = episode_bounds(ds, ep)
        batch = pre(collate(ds, [start + 1, end - 2]))
        _, _, goal_train = policy._window_inputs(batch, use_cache=True)
        # Inference: a single-step observation as lerobot-eval hands it over (unbatched CHW float images).
        last = plain[end - 1]
        obs = pre({"observation.state": last["observation.state"], CAM: last[CAM], GOAL_IMAGE_KEY: last[CAM]})
        torch.testing.assert_close(obs[GOAL_IMAGE_KEY][0], batch[CAM][0, -1], atol=1e-6, rtol=0)
        policy.reset()
        policy.predict_action_chunk(obs)
        goal_infer = policy._goal_keypoints
        torch.testing.assert_close(goal_train[0], goal_infer[0], atol=1e-5, rtol=0)
        torch.testing.assert_close(goal_train[1], goal_infer[0], atol=1e-5, rtol=0)
    # A batch that carries `observation.images.goal` (e.g. an eval dataset) uses it instead of the last frame.
    batch = pre(collate(ds, [3]))
    batch[GOAL_IMAGE_KEY] = torch.zeros_like(batch[CAM][:, -1])
    _, _, goal = policy._window_inputs(batch, use_cache=False)
    torch.testing.assert_close(goal, policy.encode_images(torch.zeros_like(batch[CAM][:, -1])))


@pytest.mark.slow
def test_goal_frame_cli_writes_the_frame_training_uses_as_the_goal(tiny_dataset_root, tmp_path, capsys):
    """iris-goal-frame (the goal picture for --robot.goal_image) is the frame training conditions the episode on."""
    import cv2

    from lerobot_iris.scripts import goal_frame

    cfg = make_cfg()
    ds = load_dataset(tiny_dataset_root, cfg)
    out = tmp_path / "goal.png"
    goal_frame.main(["--dataset-root", str(tiny_dataset_root), "--repo-id", "local/tiny", "--episode", "1",
                     "--out", str(out)])  # fmt: skip
    start, _ = episode_bounds(ds, 1)
    training_goal = ds[start][CAM][-1]  # the GOAL_DELTA_INDEX frame of a training window of episode 1
    written = torch.from_numpy(cv2.cvtColor(cv2.imread(str(out)), cv2.COLOR_BGR2RGB)).permute(2, 0, 1) / 255.0
    torch.testing.assert_close(written, training_goal, atol=0.5 / 255, rtol=0)  # 8-bit PNG of 8-bit frames
    for bad, says in ((["--episode", "99"], "the dataset has episodes 0..3"), (["--camera", "x"], "cameras are")):
        with pytest.raises(SystemExit):
            goal_frame.main(["--dataset-root", str(tiny_dataset_root), "--repo-id", "local/tiny", "--episode", "0",
                             "--out", str(tmp_path / "x.png"), *bad])  # fmt: skip
        assert says in capsys.readouterr().err


def test_policy_overfits_the_tiny_dataset(tiny_dataset_root):
    """200 AdamW steps at lr 3e-4 on 104 frames: the training loss falls at least 10×, through the feature cache.

    The loss is compared as means over the first 5 and the last 25 steps: single steps are noisy (the CVAE samples
    its latent), and at lr 1e-3 the runs were unstable (the loss jumped back up by 10x between steps).
    """
    torch.manual_seed(0)
    cfg = make_cfg(optimizer_lr=3e-4, dropout=0.0)
    ds = load_dataset(tiny_dataset_root, cfg)
    policy, pre, _ = make_policy_and_processors(ds, cfg)
    samples = [ds[i] for i in range(len(ds))]  # decode once; batches are drawn from memory
    mse_before = chunk_mse(policy, pre, samples)
    optimizer = cfg.get_optimizer_preset().build(policy.get_optim_params())
    rng = np.random.default_rng(0)
    losses = []
    policy.train()
    for _ in range(200):
        idx = rng.choice(len(samples), 16, replace=False)
        batch = pre({k: torch.stack([samples[i][k] for i in idx]) for k in samples[0] if k != "task"})
        loss, out = policy.forward(batch)
        assert set(out) >= {"mse_loss", "kld_loss", "smooth_loss"}
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    first, last = np.mean(losses[:5]), np.mean(losses[-25:])
    print(f"loss {first:.4f} -> {last:.4f}")
    assert last < first / 10
    cache = policy._feature_cache
    assert len(cache) == len(ds) + ds.meta.total_episodes  # every frame and every goal encoded once
    assert cache.mismatches == 0

    # Inference (z = 0) improves too, but less: after 200 steps the decoder still leans on the posterior latent.
    mse_after = chunk_mse(policy, pre, samples)
    assert mse_after < mse_before / 2.5, (mse_before, mse_after)


def chunk_mse(policy, pre, samples) -> float:
    """Mean squared chunk error at inference (z = 0) over all samples; keypoints through the training cache."""
    policy.eval()
    batch = pre({k: torch.stack([s[k] for s in samples]) for k in samples[0] if k != "task"})
    with torch.no_grad():
        keypoints, joints, goal = policy._window_inputs(batch, use_cache=True)
        z = torch.zeros(keypoints.shape[0], policy.config.latent_dim)
        pred = policy._decode(keypoints, joints, goal, z)
    policy.train()
    return torch.mean((pred - batch["action"]) ** 2).item()
