"""Test-wide settings: offline, headless, and LeRobot's home in a temporary folder so no test touches ~/.cache.

Set at import, before any test imports LeRobot: LeRobot reads ``HF_LEROBOT_HOME`` once, into module constants.
"""

import atexit
import os
import shutil
import tempfile

os.environ["HF_HUB_OFFLINE"] = "1"
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
_lerobot_home = tempfile.mkdtemp(prefix="iris-tests-lerobot-home-")
os.environ["HF_LEROBOT_HOME"] = _lerobot_home
atexit.register(shutil.rmtree, _lerobot_home, ignore_errors=True)  # one per test run, gone with it
