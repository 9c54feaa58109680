"""The IRIS simulator: gymnasium envs for the paper's push-in shot tasks, their LeRobot ``EnvConfig``, the scripted
expert. Importing this package is free: MuJoCo is imported by ``iris_env`` only, when an env is built.
"""

from lerobot_iris.envs.tasks import PUSH_IN, PUSH_IN_OBSTACLE, TASKS

__all__ = ["PUSH_IN", "PUSH_IN_OBSTACLE", "TASKS"]
