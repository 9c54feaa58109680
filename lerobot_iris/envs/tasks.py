"""The two shot tasks of the paper as sampling regions and success tolerances. Pure NumPy, no MuJoCo.

The paper's tasks (iris_paper.tex, "Experiments"; iris_facts.md §2): (i) *push-in*, a dolly-in toward a coffee cup
guided by a goal image; (ii) *push-in with obstacle avoidance*, the same with a 10 x 25 x 25 cm box in the path.
"Each trial begins from a different initial pose." The numbers below are ours, chosen for the tabletop set of
``description/scene.xml`` (table top at z = 0.30 m, x 0.30..0.95, y -0.45..0.45) and the arm's reach; they are stated
once here and used by the env, the expert and the tests.

Camera poses are described around the cup: a camera at ``distance`` from the cup centre, ``azimuth`` measured about
world z from the direction that points from the cup back toward the robot base (0 = straight between them),
``elevation`` above the horizontal, looking at the cup (image up as close to world +z as the view allows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PUSH_IN = "push_in"
PUSH_IN_OBSTACLE = "push_in_obstacle"
TASKS = (PUSH_IN, PUSH_IN_OBSTACLE)

TASK_DESCRIPTIONS = {
    PUSH_IN: "Push in toward the coffee cup until the shot matches the goal image.",
    PUSH_IN_OBSTACLE: "Push in toward the coffee cup, avoiding the box, until the shot matches the goal image.",
}

# ---- success (evaluated on the true state, never on the noisy sensors) -------------------------------------------
SUCCESS_POSITION_TOLERANCE_M = 0.03  # camera within 3 cm of the goal camera position
SUCCESS_DIRECTION_TOLERANCE_DEG = 5.0  # viewing direction within 5 degrees of the goal's
SETTLED_JOINT_SPEED = 0.05  # rad/s, every joint: "the arm has stopped", needed for success and termination
CENTRAL_REGION = (0.25, 0.75)  # the middle half of each image axis (the paper's subject-retention region)

# ---- the set ---------------------------------------------------------------------------------------------------
TABLE_TOP_Z = 0.30
TABLE_X = (0.30, 0.95)
TABLE_Y = (-0.45, 0.45)
CUP_CENTER_HEIGHT = 0.0475  # cup_center site above the cup origin (scene.xml)
OBSTACLE_SIZE = (0.10, 0.25, 0.25)  # m, the paper's box (iris_facts.md §2)
# Laid on one of its 25 x 25 cm faces (scene_obstacle.xml turns the geom): half extents in the box body's frame,
# x and y on the table, z up. See the PUSH_IN_OBSTACLE spec for why it lies rather than stands.
OBSTACLE_HALF_SIZE = (0.125, 0.125, 0.05)


@dataclass(frozen=True)
class Range:
    low: float
    high: float

    def sample(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class ViewRegion:
    """Where a camera may be, around the cup (see the module docstring); angles in degrees."""

    distance: Range
    azimuth_deg: Range
    elevation_deg: Range
    aim_jitter: float  # m, the look-at point is the cup centre plus a uniform offset in this cube (framing variety)
    # The azimuth range is mirrored to a side drawn per view (left or right of the cup), or one the caller gives.
    mirror: bool = False


@dataclass(frozen=True)
class TaskSpec:
    name: str
    cup_x: Range
    cup_y: Range
    cup_yaw_deg: Range
    goal: ViewRegion
    start: ViewRegion
    obstacle: bool
    # Obstacle placement (obstacle task only): the box centre on the ground projection of the straight start-to-goal
    # camera segment at ``obstacle_fraction`` of the way, ``obstacle_lateral`` m to its side, turned by a uniform yaw.
    obstacle_fraction: Range = Range(0.35, 0.65)
    obstacle_lateral: Range = Range(0.09, 0.15)  # either side (drawn): the path cuts across one end of the box
    obstacle_yaw_deg: Range = Range(-45.0, 45.0)
    clearance: float = 0.02  # m, start/goal configurations keep this far from the set (table, cup, obstacle, floor)
    obstacle_cup_clearance: float = 0.06  # m, the box never touches or crowds the cup
    obstacle_arm_clearance: float = 0.06  # m, every arm collision geom at the start and goal configurations
    obstacle_path_inflate: float = 0.01  # m, the straight camera segment must cross the box this much fattened
    obstacle_path_clearance: float = 0.03  # m, every configuration of the expert's path keeps this far from the box

    @property
    def description(self) -> str:
        return TASK_DESCRIPTIONS[self.name]


_GOAL = ViewRegion(
    distance=Range(0.18, 0.26),
    # Small azimuths: IRIS has no wrist yaw, so a view whose line misses the base axis needs a roll-pitch-roll of the
    # wrist; keeping the view roughly radial keeps start and goal configurations close.
    azimuth_deg=Range(-15.0, 15.0),
    elevation_deg=Range(15.0, 35.0),
    aim_jitter=0.015,
)

TASK_SPECS = {
    PUSH_IN: TaskSpec(
        name=PUSH_IN,
        cup_x=Range(0.55, 0.70),
        cup_y=Range(-0.15, 0.15),
        cup_yaw_deg=Range(-180.0, 180.0),
        goal=_GOAL,
        start=ViewRegion(
            distance=Range(0.42, 0.55),
            azimuth_deg=Range(-20.0, 20.0),
            elevation_deg=Range(20.0, 45.0),
            aim_jitter=0.05,
        ),
        obstacle=False,
    ),
    PUSH_IN_OBSTACLE: TaskSpec(
        name=PUSH_IN_OBSTACLE,
        # A low push-in past a foreground box: the camera starts low and to one side (azimuth 20-40 degrees, either
        # side), ends on a low close-up, and the box lies on the table across the straight path between them, so that
        # the straight move would drive the camera through it (the path cuts across one end of the box); the expert
        # goes over it or around that end.
        # Why the box lies on a 25 x 25 face (10 cm tall, top at 0.40 m) rather than standing (25 cm, top at 0.55 m):
        # standing across the path it is a wall above the wrist height of every close-up framing of a cup on this
        # 0.30 m table, so the arm's links, not only the camera, must sweep across or over it. Tried and measured
        # with this arm (no wrist yaw, joint5 +-100 degrees): a standing box between a side start and a frontal goal
        # left the start or goal configuration within 6 cm of it in most draws, and the scenarios that passed needed
        # over/behind detours with 2-3 rad of wrist roll, 20-27 s at the ramp limits (0 of 12 planned); moving the
        # start farther to the side for room runs joint5 into its limit (IK fails from 50 degrees of azimuth); a
        # tighter placement found no scenario in 300 draws. Lying down it still blocks the camera's straight path.
        cup_x=Range(0.76, 0.84),
        cup_y=Range(-0.08, 0.08),
        cup_yaw_deg=Range(-180.0, 180.0),
        goal=ViewRegion(
            distance=Range(0.18, 0.24),
            azimuth_deg=Range(-10.0, 10.0),
            elevation_deg=Range(8.0, 20.0),
            aim_jitter=0.015,
        ),
        start=ViewRegion(
            distance=Range(0.45, 0.55),
            azimuth_deg=Range(20.0, 40.0),
            elevation_deg=Range(3.0, 12.0),
            aim_jitter=0.03,
            mirror=True,
        ),
        obstacle=True,
    ),
}


def get_task(name: str) -> TaskSpec:
    try:
        return TASK_SPECS[name]
    except KeyError:
        raise ValueError(f"unknown IRIS task {name!r}; expected one of {TASKS}") from None


def camera_position(cup_center: np.ndarray, distance: float, azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """A camera position around ``cup_center`` (module docstring convention)."""
    cup_center = np.asarray(cup_center, dtype=float)
    base_azimuth = math.atan2(-cup_center[1], -cup_center[0])  # from the cup toward the robot base
    az = base_azimuth + math.radians(azimuth_deg)
    el = math.radians(elevation_deg)
    return cup_center + distance * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def sample_view(
    region: ViewRegion, cup_center: np.ndarray, rng: np.random.Generator, side: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(camera position, look-at point) drawn from ``region``; ``side`` (+1 or -1) fixes a mirrored region's side."""
    distance, azimuth = region.distance.sample(rng), region.azimuth_deg.sample(rng)
    if region.mirror:
        azimuth *= float(rng.choice([-1.0, 1.0])) if side is None else float(np.sign(side))
    eye = camera_position(cup_center, distance, azimuth, region.elevation_deg.sample(rng))
    aim = np.asarray(cup_center, dtype=float) + rng.uniform(-region.aim_jitter, region.aim_jitter, size=3)
    return eye, aim


def box_corners_xy(center: np.ndarray, yaw: float, half: tuple[float, float, float] = OBSTACLE_HALF_SIZE) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[sx * half[0], sy * half[1]] for sx in (-1, 1) for sy in (-1, 1)])
    return np.asarray(center[:2]) + local @ np.array([[c, s], [-s, c]])


def segment_hits_box(
    p0: np.ndarray, p1: np.ndarray, center: np.ndarray, yaw: float, inflate: float, n: int = 64
) -> bool:
    """Whether the segment p0-p1 passes through the box (yawed about z, ``inflate`` m fatter on every side)."""
    c, s = math.cos(yaw), math.sin(yaw)
    rot_t = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    pts = np.linspace(p0, p1, n) - np.asarray(center)
    local = pts @ rot_t.T
    half = np.asarray(OBSTACLE_HALF_SIZE) + inflate
    return bool(np.any(np.all(np.abs(local) <= half, axis=1)))
