"""Test-wide settings: offline, headless, and LeRobot's home in a temporary folder so no test touches ~/.cache.

Set at import, before any test imports LeRobot: LeRobot reads ``HF_LEROBOT_HOME`` once, into module constants.
"""

import os
import tempfile

os.environ["HF_HUB_OFFLINE"] = "1"
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ["HF_LEROBOT_HOME"] = tempfile.mkdtemp(prefix="iris-tests-lerobot-home-")
