"""The distribution is what LeRobot's plugin discovery looks for, and importing it stays cheap."""

import importlib.metadata
import json
import subprocess
import sys

HEAVY_MODULES = ("mujoco", "serial", "torch", "torchvision", "cv2", "pyrealsense2", "lerobot_iris.motors.bus")


def test_distribution_is_visible_under_the_name_lerobot_discovers():
    dist = importlib.metadata.distribution("lerobot_robot_iris")
    # LeRobot imports a plugin distribution by its metadata name, which must use underscores.
    assert dist.metadata["Name"] == "lerobot_robot_iris"
    assert dist.metadata["Name"].startswith("lerobot_robot_")
    assert dist.requires is not None and any(r.startswith("lerobot") and "0.6.1" in r for r in dist.requires)


def test_lerobot_discovery_imports_the_plugin():
    code = (
        "import sys\n"
        "from lerobot.utils.import_utils import register_third_party_plugins\n"
        "register_third_party_plugins()\n"
        "print('lerobot_robot_iris' in sys.modules, 'lerobot_iris' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[-2:] == ["True", "True"]


def test_importing_the_package_imports_nothing_heavy():
    code = (
        "import sys, json\n"
        "import lerobot_robot_iris, lerobot_iris, lerobot_iris.description, lerobot_iris.kinematics\n"
        f"print(json.dumps([m for m in {HEAVY_MODULES!r} if m in sys.modules]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert json.loads(out.strip().splitlines()[-1]) == []
