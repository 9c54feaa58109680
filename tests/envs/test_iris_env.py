"""The IRIS simulator: gymnasium contract, determinism, the shared control path, collisions, projection, success."""

import gymnasium as gym
import numpy as np
import pytest

import lerobot_iris.envs.configs  # noqa: F401  (registers the gym ids)
from lerobot_iris.control import defaults
from lerobot_iris.envs import tasks
from lerobot_iris.envs.iris_env import STATE_NAMES
from lerobot_iris.features import STATE_NAMES as SHARED_STATE_NAMES


@pytest.fixture(scope="module")
def env():
    e = gym.make("iris/push_in", observation_height=96, observation_width=96)
    yield e
    e.close()


def test_env_checker_passes():
    from gymnasium.utils.env_checker import check_env

    e = gym.make("iris/push_in", observation_height=64, observation_width=64).unwrapped
    check_env(e, skip_render_check=True)
    e.close()


def test_spaces_match_the_real_robot_features(env):
    obs, info = env.reset(seed=0)
    assert obs["agent_pos"].shape == (len(STATE_NAMES),) and obs["agent_pos"].dtype == np.float32
    assert env.observation_space.contains(obs)
    assert STATE_NAMES[:6] == tuple(f"joint{i}.pos" for i in range(1, 7))
    assert STATE_NAMES == SHARED_STATE_NAMES and STATE_NAMES[6] == "joint1.vel"
    # Positions first, as the shared names say, and they are the joint angles.
    np.testing.assert_allclose(obs["agent_pos"][:6], env.unwrapped.data.qpos[:6], atol=1e-6)
    t = gym.make("iris/push_in", observation_height=32, observation_width=32, observe_torque=True)
    obs_t, _ = t.reset(seed=0)
    names = t.unwrapped.state_names
    assert names[: len(STATE_NAMES)] == STATE_NAMES and names[-6:] == tuple(f"joint{i}.torque" for i in range(1, 7))
    assert obs_t["agent_pos"].shape == (len(names),) and t.observation_space.contains(obs_t)
    np.testing.assert_allclose(obs_t["agent_pos"][-6:], t.unwrapped.data.qfrc_actuator[:6], rtol=1e-5, atol=1e-5)
    t.close()
    assert obs["pixels"]["wrist"].shape == (96, 96, 3) and obs["pixels"]["goal"].dtype == np.uint8
    assert env.action_space.shape == (6,)
    assert env.spec.max_episode_steps == lerobot_iris.envs.configs.DEFAULT_EPISODE_LENGTH
    assert isinstance(env.unwrapped.task_description, str) and env.unwrapped.task_description
    for key in ("is_success", "collision", "position_error", "direction_error_deg", "cup_pixel", "camera_pose"):
        assert key in info
    assert 0.0 < info["clearance"] <= 0.2  # at rest at the start pose: clear of the set, capped at the cutoff


def test_same_seed_same_episode(env):
    def run(seed):
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(5):
            obs, *_ = env.step(env.unwrapped.scenario.goal_q)
            out.append(obs)
        return out

    a, b, c = run(7), run(7), run(8)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x["agent_pos"], y["agent_pos"])
        np.testing.assert_array_equal(x["pixels"]["wrist"], y["pixels"]["wrist"])
        np.testing.assert_array_equal(x["pixels"]["goal"], y["pixels"]["goal"])
    assert not np.array_equal(a[0]["agent_pos"], c[0]["agent_pos"])


def test_start_differs_from_goal_and_goal_image_is_the_goal_pose(env):
    obs, info = env.reset(seed=3)
    assert info["position_error"] > 0.1  # the start is farther from the cup than the goal framing
    sc = env.unwrapped.scenario
    assert np.linalg.norm(sc.start_position - sc.cup_center) > np.linalg.norm(sc.goal_position - sc.cup_center)
    assert not np.array_equal(obs["pixels"]["wrist"], obs["pixels"]["goal"])


def test_step_response_is_limited_by_the_shared_ramp(env):
    env.reset(seed=1)
    u = env.unwrapped
    q0 = u.data.qpos[:6].copy()
    target = q0.copy()
    target[0] += 0.5  # joint1 = motor1, ramp limit 0.6 rad/s
    speeds = []
    for _ in range(15):
        obs, *_ = env.step(target)
        speeds.append(abs(u.data.qvel[0]))
    moved = u.data.qpos[0] - q0[0]
    elapsed = 15 / 30
    assert moved > 0.05  # it moves toward the target
    assert moved <= defaults.VELOCITY_LIMITS[0] * elapsed + 0.02  # never faster than the ramp (+ settle slack)
    assert u.loop is not None and u.loop.shaper.setpoint is not None


def test_cup_projection_matches_the_rendered_image():
    e = gym.make("iris/push_in")  # 224 x 224
    obs, info = e.reset(seed=2)
    u, v = info["cup_pixel"]
    assert info["cup_in_frame"]
    img = obs["pixels"]["wrist"].astype(int)
    red = (img[..., 0] > 120) & (img[..., 1] < 80) & (img[..., 2] < 80)
    ys, xs = np.nonzero(red)
    assert len(xs) > 20
    # The cup centre projects inside the red blob, near its centroid.
    assert abs(xs.mean() - u) < 15 and abs(ys.mean() - v) < 25
    assert red[int(round(v)) - 3 : int(round(v)) + 4, int(round(u)) - 3 : int(round(u)) + 4].any()
    e.close()


def test_driving_the_arm_down_is_a_collision(env):
    env.reset(seed=4)
    u = env.unwrapped
    target = None
    for amount in np.linspace(0.1, 1.6, 16):  # pitch the shoulder and elbow down until the arm meets the set
        for sign in (1.0, -1.0):
            q = u.scenario.start_q.copy()
            q[1] += sign * amount
            q[2] += sign * amount
            if target is None and not u.configuration_clear(q):
                target = u.limits.clip(q + sign * 0.3)
    assert target is not None
    info = {}
    for _ in range(200):
        _, _, terminated, _, info = env.step(target)
        if terminated:
            break
    assert info["collision"] and terminated and not info["is_success"]
    assert "|" in info["collision_geoms"]  # which pair touched (the arm with the set or with itself)


def test_driving_into_the_obstacle_is_a_collision():
    from lerobot_iris.kinematics import look_at_rotation

    e = gym.make("iris/push_in_obstacle", observation_height=32, observation_width=32)
    e.reset(seed=0)
    u = e.unwrapped
    sc = u.scenario
    assert sc.obstacle_position is not None
    # The camera where the straight start-to-goal camera path meets the box: inside it, just under its top.
    path = sc.goal_position - sc.start_position
    s = np.linspace(0, 1, 200)[:, None]
    points = sc.start_position + s * path
    inside = [p for p in points if tasks.segment_hits_box(p, p, sc.obstacle_position, sc.obstacle_yaw, 0.0, n=1)]
    assert inside  # the straight path really passes through the box
    point = inside[len(inside) // 2]
    q = u.kinematics.solve_ik(point, look_at_rotation(point, sc.cup_center), q0=sc.goal_q, frame="camera").q
    info = {}
    for _ in range(300):
        _, _, terminated, _, info = e.step(q)
        if terminated:
            break
    assert info["collision"] and "obstacle" in info["collision_geoms"].split("|")
    e.close()


def test_holding_the_goal_configuration_succeeds(env):
    env.reset(seed=5)
    u = env.unwrapped
    target = u.sag_compensated_target(u.scenario.goal_q)
    info = {}
    for _ in range(400):
        _, reward, terminated, _, info = env.step(target)
        if terminated:
            break
    assert info["is_success"] and reward == 1.0
    assert info["position_error"] < tasks.SUCCESS_POSITION_TOLERANCE_M
    assert info["direction_error_deg"] < tasks.SUCCESS_DIRECTION_TOLERANCE_DEG


def test_randomize_changes_the_episode_but_stays_deterministic():
    e = gym.make("iris/push_in", observation_height=64, observation_width=64, randomize=True)
    a, _ = e.reset(seed=11)
    b, _ = e.reset(seed=11)
    np.testing.assert_array_equal(a["agent_pos"], b["agent_pos"])
    np.testing.assert_array_equal(a["pixels"]["goal"], b["pixels"]["goal"])
    n = gym.make("iris/push_in", observation_height=64, observation_width=64)
    c, _ = n.reset(seed=11)
    assert not np.array_equal(a["pixels"]["goal"], c["pixels"]["goal"])  # lighting / colours differ
    e.close()
    n.close()


def test_scenario_is_the_same_with_randomization_on_or_off():
    clean = gym.make("iris/push_in_obstacle", observation_height=32, observation_width=32).unwrapped
    noisy = gym.make("iris/push_in_obstacle", observation_height=32, observation_width=32, randomize=True).unwrapped
    for seed in (3, 4):
        clean.reset(seed=seed)
        noisy.reset(seed=seed)
        a, b = clean.scenario, noisy.scenario
        for field in ("cup_position", "start_q", "goal_q", "goal_position", "obstacle_position"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert a.cup_yaw == b.cup_yaw and a.obstacle_yaw == b.obstacle_yaw
    clean.close()
    noisy.close()


def test_obstacle_blocks_the_straight_camera_path_and_keeps_clear_of_start_and_goal():
    e = gym.make("iris/push_in_obstacle", observation_height=32, observation_width=32).unwrapped
    for seed in range(4):
        e.reset(seed=seed)
        sc = e.scenario
        # The straight camera segment from start to goal passes through the box (fattened by 1 cm: the camera's
        # centre; its 10 x 5 cm housing would hit it in any case).
        inflate = e.spec_task.obstacle_path_inflate
        assert inflate <= 0.01
        assert tasks.segment_hits_box(
            sc.start_position, sc.goal_position, sc.obstacle_position, sc.obstacle_yaw, inflate
        )
        # Both end configurations keep the whole arm (every collision geom) clear of the box.
        box = [e._obstacle_geom]
        assert e.clearance(sc.start_q, geoms=box) >= e.spec_task.obstacle_arm_clearance
        assert e.clearance(sc.goal_q, geoms=box) >= e.spec_task.obstacle_arm_clearance
        # The box lies on the table, clear of the cup.
        assert sc.obstacle_position[2] == pytest.approx(tasks.TABLE_TOP_Z + tasks.OBSTACLE_HALF_SIZE[2])
        names = [b.name for b in e.planner_obstacles()]
        assert names == ["table_top", "cup", "obstacle"]
    e.close()


def test_planner_obstacles_agree_with_mujoco_clearance(env):
    from lerobot_iris.planning import ArmCollisionChecker

    env.reset(seed=2)
    u = env.unwrapped
    checker = ArmCollisionChecker(u.kinematics, u.planner_obstacles(), safety_radius=0.0)
    # Lowering the arm onto the table: the box model and the MuJoCo geoms agree about where the table is.
    q = u.scenario.goal_q
    assert checker.clearance(q) > 0.0 and u.clearance(q) > 0.0
    table = u.planner_obstacles()[0]
    assert table.center[2] + table.half_size[2] == pytest.approx(tasks.TABLE_TOP_Z)


def test_driving_the_camera_into_the_table_is_a_table_collision(env):
    env.reset(seed=6)
    u = env.unwrapped
    sc = u.scenario
    # First settle at the goal framing, then push the camera straight down from there, 5 cm into the table top.
    hold = u.sag_compensated_target(sc.goal_q)
    for _ in range(60):
        env.step(hold)
    target_point = np.array([sc.goal_position[0], sc.goal_position[1], tasks.TABLE_TOP_Z - 0.05])
    result = u.kinematics.solve_ik(target_point, sc.goal_rotation, q0=sc.goal_q, frame="camera", restarts=4)
    assert result.position_error < 0.01
    info, terminated = {}, False
    for _ in range(300):
        _, _, terminated, _, info = env.step(result.q)
        if terminated:
            break
    assert terminated and info["collision"] and not info["is_success"]
    assert "table_top" in info["collision_geoms"].split("|")
    assert info["clearance"] <= 0.0
