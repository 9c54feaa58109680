"""Recording sim demonstrations as a LeRobot dataset, the goal-frame clamp, the expert, and the EnvConfig."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import lerobot_iris.envs.configs as configs
from lerobot_iris.envs.expert import plan_expert, record_expert_actions, run_expert_episode
from lerobot_iris.features import STATE_NAMES
from lerobot_iris.scripts import record_sim


def test_config_features_match_the_dataset_keys():
    from lerobot.envs.configs import EnvConfig
    from lerobot.envs.utils import env_to_policy_features

    cfg = EnvConfig.get_choice_class("iris")(task="push_in")
    feats = env_to_policy_features(cfg)
    assert feats["observation.state"].shape == (len(STATE_NAMES),)
    assert feats["observation.images.wrist"].shape == (3, 224, 224)
    assert feats["observation.images.goal"].shape == (3, 224, 224)
    assert feats["action"].shape == (6,)
    assert cfg.gym_id == "iris/push_in" and "." not in cfg.gym_id.split("/")[0]
    assert cfg.gym_kwargs["max_episode_steps"] == cfg.episode_length


def test_config_module_imports_no_mujoco():
    code = "import sys, lerobot_iris.envs.configs; print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "False"


def test_expert_succeeds_on_push_in():
    env = gym.make("iris/push_in", observation_height=64, observation_width=64)
    results = [run_expert_episode(env, seed)[2]["is_success"] for seed in range(3)]
    env.close()
    assert all(results)


@pytest.mark.slow
def test_expert_succeeds_on_the_obstacle_task_without_touching_the_box():
    env = gym.make("iris/push_in_obstacle", observation_height=32, observation_width=32)
    for seed in (0, 1):
        frames, _, info, expert = run_expert_episode(env, seed)
        assert info["is_success"] and not info["collision"], (seed, expert.style)
    env.close()


def test_plan_expert_gives_the_targets_run_expert_executes():
    env = gym.make("iris/push_in", observation_height=32, observation_width=32)
    targets, expert = plan_expert(env, 4)
    assert targets.ndim == 2 and targets.shape[1] == 6 and len(targets) > 30
    frames, *_ = run_expert_episode(env, 4)
    n = min(len(frames), len(targets))  # the episode may succeed in the last few frames of the min-jerk tail
    assert n > 0.9 * len(targets)
    np.testing.assert_allclose(np.stack([a for _, a in frames[:n]]), targets[:n])
    np.testing.assert_array_equal(record_expert_actions(env.unwrapped, 4), targets)  # a bare IrisEnv works too
    env.close()


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds") / "iris_sim"
    record_sim.main(["--task", "push_in", "--episodes", "2", "--root", str(root), "--size", "64"])
    return root


def test_recorded_dataset_loads_with_history_goal_and_chunk(dataset_root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    fps = 30
    obs_idx = list(range(-7, 1)) + [100000]
    delta = {
        "observation.state": [i / fps for i in obs_idx],
        "observation.images.wrist": [i / fps for i in obs_idx],
        "action": [i / fps for i in range(15)],
    }
    ds = LeRobotDataset("local/iris_sim_push_in", root=dataset_root, delta_timestamps=delta, tolerance_s=1e9)
    assert ds.meta.total_episodes == 2
    assert ds.features["observation.state"]["names"][6] == "joint1.vel"
    assert ds.features["action"]["names"] == [f"joint{i}.pos" for i in range(1, 7)]
    item = ds[10]
    assert item["observation.state"].shape == (9, len(STATE_NAMES))
    assert item["observation.images.wrist"].shape == (9, 3, 64, 64)
    assert item["action"].shape == (15, 6)
    # The extra index is clamped to the episode's last frame, flagged as padding.
    plain = LeRobotDataset("local/iris_sim_push_in", root=dataset_root)
    ep = plain.meta.episodes[0]
    last = plain[int(ep["dataset_to_index"]) - 1]
    np.testing.assert_allclose(item["observation.images.wrist"][-1].numpy(), last["observation.images.wrist"].numpy())
    np.testing.assert_allclose(item["observation.state"][-1].numpy(), last["observation.state"].numpy())
    assert bool(item["observation.state_is_pad"][-1])
    assert isinstance(last["task"], str) and "cup" in last["task"]


def test_resume_continues_identically(dataset_root, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "resumed"
    record_sim.main(["--task", "push_in", "--episodes", "1", "--root", str(root), "--size", "64"])
    record_sim.main(["--task", "push_in", "--episodes", "2", "--root", str(root), "--size", "64"])
    a = LeRobotDataset("local/iris_sim_push_in", root=root)
    b = LeRobotDataset("local/iris_sim_push_in", root=dataset_root)
    assert a.meta.total_episodes == 2 and len(a) == len(b)
    np.testing.assert_allclose(a[len(a) - 1]["observation.state"].numpy(), b[len(b) - 1]["observation.state"].numpy())
    assert configs.DEFAULT_EPISODE_LENGTH >= 300


def test_one_dataset_holds_both_tasks(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "both"
    record_sim.main(["--task", "all", "--episodes", "2", "--root", str(root), "--size", "32"])
    ds = LeRobotDataset("local/iris_sim", root=root)
    assert ds.meta.total_episodes == 2
    tasks_seen = {ds[int(ep["dataset_from_index"])]["task"] for ep in ds.meta.episodes}
    assert len(tasks_seen) == 2 and any("box" in t for t in tasks_seen)
    assert ds.features["observation.state"]["names"] == list(STATE_NAMES)


@pytest.mark.slow
def test_lerobot_eval_runs_end_to_end_sync_and_async(tmp_path):
    """Record a tiny dataset, train LeRobot's stock ACT for 2 steps, evaluate it with lerobot-eval (sync and async
    vector envs) and check the videos; the goal image the env adds is ignored by a policy not trained on it."""
    import os
    import shutil

    bin_dir = os.path.dirname(sys.executable)
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl", "HF_LEROBOT_HOME": str(tmp_path / "home")}
    data = tmp_path / "tiny"
    args = ["--task", "all", "--episodes", "2", "--root", str(data), "--size", "32", "--repo-id", "local/tiny"]
    record_sim.main(args)
    train = [
        os.path.join(bin_dir, "lerobot-train"), "--policy.type=act", "--policy.pretrained_backbone_weights=null",
        "--policy.push_to_hub=false", "--policy.device=cpu", "--steps=2", "--batch_size=2", "--num_workers=0",
        "--dataset.repo_id=local/tiny", f"--dataset.root={data}", f"--output_dir={tmp_path / 'train'}",
        "--save_freq=2", "--wandb.enable=false",
    ]  # fmt: skip
    subprocess.run(train, check=True, env=env, capture_output=True, timeout=600)
    ckpt = tmp_path / "train" / "checkpoints" / "last" / "pretrained_model"
    for use_async in ("false", "true"):
        out = tmp_path / f"eval_{use_async}"
        cmd = [
            os.path.join(bin_dir, "lerobot-eval"), "--env.type=iris", "--env.task=push_in",
            "--env.observation_height=32", "--env.observation_width=32", "--env.episode_length=20",
            f"--policy.path={ckpt}", "--eval.n_episodes=2", "--eval.batch_size=2", "--policy.device=cpu",
            f"--eval.use_async_envs={use_async}", f"--output_dir={out}",
        ]  # fmt: skip
        subprocess.run(cmd, check=True, env=env, capture_output=True, timeout=600)
        videos = sorted(out.glob("videos/*/*.mp4"))
        assert len(videos) == 2 and all(v.stat().st_size > 0 for v in videos)
    shutil.rmtree(tmp_path / "train", ignore_errors=True)
