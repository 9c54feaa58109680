"""`iris-benchmark` end to end on one seeded trial: expert replay and a policy checkpoint, and the reports it writes."""

import csv
import json

import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature

from lerobot_iris.envs.configs import STATE_DIM
from lerobot_iris.evaluation.methods import PolicyMethod
from lerobot_iris.features import OBS_GOAL_IMAGE, OBS_WRIST_IMAGE
from lerobot_iris.policies.act_goal_cvae.configuration_act_goal_cvae import ActGoalCvaeConfig
from lerobot_iris.policies.act_goal_cvae.modeling_act_goal_cvae import ActGoalCvaePolicy
from lerobot_iris.policies.act_goal_cvae.processor_act_goal_cvae import make_act_goal_cvae_pre_post_processors
from lerobot_iris.scripts import benchmark

SIZE = 64  # the env renders at --image-size; small keeps the trial quick


def save_untrained_checkpoint(path):
    """An act_goal_cvae checkpoint with the env's features (random weights: it runs, it does not succeed)."""
    torch.manual_seed(0)
    config = ActGoalCvaeConfig(
        device="cpu",
        pretrained_backbone_weights=None,
        image_size=None,
        push_to_hub=False,
        input_features={
            "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
            OBS_WRIST_IMAGE: PolicyFeature(FeatureType.VISUAL, (3, SIZE, SIZE)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (6,))},
    )
    stats = {
        "observation.state": {"mean": torch.zeros(STATE_DIM), "std": torch.ones(STATE_DIM)},
        "action": {"mean": torch.zeros(6), "std": torch.full((6,), 0.1)},
    }
    policy = ActGoalCvaePolicy(config, dataset_stats=stats)
    pre, post = make_act_goal_cvae_pre_post_processors(config, stats)
    for part in (policy, pre, post):
        part.save_pretrained(path)
    assert OBS_GOAL_IMAGE in config.input_features


@pytest.mark.slow
def test_benchmark_one_trial_of_expert_replay_and_a_policy(tmp_path):
    checkpoint = tmp_path / "policy"
    save_untrained_checkpoint(checkpoint)
    out = tmp_path / "bench"
    benchmark.main(
        [
            "--methods", "expert_replay", "act_goal_cvae",
            "--policy", str(checkpoint),
            "--tasks", "push_in",
            "--trials", "1",
            "--max-steps", "300",  # the expert's move and settling take 223 steps in this scene
            "--image-size", str(SIZE),
            "--lookahead", "15",
            "--replan-every", "3",
            "--out-dir", str(out),
        ]
    )  # fmt: skip

    summary = {row["method"]: row for row in json.loads((out / "results.json").read_text())["summary"]}
    assert set(summary) == {"expert_replay", "act_goal_cvae"}
    expert, policy = summary["expert_replay"], summary["act_goal_cvae"]
    # The demonstration replayed in the randomised trial still lands within the success tolerance (3 cm, 5°).
    assert expert["success_rate"] == 1.0 and expert["position_error"] < 0.03 and expert["collision_rate"] == 0.0
    assert expert["latency_ms"] is None or expert["latency_ms"] != expert["latency_ms"]  # open loop: no latency
    # The untrained policy ran closed loop, was timed on its planning steps, and did not reach the goal.
    assert policy["success_rate"] == 0.0 and policy["latency_ms"] > 0
    assert policy["position_error"] > 0.03

    with open(out / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["method"] for r in rows] == ["expert_replay", "act_goal_cvae"]
    assert all(r["seed"] == str(benchmark.EVAL_SEED_BASE) for r in rows)
    assert rows[0]["ended_by"] == "success" and int(rows[1]["steps"]) <= 301  # the reset frame + 300 steps
    table = (out / "results.md").read_text()
    assert "1 seeded trials per task and method" in table and table.count("| push_in |") == 2
    assert "policies' lookahead k = 15 and re-planning every 3 steps" in table
    for name in ("camera_paths_push_in.png", "framing_error_push_in.png", "methods.png"):
        assert (out / name).stat().st_size > 0
    videos = sorted(p.name for p in (out / "videos").glob("*.mp4"))
    assert videos == [f"push_in_act_goal_cvae_seed{benchmark.EVAL_SEED_BASE}.mp4",
                      f"push_in_expert_replay_seed{benchmark.EVAL_SEED_BASE}.mp4"]  # fmt: skip


def test_the_lookahead_option_replaces_the_checkpoints_and_is_range_checked(tmp_path):
    checkpoint = tmp_path / "policy"
    save_untrained_checkpoint(checkpoint)
    assert PolicyMethod("act_goal_cvae", checkpoint).policy.config.lookahead == 1  # the checkpoint's (paper's) k
    assert PolicyMethod("act_goal_cvae", checkpoint, lookahead=15).policy.config.lookahead == 15
    for k in (0, 16):
        with pytest.raises(ValueError, match=r"`lookahead` k must be in \[1, chunk_size=15\]"):
            PolicyMethod("act_goal_cvae", checkpoint, lookahead=k)


def test_the_replan_option_replaces_the_checkpoints_and_only_planning_steps_are_timed(tmp_path):
    from lerobot_iris.envs.iris_env import IrisEnv

    checkpoint = tmp_path / "policy"
    save_untrained_checkpoint(checkpoint)
    assert PolicyMethod("act_goal_cvae", checkpoint).policy.config.replan_every == 1  # the checkpoint's own
    with pytest.raises(ValueError, match="`replan_every` must be at least 1"):
        PolicyMethod("act_goal_cvae", checkpoint, replan_every=0)
    method = PolicyMethod("act_goal_cvae", checkpoint, replan_every=3)
    env = IrisEnv(task="push_in", observation_width=SIZE, observation_height=SIZE)
    try:
        observation, _ = env.reset(seed=0)
        method.start(env, seed=0)
        commands = []
        for _ in range(7):
            commands.append(method.act(observation))
        # Steps 1, 4 and 7 ran the policy; the four steps between repeated a command and are not inference latency.
        assert len(method.latencies) == 3
        assert (commands[1] == commands[0]).all() and (commands[4] == commands[3]).all()
    finally:
        env.close()
