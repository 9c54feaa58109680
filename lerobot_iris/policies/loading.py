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
