"""The classical baseline's planner: clearance maths, RRT* around an obstacle, and the time law."""

import numpy as np
import pytest

from lerobot_iris.kinematics import IrisKinematics, look_at_rotation
from lerobot_iris.planning import ArmCollisionChecker, Box, RRTStarParams, plan_rrt_star, time_parameterize

TABLE = Box((0.625, 0.0, 0.285), (0.325, 0.45, 0.015), "table")
OBSTACLE = Box((0.42, 0.0, 0.425), (0.05, 0.125, 0.125), "obstacle")  # 10 x 25 x 25 cm, standing on the table
CUP = np.array([0.75, 0.0, 0.35])
READY = np.radians([-90, 15, -85, 0, -60, 0])


@pytest.fixture(scope="module")
def kin():
    return IrisKinematics()


def aim(kin, eye):
    eye = np.asarray(eye, float)
    result = kin.solve_ik(eye, look_at_rotation(eye, CUP), q0=READY)
    assert result.converged
    return result.q


def test_clearance_to_a_box_and_the_floor(kin):
    checker = ArmCollisionChecker(kin, [Box((0.0, 0.0, 2.0), (0.1, 0.1, 0.1))])
    # Upright arm: the highest check point is the camera at z ≈ 1.018 m; the box's bottom face is at 1.9 m.
    points = checker.check_points(np.zeros(6))
    expected = min(1.9 - points[:, 2].max(), points[:, 2].min())
    assert checker.clearance(np.zeros(6)) == pytest.approx(expected)
    inside = ArmCollisionChecker(kin, [Box((0.0, 0.0, 0.7), (0.2, 0.2, 0.2))])
    assert inside.clearance(np.zeros(6)) < 0 and not inside.valid(np.zeros(6))
    batch = np.zeros((5, 6))
    assert checker.valid(batch).shape == (5,)


def test_a_turned_box_is_checked_in_its_own_frame(kin):
    q = np.zeros(6)
    camera = kin.position(q, "camera")
    # A thin slab 20 cm beside the upright arm's camera: far along x unturned, reaching it when turned 90°.
    slab = dict(center=(camera[0] + 0.2, camera[1], camera[2]), half_size=(0.01, 0.5, 0.01))
    far = ArmCollisionChecker(kin, [Box(**slab)], floor_z=-10)
    turned = ArmCollisionChecker(kin, [Box(**slab, yaw=np.pi / 2)], floor_z=-10)
    assert far.clearance(q) == pytest.approx(0.19)  # the camera is the closest check point: 20 cm minus the 1 cm skin
    assert turned.clearance(q) < far.clearance(q)


def test_rrt_star_goes_around_the_obstacle(kin):
    checker = ArmCollisionChecker(kin, [TABLE, OBSTACLE])
    start, goal = aim(kin, [0.40, 0.32, 0.5]), aim(kin, [0.40, -0.32, 0.5])
    s = np.linspace(0, 1, 50)[:, None]
    assert not checker.valid(start + s * (goal - start)).all(), "the straight line must collide for this test"
    result = plan_rrt_star(start, goal, checker, kin.lower, kin.upper, np.random.default_rng(0))
    assert result.success, result.reason
    path = result.path
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[-1], goal)
    assert checker.valid(path).all()
    assert np.max(np.abs(np.diff(path, axis=0))) <= RRTStarParams().densify + 1e-9
    assert np.all(path >= kin.lower - 1e-9) and np.all(path <= kin.upper + 1e-9)


def test_rrt_star_reports_an_invalid_goal(kin):
    checker = ArmCollisionChecker(kin, [TABLE, OBSTACLE])
    start = aim(kin, [0.40, 0.32, 0.5])
    inside = aim(kin, [0.42, 0.0, 0.5])  # the camera inside the obstacle
    result = plan_rrt_star(start, inside, checker, kin.lower, kin.upper, np.random.default_rng(0))
    assert not result.success and result.path is None and "goal" in result.reason


def test_time_law_respects_the_speed_limit_and_the_ends():
    path = np.linspace(np.zeros(6), np.array([1.0, -0.5, 0.2, 0, 0, 0.3]), 40)
    traj = time_parameterize(path, fps=30, max_velocity=0.4)
    speed = np.abs(np.diff(traj, axis=0)) * 30
    assert speed.max() <= 0.4 + 1e-6
    np.testing.assert_allclose(traj[0], path[0])
    np.testing.assert_allclose(traj[-1], path[-1])
    assert speed[0].max() < 0.05 and speed[-1].max() < 0.05  # starts and stops smoothly
