"""The distribution is what LeRobot's plugin discovery looks for, and importing it stays cheap."""

import importlib.metadata
import json
import subprocess
import sys

# What importing the plugin must not pull in. LeRobot's own config modules, which every plugin needs to register with,
# already import torch and pyserial themselves; the test measures what *our* package adds on top of them.
HEAVY_PREFIXES = ("mujoco", "serial", "torchvision", "cv2", "pyrealsense2", "gymnasium.envs", "matplotlib")
HEAVY_OWN_MODULES = ("lerobot_iris.motors.bus", "lerobot_iris.envs.iris_env", "lerobot_iris.robots.iris.control_thread")
LEROBOT_REGISTRIES = (
    "lerobot.robots.config",
    "lerobot.robots.robot",
    "lerobot.teleoperators.config",
    "lerobot.teleoperators.teleoperator",
    "lerobot.cameras.configs",
    "lerobot.cameras.utils",
    "lerobot.envs.configs",
    "lerobot.configs.policies",
)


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
        "import sys, json, time\n"
        f"for name in {LEROBOT_REGISTRIES!r}: __import__(name)\n"
        "before = set(sys.modules)\n"
        "start = time.perf_counter()\n"
        "import lerobot_robot_iris, lerobot_iris, lerobot_iris.description, lerobot_iris.kinematics\n"
        "elapsed = time.perf_counter() - start\n"
        "added = sorted(set(sys.modules) - before)\n"
        "print(json.dumps({'added': added, 'seconds': elapsed}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    report = json.loads(out.strip().splitlines()[-1])
    heavy = [m for m in report["added"] if m.split(".")[0] in HEAVY_PREFIXES or m.startswith(HEAVY_PREFIXES)]
    heavy += [m for m in report["added"] if m in HEAVY_OWN_MODULES]
    assert heavy == [], f"importing lerobot_iris pulled in {heavy}"
    assert "lerobot_iris.robots.iris.config_iris" in report["added"]  # and it did register things
