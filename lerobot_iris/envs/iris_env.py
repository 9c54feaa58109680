"""The IRIS push-in shot tasks as a gymnasium env over MuJoCo, commanded through the real robot's control stack.

Each ``step`` takes six absolute joint targets (rad), advances 1/30 s of simulated time and returns the wrist image,
the goal image and the joint state. The targets go through exactly the path they take on the real arm
(``lerobot_iris.control``): ``validate_target``, a clip to the MJCF joint limits, ``ImpedanceCommandLoop.set_target``;
the loop is ticked at 200 Hz of simulated time (its low-pass, velocity ramp and watchdog), and between ticks the
physics runs at 1 kHz with the impedance law the GO-M8010-6 evaluates inside itself,
``tau = kp (c - m) + kd (0 - dm/dt)`` in motor space, clamped to the motor's peak torque. No gravity compensation,
as on the real arm, so the arm sags a little under load exactly as a stiff-but-finite impedance does.

Observation (the real robot's LeRobot features, same keys, order and units):
  ``pixels``: ``{"wrist": (H, W, 3) uint8, "goal": (H, W, 3) uint8}`` (224 x 224 by default), the goal image is
  rendered at reset from the goal camera pose;
  ``agent_pos``: float32, one value per name of ``lerobot_iris.features.STATE_NAMES``, in that order (today the 12
  values joint1..6 position (rad), joint1..6 velocity (rad/s)); ``observe_torque=True`` (as the robot's option) adds
  ``jointN.torque``, the joint torque (N·m, the generalised actuator torque ``qfrc_actuator``).

``info``: ``is_success``, ``collision`` (sticky over the episode), ``collision_geoms`` (the first colliding pair,
"geom_a|geom_b", or ""), ``clearance`` (m: the smallest MuJoCo distance, ``mj_geomDistance``, between the arm's moving
collision geoms and the set's collision geoms (floor, table, cup, box) at the end of the step, capped at 0.2 m, negative
when they interpenetrate; the base, which stands on the floor, is left out), ``position_error`` (m),
``direction_error_deg``, ``cup_pixel`` (u, v in the wrist image, OpenCV convention), ``cup_in_frame``, ``cup_centered``,
``settled``, ``camera_pose`` and ``goal_camera_pose`` (4 x 4 world transforms of the wrist camera, MuJoCo camera
convention: looks along -z), ``task_description``.

Termination: ``terminated`` when the episode succeeds (camera at the goal pose, cup in the middle half of the image, no
collision so far, arm settled) or on the first collision. Truncation comes from the ``TimeLimit`` that
``gym.make`` adds (``max_episode_steps``, registered in ``envs/configs.py``).

``randomize=True`` (default off, for evaluation) draws per episode: gain, damping, friction and payload variation,
torque bias and noise, joint-sensor noise and offsets, lighting and colour changes (ranges in ``RANDOMIZATION``). The
seed is split into two independent generators, one for the scenario and one for the randomisation, so the scenario
(``env.scenario``: cup, box, start and goal) of a seed is the same with ``randomize`` on or off, and an episode is a
function of its seed.

For planners and benchmarks: ``env.scenario`` after ``reset``, ``planner_obstacles()`` (the set as
``lerobot_iris.planning.Box`` es), ``clearance(q)`` and ``configuration_clear(q)`` on the nominal planning copy.

``render()`` returns an rgb_array from the ``overview`` camera (``render_camera="wrist"`` gives the wrist view).
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass

if sys.platform.startswith("linux"):
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must be set before mujoco is imported

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from lerobot_iris.control import ImpedanceCommandLoop, JointLimits, defaults, validate_target
from lerobot_iris.control.wrist import joint_torques_to_motors, joints_to_motors, motors_to_joints
from lerobot_iris.description import (
    DESCRIPTION_DIR,
    SCENE_XML,
    WRIST_CAMERA,
    read_camera_intrinsics,
    read_keyframe,
)
from lerobot_iris.envs import tasks
from lerobot_iris.features import ACTION_NAMES, STATE_NAMES, TORQUE_KEYS
from lerobot_iris.kinematics import IrisKinematics, look_at_rotation, viewing_direction
from lerobot_iris.planning.collision import Box

SCENE_OBSTACLE_XML = DESCRIPTION_DIR / "scene_obstacle.xml"
__all__ = ["ACTION_NAMES", "STATE_NAMES", "IrisEnv", "Scenario"]
_STATE_KINDS = ("pos", "vel", "torque")


def state_names(observe_torque: bool = False) -> tuple[str, ...]:
    """The names of ``agent_pos``: the shared state names, plus the joint torques if asked (as the robot's
    ``observe_torque``)."""
    return STATE_NAMES + (tuple(k for k in TORQUE_KEYS if k not in STATE_NAMES) if observe_torque else ())


def _state_index(names: tuple[str, ...]) -> np.ndarray:
    """Where each name's value sits in the stacked (pos, vel, torque) x joint vector."""
    return np.array(
        [_STATE_KINDS.index(n.split(".")[1]) * 6 + int(n.split(".")[0].removeprefix("joint")) - 1 for n in names]
    )


SELF_CLEARANCE_M = 0.01  # planning clearance between the arm's own links
CLEARANCE_CUTOFF_M = 0.2  # info["clearance"] is capped here: distances beyond it are not computed exactly

# Seconds the arm is held at its start pose before the first observation, so an episode starts at rest (the arm sags
# onto its impedance under gravity as the real one does when its loop starts).
SETTLE_AT_RESET_S = 0.4
MAX_SCENARIO_ATTEMPTS = 2000  # the obstacle task rejects about 100 draws per accepted scenario

RANDOMIZATION = {
    "kp_scale": (0.9, 1.1),  # per motor, x nominal
    "kd_scale": (0.8, 1.2),
    "damping_scale": (0.8, 1.2),  # joint viscous damping
    "frictionloss_scale": (0.5, 1.5),
    "payload_scale": (0.9, 1.1),  # camera + mount mass and inertia
    "torque_bias_nm": 0.2,  # +- per motor, constant over the episode
    "torque_noise_nm": 0.05,  # std, white, every physics step
    "position_noise_rad": 0.002,  # std, joint sensors
    "position_offset_rad": 0.003,  # +- per joint, constant (calibration error)
    "velocity_noise_rad_s": 0.02,
    "torque_sensor_noise_nm": 0.3,
    "light_scale": (0.7, 1.3),
    "light_shift_m": 0.25,
    "colour_scale": (0.85, 1.15),  # table, floor, backdrop, placemat, per channel
}


@dataclass
class Scenario:
    """One episode's set-up: where the cup (and the box) stand, and the start and goal camera poses."""

    cup_position: np.ndarray  # cup origin on the table, (3,)
    cup_yaw: float
    cup_center: np.ndarray  # the cup_center site, (3,)
    start_q: np.ndarray
    start_position: np.ndarray  # start camera position
    goal_q: np.ndarray
    goal_position: np.ndarray
    goal_rotation: np.ndarray  # (3, 3), MuJoCo camera convention
    obstacle_position: np.ndarray | None = None  # box centre
    obstacle_yaw: float | None = None


class IrisEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        task: str = tasks.PUSH_IN,
        observation_width: int = 224,
        observation_height: int = 224,
        randomize: bool = False,
        observe_torque: bool = False,
        render_mode: str | None = "rgb_array",
        render_camera: str = "overview",
        visualization_width: int = 480,
        visualization_height: int = 360,
        fps: int = 30,
    ):
        super().__init__()
        self.spec_task = tasks.get_task(task)
        self.task = task
        self.task_description = self.spec_task.description
        self.randomize = bool(randomize)
        self.state_names = state_names(observe_torque)
        self._state_index = _state_index(self.state_names)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.render_camera = render_camera
        self.width, self.height = int(observation_width), int(observation_height)
        self.visualization_size = (int(visualization_width), int(visualization_height))
        self.fps = int(fps)
        self.metadata = {**self.metadata, "render_fps": self.fps}

        scene = SCENE_OBSTACLE_XML if self.spec_task.obstacle else SCENE_XML
        self.model = mujoco.MjModel.from_xml_path(str(scene))
        self.data = mujoco.MjData(self.model)
        self._dt = float(self.model.opt.timestep)
        ticks = 1.0 / (defaults.CONTROL_RATE_HZ * self._dt)
        if abs(ticks - round(ticks)) > 1e-9:
            raise ValueError(f"physics timestep {self._dt} s does not divide the {defaults.CONTROL_RATE_HZ} Hz loop")
        self._physics_per_tick = int(round(ticks))
        self._physics_per_second = int(round(1.0 / self._dt))

        self._ids()
        # The planning copy: the set's geoms carry a margin, so any contact with an arm geom there means "closer than
        # the clearance". The physics model has no margins: a contact there is a real touch.
        self.plan_model = mujoco.MjModel.from_xml_path(str(scene))
        # MuJoCo adds the two geoms' margins of a pair: the arm's links carry half the self-clearance (the executed
        # move lags and sags off the planned one, links must not graze each other), the set the rest of its own.
        half_self = SELF_CLEARANCE_M / 2
        self.plan_model.geom_margin[self._arm_geoms] = half_self
        self.plan_model.geom_margin[self._set_geoms] = self.spec_task.clearance - half_self
        if self._obstacle_geom >= 0:
            self.plan_model.geom_margin[self._obstacle_geom] = self.spec_task.obstacle_path_clearance - half_self
        self.plan_data = mujoco.MjData(self.plan_model)
        self._nominal = {
            "dof_damping": self.model.dof_damping.copy(),
            "dof_frictionloss": self.model.dof_frictionloss.copy(),
            "body_mass": self.model.body_mass.copy(),
            "body_inertia": self.model.body_inertia.copy(),
            "light_diffuse": self.model.light_diffuse.copy(),
            "light_pos": self.model.light_pos.copy(),
            "mat_rgba": self.model.mat_rgba.copy(),
            "geom_rgba": self.model.geom_rgba.copy(),
            "headlight_diffuse": self.model.vis.headlight.diffuse.copy(),
        }

        self.kinematics = IrisKinematics()
        self.limits = JointLimits.from_model()
        self.intrinsics = read_camera_intrinsics(self.width, self.height)
        self.ready_q = read_keyframe("ready")

        self._renderer = mujoco.Renderer(self.model, self.height, self.width)
        self._vis_renderer: mujoco.Renderer | None = None

        image = spaces.Box(0, 255, (self.height, self.width, 3), dtype=np.uint8)
        self.observation_space = spaces.Dict(
            {
                "pixels": spaces.Dict({"wrist": image, "goal": image}),
                "agent_pos": spaces.Box(-np.inf, np.inf, (len(self.state_names),), dtype=np.float32),
            }
        )
        self.action_space = spaces.Box(
            self.limits.lower.astype(np.float32), self.limits.upper.astype(np.float32), dtype=np.float32
        )

        self.scenario: Scenario | None = None
        self.loop: ImpedanceCommandLoop | None = None
        self._goal_image = np.zeros((self.height, self.width, 3), np.uint8)
        self._wrist_image = self._goal_image
        self._reset_noise_state()

    # ------------------------------------------------------------------------------------------------ model ids
    def _ids(self) -> None:
        m = self.model
        base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base")
        robot_bodies = {b for b in range(m.nbody) if m.body_rootid[b] == base}
        collidable = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        self._arm_geoms = np.array(
            [g for g in range(m.ngeom) if m.geom_bodyid[g] in robot_bodies and collidable[g]], dtype=int
        )
        self._set_geoms = np.array(
            [g for g in range(m.ngeom) if m.geom_bodyid[g] not in robot_bodies and collidable[g]], dtype=int
        )
        # The base never moves (and stands on the floor): clearance is measured for the moving links only.
        self._moving_arm_geoms = np.array([g for g in self._arm_geoms if m.geom_bodyid[g] != base], dtype=int)
        self._is_arm_geom = np.zeros(m.ngeom, dtype=bool)
        self._is_arm_geom[self._arm_geoms] = True
        self._camera_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, WRIST_CAMERA)
        self._cup_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "cup_center")
        self._cup_mocap = m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "cup")]
        obstacle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "obstacle")
        self._obstacle_mocap = m.body_mocapid[obstacle] if obstacle >= 0 else -1
        self._obstacle_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "obstacle")
        self._payload_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "ee_mount")
        self._cup_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body("cup").id]
        self._tinted_materials = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MATERIAL, n)
            for n in ("table_top", "floor", "backdrop", "placemat")
        ]
        self._cup_material = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MATERIAL, "cup_ceramic")

    # ------------------------------------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # Two independent streams from the episode's seed: the scenario is the same whether randomisation is on or
        # off (a demonstration recorded in the clean env replays in the randomised env of the same seed).
        scene_rng, noise_rng = (np.random.default_rng(int(s)) for s in self.np_random.integers(2**63, size=2))
        self._apply_randomization(noise_rng)
        self.scenario = self._sample_scenario(scene_rng)
        sc = self.scenario

        mujoco.mj_resetData(self.model, self.data)
        self._place_props(self.data, sc)
        # The goal image: the arm posed at the goal, kinematics only, no physics.
        self.data.qpos[:6] = sc.goal_q
        mujoco.mj_forward(self.model, self.data)
        self._goal_image = self._render_wrist()
        self._goal_pose = np.eye(4)
        self._goal_pose[:3, :3] = sc.goal_rotation
        self._goal_pose[:3, 3] = sc.goal_position

        # The start: posed, at rest, and a fresh loop holding that pose (its first tick restarts the shaper at the
        # measured motor angles: bumpless).
        self.data.qpos[:6] = sc.start_q
        self.data.qvel[:] = 0.0
        self.data.time = 0.0
        mujoco.mj_forward(self.model, self.data)
        self.loop = ImpedanceCommandLoop()
        self._physics_steps = 0
        self._env_steps = 0
        self._command = None
        self._collision = False
        self._collision_pair = ""
        self.loop.set_target(sc.start_q, 0.0)
        settle_steps = int(round(SETTLE_AT_RESET_S * self._physics_per_second))
        for _ in range(settle_steps // self._physics_per_tick):
            self.loop.set_target(sc.start_q, self._now())
            self._run_physics(self._physics_per_tick)
        self._episode_origin = self._physics_steps
        self._collision, self._collision_pair = False, ""  # the set-up is clear by construction; count from here

        self._wrist_image = self._render_wrist()
        info = self._info()
        return self._observation(), info

    def step(self, action):
        if self.loop is None:
            raise RuntimeError("IrisEnv.step() before reset()")
        target = self.limits.clip(validate_target(action))
        self.loop.set_target(target, self._now())
        self._env_steps += 1
        end = self._episode_origin + int(math.floor(self._env_steps * self._physics_per_second / self.fps + 0.5))
        self._run_physics(end - self._physics_steps)
        self._wrist_image = self._render_wrist()
        info = self._info()
        terminated = bool(info["is_success"] or info["collision"])
        reward = 1.0 if info["is_success"] else 0.0
        return self._observation(), reward, terminated, False, info

    def render(self):
        if self.render_camera == WRIST_CAMERA:
            return self._wrist_image.copy()
        if self._vis_renderer is None:
            w, h = self.visualization_size
            self._vis_renderer = mujoco.Renderer(self.model, h, w)
        self._vis_renderer.update_scene(self.data, camera=self.render_camera)
        return self._vis_renderer.render().copy()

    def close(self):
        for r in (self._renderer, self._vis_renderer):
            if r is not None:
                r.close()
        self._renderer = None
        self._vis_renderer = None

    # ------------------------------------------------------------------------------------------------ physics
    def _now(self) -> float:
        return self._physics_steps * self._dt

    def _run_physics(self, n: int) -> None:
        """``n`` physics steps: the 200 Hz loop ticks on every ``_physics_per_tick``-th, the motors' law on each."""
        m, d = self.model, self.data
        peak = defaults.PEAK_TORQUE_NM
        for _ in range(n):
            if self._physics_steps % self._physics_per_tick == 0:
                measured = d.actuator_length.copy()
                if self.randomize:
                    measured += joints_to_motors(self._position_offset)
                cmd = self.loop.tick(self._now(), measured)
                self._command = cmd
                self._kp = cmd.kp * self._kp_scale
                self._kd = cmd.kd * self._kd_scale
                self._setpoint = cmd.position
            tau = self._kp * (self._setpoint - d.actuator_length) - self._kd * d.actuator_velocity
            if self.randomize:
                tau = tau + self._torque_bias + self._noise_rng.normal(0.0, self._torque_noise, 6)
            d.ctrl[:] = np.clip(tau, -peak, peak)
            mujoco.mj_step(m, d)
            self._physics_steps += 1
            if d.ncon and not self._collision:
                self._check_collision()

    def _check_collision(self) -> None:
        d = self.data
        for i in range(d.ncon):
            c = d.contact[i]
            if c.dist <= 0.0 and (self._is_arm_geom[c.geom1] or self._is_arm_geom[c.geom2]):
                self._collision = True
                self._collision_pair = f"{self.model.geom(c.geom1).name}|{self.model.geom(c.geom2).name}"
                return

    # ------------------------------------------------------------------------------------------------ observation
    def _render_wrist(self) -> np.ndarray:
        self._renderer.update_scene(self.data, camera=WRIST_CAMERA)
        return self._renderer.render().copy()

    def _observation(self) -> dict:
        d = self.data
        q, qd, torque = d.qpos[:6].copy(), d.qvel[:6].copy(), d.qfrc_actuator[:6].copy()
        if self.randomize:
            r = RANDOMIZATION
            rng = self._noise_rng
            q = q + self._position_offset + rng.normal(0.0, r["position_noise_rad"], 6)
            qd = qd + rng.normal(0.0, r["velocity_noise_rad_s"], 6)
            torque = torque + rng.normal(0.0, r["torque_sensor_noise_nm"], 6)
        return {
            "pixels": {"wrist": self._wrist_image, "goal": self._goal_image.copy()},
            "agent_pos": np.concatenate([q, qd, torque])[self._state_index].astype(np.float32),
        }

    def camera_pose(self, data: mujoco.MjData | None = None) -> np.ndarray:
        d = self.data if data is None else data
        pose = np.eye(4)
        pose[:3, :3] = d.cam_xmat[self._camera_id].reshape(3, 3)
        pose[:3, 3] = d.cam_xpos[self._camera_id]
        return pose

    def project(self, point: np.ndarray, pose: np.ndarray | None = None) -> tuple[float, float, bool]:
        """Pixel (u, v) of a world point in the wrist image (OpenCV convention) and whether it is in front."""
        pose = self.camera_pose() if pose is None else pose
        p = pose[:3, :3].T @ (np.asarray(point, float) - pose[:3, 3])
        depth = -p[2]  # a MuJoCo camera looks along its -z, image up is +y
        if depth <= 1e-6:
            return float("nan"), float("nan"), False
        k = self.intrinsics
        return k.cx + k.fx * p[0] / depth, k.cy - k.fy * p[1] / depth, True

    def _info(self) -> dict:
        pose = self.camera_pose()
        goal = self._goal_pose
        position_error = float(np.linalg.norm(pose[:3, 3] - goal[:3, 3]))
        cos = float(np.clip(viewing_direction(pose[:3, :3]) @ viewing_direction(goal[:3, :3]), -1.0, 1.0))
        direction_error = math.degrees(math.acos(cos))
        u, v, in_front = self.project(self.data.site_xpos[self._cup_site], pose)
        in_frame = bool(in_front and 0 <= u < self.width and 0 <= v < self.height)
        lo, hi = tasks.CENTRAL_REGION
        centered = bool(in_front and lo * self.width < u < hi * self.width and lo * self.height < v < hi * self.height)
        settled = bool(np.max(np.abs(self.data.qvel[:6])) < tasks.SETTLED_JOINT_SPEED)
        success = (
            position_error < tasks.SUCCESS_POSITION_TOLERANCE_M
            and direction_error < tasks.SUCCESS_DIRECTION_TOLERANCE_DEG
            and centered
            and settled
            and not self._collision
        )
        return {
            "is_success": bool(success),
            "collision": bool(self._collision),
            "collision_geoms": self._collision_pair,
            "clearance": self.clearance(),
            "position_error": position_error,
            "direction_error_deg": direction_error,
            "cup_pixel": np.array([u, v]),
            "cup_in_frame": in_frame,
            "cup_centered": centered,
            "settled": settled,
            "camera_pose": pose,
            "goal_camera_pose": goal.copy(),
            "task_description": self.task_description,
        }

    # ------------------------------------------------------------------------------------------------ set-up
    def _place_props(self, data: mujoco.MjData, sc: Scenario) -> None:
        data.mocap_pos[self._cup_mocap] = sc.cup_position
        data.mocap_quat[self._cup_mocap] = _yaw_quat(sc.cup_yaw)
        if self._obstacle_mocap >= 0:
            if sc.obstacle_position is None:
                data.mocap_pos[self._obstacle_mocap] = (5.0, 5.0, -2.0)  # parked out of the set
            else:
                data.mocap_pos[self._obstacle_mocap] = sc.obstacle_position
                data.mocap_quat[self._obstacle_mocap] = _yaw_quat(sc.obstacle_yaw)

    def configuration_clear(self, q: np.ndarray) -> bool:
        """True if the arm at ``q`` keeps the task's clearance from the set and touches nothing of itself.

        Uses the planning copy of the model with the current scenario's props; the expert checks its paths with it.
        """
        d = self.plan_data
        d.qpos[:6] = q
        mujoco.mj_kinematics(self.plan_model, d)
        mujoco.mj_collision(self.plan_model, d)
        for i in range(d.ncon):
            c = d.contact[i]
            if self._is_arm_geom[c.geom1] or self._is_arm_geom[c.geom2]:
                return False
        return True

    def gravity_torques(self, q: np.ndarray) -> np.ndarray:
        """Joint torques (N·m) that hold the nominal arm still at ``q`` (what the no-gravity-comp loop must produce)."""
        d = self.plan_data
        d.qpos[:6] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(self.plan_model, d)
        return d.qfrc_bias[:6].copy()

    def sag_compensated_target(self, q: np.ndarray) -> np.ndarray:
        """The joint target whose impedance equilibrium under gravity is ``q`` (nominal gains and masses).

        With no gravity compensation the arm settles where ``kp (c - m)`` balances gravity; commanding
        ``c = m + tau_g / kp`` (motor space) puts that equilibrium at ``q``. A demonstrator who guides the arm to a
        framing does the same implicitly.
        """
        tau_motor = joint_torques_to_motors(self.gravity_torques(q))
        m = joints_to_motors(q) + tau_motor / np.asarray(defaults.KP)
        return self.limits.clip(motors_to_joints(m))

    def _solve(self, position, rotation, q0, rng, restarts=6):
        return self.kinematics.solve_ik(
            position,
            rotation,
            q0=q0,
            frame="camera",
            restarts=restarts,
            rng=rng,
            position_tolerance=1e-3,
            rotation_tolerance=5e-3,
        )

    def _sample_scenario(self, rng: np.random.Generator) -> Scenario:
        spec = self.spec_task
        margin = 0.05  # rad from the joint limits, so targets near the start and goal are not clipped
        self.rejections: dict[str, int] = {}

        def reject(why: str) -> None:
            self.rejections[why] = self.rejections.get(why, 0) + 1

        for _ in range(MAX_SCENARIO_ATTEMPTS):
            cup_position = np.array([spec.cup_x.sample(rng), spec.cup_y.sample(rng), tasks.TABLE_TOP_Z])
            cup_yaw = math.radians(spec.cup_yaw_deg.sample(rng))
            cup_center = cup_position + np.array([0.0, 0.0, tasks.CUP_CENTER_HEIGHT])
            goal_eye, goal_aim = tasks.sample_view(spec.goal, cup_center, rng)
            start_eye, start_aim = tasks.sample_view(spec.start, cup_center, rng)
            goal_rot = look_at_rotation(goal_eye, goal_aim)
            start_rot = look_at_rotation(start_eye, start_aim)
            sc = Scenario(cup_position, cup_yaw, cup_center, None, start_eye, None, goal_eye, goal_rot)
            self._place_props(self.plan_data, sc)
            if spec.obstacle and not self._place_obstacle(sc, rng):
                reject("obstacle placement")
                continue

            start = self._solve(start_eye, start_rot, self._natural_seed(start_eye, start_rot, rng), rng)
            if not start.converged or not self.kinematics.within_limits(start.q, -margin):
                reject("start ik")
                continue
            if not self.configuration_clear(start.q):
                reject("start clearance")
                continue
            if spec.obstacle and not self._obstacle_clear_of_arm(start.q):
                reject("start near box")
                continue
            # The goal: of the clear IK solutions from a few seeds, the one the ramp reaches soonest from the start.
            goal_q, best = None, np.inf
            seeds = [self._natural_seed(goal_eye, goal_rot, rng), start.q, self.ready_q]
            tried = 0
            while seeds and tried < 9:
                q0 = seeds.pop(0)
                tried += 1
                goal = self._solve(goal_eye, goal_rot, q0, rng, restarts=1)
                if not (
                    goal.converged
                    and self.kinematics.within_limits(goal.q, -margin)
                    and self.configuration_clear(goal.q)
                    and (not spec.obstacle or self._obstacle_clear_of_arm(goal.q))
                ):
                    continue
                travel = np.max(np.abs(joints_to_motors(goal.q - start.q)) / np.asarray(defaults.VELOCITY_LIMITS))
                if travel < best - 1e-6:
                    goal_q, best = goal.q, travel
                    # Near the wrist singularity (joint5 ~ 0) forearm roll and camera roll trade off: re-seed with
                    # the forearm roll kept at the start's, so the move does not spin the wrist needlessly.
                    for sign in (1.0, -1.0):
                        alt = goal.q.copy()
                        alt[3] = start.q[3]
                        alt[5] = goal.q[5] + sign * (goal.q[3] - start.q[3])
                        seeds.insert(0, alt)
                    # The wrist flip (joint4 + pi, -joint5, joint6 + pi) frames the same shot; the solve may have
                    # landed on the branch opposite the start's (a 3-5 rad wrist spin on the way): seed the other.
                    flip = goal.q.copy()
                    flip[3] = _nearest_turn(goal.q[3] + math.pi, start.q[3], 2 * math.pi)
                    flip[4] = -goal.q[4]
                    flip[5] = _nearest_turn(goal.q[5] + math.pi, start.q[5], 2 * math.pi)
                    seeds.insert(0, self.limits.clip(flip))
            if goal_q is None:
                reject("goal ik/clearance")
                continue
            sc.start_q, sc.goal_q = start.q, goal_q
            return sc
        raise RuntimeError(
            f"{spec.name}: no feasible scenario in {MAX_SCENARIO_ATTEMPTS} draws ({self.rejections}); check the ranges"
        )

    def _natural_seed(self, eye: np.ndarray, rotation: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """An IK seed with the arm's plane turned toward the camera and the wrist rolls neutral.

        Solutions grown from it keep the camera's heading in joint1 rather than in a roll-pitch-roll of the wrist, so
        start and goal configurations of a shot stay close in joint space (short, slow-wrist moves).
        """
        wrist = eye - 0.06 * viewing_direction(rotation)
        q = self.ready_q.copy()
        q[0] = math.atan2(wrist[1], wrist[0]) - math.pi / 2  # the ready pose faces +x at joint1 = -90 deg
        q[3] = 0.0
        q[5] = 0.0
        return q + rng.uniform(-0.05, 0.05, 6)

    def _place_obstacle(self, sc: Scenario, rng: np.random.Generator, tries: int = 6) -> bool:
        """Stand the box on the table across the straight start-to-goal camera path, clear of the cup and its view.

        The box's thin (10 cm) side faces along the path, so its 25 x 25 cm face blocks it; the straight camera
        segment must pass through the box fattened by ``obstacle_path_inflate``. The arm's own clearance at the start
        and goal configurations is checked once those are solved (``_obstacle_clear_of_arm``).
        """
        spec = self.spec_task
        path = sc.goal_position[:2] - sc.start_position[:2]
        length = float(np.linalg.norm(path))
        if length < 0.15:
            return False
        normal = np.array([-path[1], path[0]]) / length
        for _ in range(tries):
            xy = sc.start_position[:2] + spec.obstacle_fraction.sample(rng) * path
            xy = xy + spec.obstacle_lateral.sample(rng) * float(rng.choice([-1.0, 1.0])) * normal
            yaw = math.radians(spec.obstacle_yaw_deg.sample(rng))
            center = np.array([xy[0], xy[1], tasks.TABLE_TOP_Z + tasks.OBSTACLE_HALF_SIZE[2]])
            corners = tasks.box_corners_xy(center, yaw)
            if not (
                np.all(corners[:, 0] > tasks.TABLE_X[0] + 0.01)
                and np.all(corners[:, 0] < tasks.TABLE_X[1] - 0.01)
                and np.all(np.abs(corners[:, 1]) < tasks.TABLE_Y[1] - 0.01)
            ):
                continue
            if not tasks.segment_hits_box(
                sc.start_position, sc.goal_position, center, yaw, inflate=spec.obstacle_path_inflate
            ):
                continue
            sc.obstacle_position, sc.obstacle_yaw = center, yaw
            self._place_props(self.plan_data, sc)
            if not self._box_near_cup() and self._cup_visible_from(sc.goal_position):
                return True
        sc.obstacle_position, sc.obstacle_yaw = None, None
        self._place_props(self.plan_data, sc)
        return False

    def _obstacle_clear_of_arm(self, q: np.ndarray) -> bool:
        """Every arm collision geom at ``q`` at least ``obstacle_arm_clearance`` from the box (planning copy)."""
        need = self.spec_task.obstacle_arm_clearance
        return self.clearance(q, geoms=[self._obstacle_geom], cutoff=need) >= need

    def clearance(self, q: np.ndarray | None = None, geoms=None, cutoff: float = CLEARANCE_CUTOFF_M) -> float:
        """Smallest distance (m) from the arm's moving collision geoms to the set's collision geoms, capped at
        ``cutoff``; negative when they interpenetrate.

        ``q`` given: the nominal planning copy posed at ``q`` with the current scenario's props; ``q`` None: the
        physics state now. ``geoms`` restricts the set geoms (default: all of them: floor, table, cup, box).
        MuJoCo's ``mj_geomDistance`` on the collision geoms, the same geometry that decides ``info["collision"]``.
        """
        if q is None:
            m, d = self.model, self.data
            mujoco.mj_kinematics(m, d)  # geom poses of the state now (mj_step leaves those of before its integration)
        else:
            m, d = self.plan_model, self.plan_data
            d.qpos[:6] = q
            mujoco.mj_kinematics(m, d)
        set_geoms = self._set_geoms if geoms is None else geoms
        best = cutoff
        for a in self._moving_arm_geoms:
            for b in set_geoms:
                best = min(best, mujoco.mj_geomDistance(m, d, int(a), int(b), cutoff, None))
        return float(best)

    def planner_obstacles(self) -> list[Box]:
        """The set as boxes for ``lerobot_iris.planning`` (after ``reset``): the table top, the cup's bounding box
        (turned with the cup), and, in the obstacle task, the box (turned by its yaw). The floor is the planners'
        ``floor_z = 0``."""
        if self.scenario is None:
            raise RuntimeError("IrisEnv.planner_obstacles() before reset()")
        sc = self.scenario
        table = self.model.geom("table_top")
        table_center = self.model.body("table").pos + table.pos
        boxes = [Box(tuple(map(float, table_center)), tuple(map(float, table.size)), "table_top")]
        # Cup: body radius 0.04 m, handle out to +0.069 m along its local x, 0.095 m tall (scene.xml).
        c, s_ = math.cos(sc.cup_yaw), math.sin(sc.cup_yaw)
        offset = 0.0145  # the bounding box's centre along the cup's local x: (0.069 - 0.04) / 2
        cup_center = sc.cup_position + np.array([c * offset, s_ * offset, 0.0475])
        boxes.append(Box(tuple(map(float, cup_center)), (0.0545, 0.04, 0.0475), "cup", float(sc.cup_yaw)))
        if sc.obstacle_position is not None:
            boxes.append(
                Box(
                    tuple(map(float, sc.obstacle_position)),
                    tasks.OBSTACLE_HALF_SIZE,
                    "obstacle",
                    float(sc.obstacle_yaw),
                )
            )
        return boxes

    def _box_near_cup(self) -> bool:
        m, d = self.plan_model, self.plan_data
        mujoco.mj_kinematics(m, d)
        clearance = self.spec_task.obstacle_cup_clearance
        for g in self._cup_geoms:
            if mujoco.mj_geomDistance(m, d, self._obstacle_geom, g, clearance, None) < clearance:
                return True
        return False

    def _cup_visible_from(self, eye: np.ndarray) -> bool:
        m, d = self.plan_model, self.plan_data
        mujoco.mj_kinematics(m, d)
        target = d.site_xpos[self._cup_site].copy()
        direction = target - eye
        geom = np.zeros(1, dtype=np.int32)
        # Only the props (group 0 visual-and-collision geoms) count as occluders; the arm is excluded by its group.
        groups = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
        dist = mujoco.mj_ray(m, d, eye, direction, groups, 1, -1, geom)
        return dist < 0 or geom[0] in self._cup_geoms or dist > 1.0

    # ------------------------------------------------------------------------------------------------ randomisation
    def _reset_noise_state(self) -> None:
        self._kp_scale = np.ones(6)
        self._kd_scale = np.ones(6)
        self._torque_bias = np.zeros(6)
        self._torque_noise = 0.0
        self._position_offset = np.zeros(6)
        self._noise_rng = np.random.default_rng(0)

    def _apply_randomization(self, rng: np.random.Generator) -> None:
        m, nominal = self.model, self._nominal
        m.dof_damping[:] = nominal["dof_damping"]
        m.dof_frictionloss[:] = nominal["dof_frictionloss"]
        m.body_mass[:] = nominal["body_mass"]
        m.body_inertia[:] = nominal["body_inertia"]
        m.light_diffuse[:] = nominal["light_diffuse"]
        m.light_pos[:] = nominal["light_pos"]
        m.mat_rgba[:] = nominal["mat_rgba"]
        m.vis.headlight.diffuse[:] = nominal["headlight_diffuse"]
        self._reset_noise_state()
        if not self.randomize:
            return
        r = RANDOMIZATION
        self._kp_scale = rng.uniform(*r["kp_scale"], 6)
        self._kd_scale = rng.uniform(*r["kd_scale"], 6)
        m.dof_damping[:6] = nominal["dof_damping"][:6] * rng.uniform(*r["damping_scale"], 6)
        m.dof_frictionloss[:6] = nominal["dof_frictionloss"][:6] * rng.uniform(*r["frictionloss_scale"], 6)
        payload = rng.uniform(*r["payload_scale"])
        m.body_mass[self._payload_body] = nominal["body_mass"][self._payload_body] * payload
        m.body_inertia[self._payload_body] = nominal["body_inertia"][self._payload_body] * payload
        self._torque_bias = rng.uniform(-r["torque_bias_nm"], r["torque_bias_nm"], 6)
        self._torque_noise = r["torque_noise_nm"]
        self._position_offset = rng.uniform(-r["position_offset_rad"], r["position_offset_rad"], 6)
        self._noise_rng = np.random.default_rng(rng.integers(2**63))
        m.light_diffuse[:] = nominal["light_diffuse"] * rng.uniform(*r["light_scale"], (m.nlight, 1))
        m.light_pos[:] = nominal["light_pos"] + rng.uniform(-r["light_shift_m"], r["light_shift_m"], (m.nlight, 3))
        m.vis.headlight.diffuse[:] = nominal["headlight_diffuse"] * rng.uniform(*r["light_scale"])
        for mat in self._tinted_materials:
            rgb = nominal["mat_rgba"][mat, :3] * rng.uniform(*r["colour_scale"], 3)
            m.mat_rgba[mat, :3] = np.clip(rgb, 0.0, 1.0)
        # The cup stays recognisably red (the metrics detect it by colour), in a range of reds.
        m.mat_rgba[self._cup_material, :3] = (rng.uniform(0.7, 0.9), rng.uniform(0.08, 0.18), rng.uniform(0.06, 0.14))


def _nearest_turn(angle: float, reference: float, period: float) -> float:
    """``angle`` plus the multiple of ``period`` that lands nearest ``reference``."""
    return angle + period * round((reference - angle) / period)


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
