"""Test-wide settings: offline, headless, and LeRobot's home in a temporary folder so no test touches ~/.cache.

Set at import, before any test imports LeRobot: LeRobot reads ``HF_LEROBOT_HOME`` once, into module constants.
"""

import atexit
import gc
import os
import shutil
import tempfile

import pytest

os.environ["HF_HUB_OFFLINE"] = "1"
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
_lerobot_home = tempfile.mkdtemp(prefix="iris-tests-lerobot-home-")
os.environ["HF_LEROBOT_HOME"] = _lerobot_home
atexit.register(shutil.rmtree, _lerobot_home, ignore_errors=True)  # one per test run, gone with it

# Only now: importing lerobot_iris registers its configs with LeRobot, which reads the settings above.
from lerobot_iris.motors.realtime import keep_import_time_heap_out_of_gc  # noqa: E402

# Test folders whose tests run the motor emulator (and a control thread) inside this process.
_IN_PROCESS_REAL_TIME = {"motors", "robots"}


@pytest.fixture(autouse=True)
def _heap_out_of_gc(request):
    """What ``iris-emulator`` and the control loop's process do at start-up (``lerobot_iris.motors.realtime``), for
    the emulators that tests run in this process: a full garbage collection of this process's heap (the whole suite's
    imports, ~410,000 objects) stops every thread for ~280 ms, so no emulated motor answers and the driver makes the arm
    safe. The heap is frozen for the test and given back to the collector after it."""
    if request.node.path.parent.name not in _IN_PROCESS_REAL_TIME:
        yield
        return
    keep_import_time_heap_out_of_gc()
    try:
        yield
    finally:
        gc.unfreeze()
