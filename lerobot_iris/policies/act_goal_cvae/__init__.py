"""The IRIS goal-conditioned ACT-CVAE policy (``--policy.type=act_goal_cvae``).

Only the configuration is imported here (it registers the policy type and is cheap); the torch model lives in
``modeling_act_goal_cvae`` and the processors in ``processor_act_goal_cvae``, which LeRobot's factory imports on demand.
"""

from .configuration_act_goal_cvae import ActGoalCvaeConfig

__all__ = ["ActGoalCvaeConfig"]
