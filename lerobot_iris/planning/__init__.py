"""Classical planning for the RRT* baseline: capsule collision checking, joint-space RRT*, time parameterisation."""

from lerobot_iris.planning.collision import SAFETY_RADIUS, ArmCollisionChecker, Box
from lerobot_iris.planning.rrt_star import PlanResult, RRTStarParams, densify, plan_rrt_star
from lerobot_iris.planning.timing import min_jerk, time_parameterize

__all__ = [
    "SAFETY_RADIUS",
    "ArmCollisionChecker",
    "Box",
    "PlanResult",
    "RRTStarParams",
    "densify",
    "min_jerk",
    "plan_rrt_star",
    "time_parameterize",
]
