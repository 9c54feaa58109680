"""lerobot-iris: the IRIS cinema robot arm as a LeRobot plugin.

LeRobot's CLIs import this package (through the ``lerobot_robot_iris`` shim) on every start, ``lerobot-train``
included, so importing it must stay cheap: it registers configuration classes only. MuJoCo, pyserial, cameras and
torch models are imported where they are used (a robot's ``connect()``, an env's constructor, a policy's model).
"""

import sys as _sys

__version__ = "0.1.0"

# Registration with LeRobot's config registries: --robot.type=iris, --teleop.type=iris_kinesthetic,
# --robot.cameras='{wrist: {type: iris_pattern}}', --env.type=iris (and its gym ids), --policy.type=act_goal_cvae
# and --policy.type=vanilla_bc.
from lerobot_iris.cameras import config_pattern_camera as _camera_config  # noqa: E402, F401
from lerobot_iris.envs import configs as _env_config  # noqa: E402, F401
from lerobot_iris.policies.act_goal_cvae import configuration_act_goal_cvae as _policy_config  # noqa: E402, F401
from lerobot_iris.policies.vanilla_bc import configuration_vanilla_bc as _bc_config  # noqa: E402, F401
from lerobot_iris.robots.iris import config_iris as _robot_config  # noqa: E402, F401
from lerobot_iris.teleoperators.iris_kinesthetic import config_iris_kinesthetic as _teleop_config  # noqa: E402, F401

# LeRobot 0.6.1 decodes every image of a row to read one numeric column (lerobot_iris/compat/dataset_columns.py). Fixed
# here when the importer has loaded LeRobot's dataset reader already (lerobot-train has), so importing this package
# never pulls in the datasets stack by itself; policies of this package apply it when they are built, too.
if "lerobot.datasets.dataset_reader" in _sys.modules:
    from lerobot_iris.compat import dataset_columns as _dataset_columns  # noqa: E402

    _dataset_columns.apply()
