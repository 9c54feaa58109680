"""act_goal_cvae through the stock `lerobot-train` CLI (a run, then resumed), then the checkpoint loaded with
`from_pretrained`."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from act_goal_cvae_helpers import load_dataset

from lerobot_iris.policies.act_goal_cvae.configuration_act_goal_cvae import GOAL_IMAGE_KEY

# The stock console script next to this interpreter: plugin discovery must find the policy type with no flag.
LEROBOT_TRAIN = str(Path(sys.executable).with_name("lerobot-train"))


@pytest.mark.slow
def test_lerobot_train_cli_then_from_pretrained_and_select_action(tiny_dataset_root, tmp_path):
    out_dir = tmp_path / "train"
    env = dict(os.environ, HF_HUB_OFFLINE="1", PYTHONPATH=str(Path(__file__).parents[2]), TORCH_HOME=str(tmp_path))
    cmd = [
        LEROBOT_TRAIN,
        "--policy.type=act_goal_cvae",
        "--dataset.repo_id=local/tiny",
        f"--dataset.root={tiny_dataset_root}",
        "--steps=3",
        "--batch_size=2",
        "--num_workers=0",
        "--policy.pretrained_backbone_weights=null",
        "--policy.image_size=null",
        "--policy.push_to_hub=false",
        "--policy.device=cpu",
        f"--output_dir={out_dir}",
        "--save_freq=3",
        "--log_freq=1",
        "--wandb.enable=false",
    ]
    result = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-5000:]
    ckpt = out_dir / "checkpoints" / "000003" / "pretrained_model"
    assert (ckpt / "model.safetensors").is_file() and (ckpt / "policy_preprocessor.json").is_file()
    # The policy's training preset, the fused AdamW, is what the run recorded, and a resumed run parses it back.
    train_config = json.loads((ckpt / "train_config.json").read_text())
    assert train_config["optimizer"]["type"] == "fused_adamw" and train_config["optimizer"]["fused"] is True
    resume = [LEROBOT_TRAIN, f"--config_path={ckpt / 'train_config.json'}", "--resume=true", "--steps=4"]
    result = subprocess.run(resume, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-5000:]
    assert (out_dir / "checkpoints" / "000004" / "pretrained_model" / "model.safetensors").is_file()

    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_iris.policies.act_goal_cvae.modeling_act_goal_cvae import ActGoalCvaePolicy

    policy = ActGoalCvaePolicy.from_pretrained(ckpt)
    assert policy.config.type == "act_goal_cvae" and GOAL_IMAGE_KEY in policy.config.input_features
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    ds = load_dataset(tiny_dataset_root)
    goal = ds[ds.meta.episodes[0]["dataset_to_index"] - 1]["observation.images.wrist"]
    policy.reset()
    for i in range(3):
        frame = ds[i]
        obs = pre(
            {
                "observation.state": frame["observation.state"],
                "observation.images.wrist": frame["observation.images.wrist"],
                GOAL_IMAGE_KEY: goal,
            }
        )
        action = post(policy.select_action(obs))
        assert action.shape == (1, 6) and torch.isfinite(action).all()
        # The safety clamp holds in radians: within δmax of the measured joints.
        measured = frame["observation.state"][:6]  # the joint positions of the 18-value state
        assert (action[0] - measured).abs().max() <= policy.config.max_joint_step + 1e-5
