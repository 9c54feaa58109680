"""Reading a saved LeRobot policy checkpoint without knowing its type in advance."""

from __future__ import annotations

import json
from pathlib import Path


def read_policy_type(checkpoint: str | Path) -> str:
    """The ``type`` in a checkpoint's ``config.json`` (e.g. ``act_goal_cvae``), with a clear error if absent."""
    path = Path(checkpoint) / "config.json"
    if not path.is_file():
        raise FileNotFoundError(
            f"{checkpoint} is not a policy checkpoint: no config.json (pass a pretrained_model folder)"
        )
    config = json.loads(path.read_text())
    if "type" not in config:
        raise ValueError(f"{path} has no policy 'type'")
    return config["type"]


def load_policy_and_processors(checkpoint: str | Path, device: str = "cpu"):
    """(policy in eval mode, preprocessor, postprocessor) of a saved checkpoint, whatever its policy type."""
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    checkpoint = Path(checkpoint)
    policy = get_policy_class(read_policy_type(checkpoint)).from_pretrained(checkpoint)
    policy.config.device = device
    policy.to(device).eval()
    preprocessor, postprocessor = make_pre_post_processors(
        policy.config,
        pretrained_path=str(checkpoint),
        preprocessor_overrides={"device_processor": {"device": device}},
    )
    return policy, preprocessor, postprocessor
