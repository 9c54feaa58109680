"""A scripted expert for the push-in tasks: smooth camera moves from the start to the goal framing.

Plan (privileged: it reads the scenario the env drew, as gym-aloha's and gym-pusht's scripted policies do):

1. A camera path in Cartesian space from the settled start camera position to the goal position: the straight line
   plus a smooth sideways/vertical bump ``A · b(s)``, ``b(s) ∝ s²(1 - s)^c`` (zero value and slope at both ends, peak
   where the obstacle stands). ``push_in``: a gentle random arc (left or right, up or down) for variety. Obstacle
   task: the bump carries the camera over the box or around its left or right side, in a seeded order with seeded
   clearances (so the demonstrations are multimodal); then wider/higher variants of each; then a two-via hop over
   it (a cubic Hermite joint spline through via configurations either side of the box); last, a joint-space RRT*
   (``lerobot_iris.planning``) over the env's MuJoCo collision geoms, shortcut and spline-smoothed, seeded from the
   expert's generator (deterministic per seed). Every path is checked at densified configurations against the
   env's planning copy (table, cup, box, floor, self): 2 cm from the set, 3 cm from the box.
2. Along the path the camera keeps looking at the cup (the look-at point blends from the start's aim to the goal's,
   image up toward world +z), solved by the shared damped-least-squares IK, warm-started from the previous waypoint,
   and the last waypoint is the exact goal pose. Every waypoint is checked against the set with the env's planning
   clearance (``IrisEnv.configuration_clear``).
3. Timing: minimum-jerk along the path, with the duration chosen so that no motor (motor space: the differential
   wrist's two motors are what the ramp limits) exceeds a seeded fraction (45-85 %) of the loop's ramp velocity
   (0.6-1.0 rad/s); the 200 Hz loop's low-pass adds ~60 ms of lag on top. Then the goal target is held (a dwell)
   until the env reports success, which needs the arm settled.
4. Each 30 Hz target is sag-compensated (``IrisEnv.sag_compensated_target``): the loop has no gravity compensation,
   so the arm's equilibrium sits ``tau_g / kp`` below its setpoint, and the expert commands that much above where it
   wants the arm to be.

The targets are absolute joint positions, executed through ``env.step`` like any policy's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lerobot_iris.control import defaults
from lerobot_iris.control.wrist import joints_to_motors
from lerobot_iris.envs import tasks
from lerobot_iris.kinematics import look_at_rotation, viewing_direction


@dataclass(frozen=True)
class ExpertParams:
    speed_fraction: tasks.Range = tasks.Range(0.45, 0.85)  # of the ramp velocity limits
    min_duration_s: float = 1.5
    waypoints: int = 60
    push_in_lateral_m: tasks.Range = tasks.Range(0.0, 0.08)  # arc amplitude, random side
    push_in_vertical_m: tasks.Range = tasks.Range(-0.02, 0.05)
    obstacle_over_m: tasks.Range = tasks.Range(0.08, 0.14)  # camera above the box top, "over" route
    obstacle_around_m: tasks.Range = tasks.Range(0.08, 0.14)  # camera beyond the box's side, "left"/"right" routes
    max_joint_jump_rad: float = 0.35  # between neighbouring waypoints: more means the IK switched branches
    max_duration_s: float = 12.0  # a longer move is sped up, up to max_speed_fraction, or rejected
    max_speed_fraction: float = 0.95


class PlanningError(RuntimeError):
    """No collision-free, IK-feasible camera path was found for this scenario."""


class PushInExpert:
    """Scripted demonstrations for :class:`~lerobot_iris.envs.iris_env.IrisEnv` (pass the unwrapped env).

    Call :meth:`reset` after every ``env.reset`` (it plans), then :meth:`act` once per step.
    """

    def __init__(self, env, seed: int | None = None, params: ExpertParams | None = None):
        self.env = env
        self.params = params or ExpertParams()
        self.rng = np.random.default_rng(seed)
        self.targets: np.ndarray | None = None
        self.joint_path: np.ndarray | None = None
        self.duration_s = 0.0
        self.style: dict = {}
        self._k = 0

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.speed = self.params.speed_fraction.sample(self.rng)
        self.joint_path, self.style = self._plan_path()
        self.targets, self.duration_s = self._time(self.joint_path)
        self._k = 0

    def act(self, observation=None) -> np.ndarray:
        """The next absolute joint target (float32, (6,)); after the move, the held goal target."""
        if self.targets is None:
            raise RuntimeError("PushInExpert.act() before reset()")
        target = self.targets[min(self._k, len(self.targets) - 1)]
        self._k += 1
        return target.astype(np.float32)

    # ---------------------------------------------------------------------------------------------- planning
    def _plan_path(self) -> tuple[np.ndarray, dict]:
        env, sc, p = self.env, self.env.scenario, self.params
        start_pose = env.kinematics.forward(sc.start_q, "camera")
        p0, p2 = start_pose[:3, 3], sc.goal_position
        aim0 = p0 + np.linalg.norm(sc.cup_center - p0) * viewing_direction(start_pose[:3, :3])
        aim2 = p2 + np.linalg.norm(sc.cup_center - p2) * viewing_direction(sc.goal_rotation)
        chord = p2 - p0
        horizontal = np.array([chord[0], chord[1], 0.0])
        horizontal /= np.linalg.norm(horizontal)
        side_axis = np.cross([0.0, 0.0, 1.0], horizontal)  # left of the direction of travel

        options = []
        if sc.obstacle_position is None:
            lateral = self.rng.choice([-1.0, 1.0]) * p.push_in_lateral_m.sample(self.rng)
            vertical = p.push_in_vertical_m.sample(self.rng)
            peak = float(self.rng.uniform(0.35, 0.65))
            options.append(("arc", peak, lateral * side_axis + vertical * np.array([0, 0, 1.0])))
            options.append(("straight", 0.5, np.zeros(3)))
            options.append(("high", 0.5, np.array([0.0, 0.0, 0.06])))
        else:
            # The box lies across the straight path: the camera goes over it or around its left or right side
            # (seeded order), through one via point where the path passes the box; a second, wider or higher try
            # of each, then a two-via hop over it, before giving up.
            box = sc.obstacle_position
            top = tasks.TABLE_TOP_Z + 2 * tasks.OBSTACLE_HALF_SIZE[2]
            chord_xy = chord[:2]
            fraction = float(np.clip((box[:2] - p0[:2]) @ chord_xy / (chord_xy @ chord_xy), 0.25, 0.75))
            line_at_box = p0 + fraction * chord
            corners = tasks.box_corners_xy(box, sc.obstacle_yaw)
            across = (corners - line_at_box[:2]) @ side_axis[:2]  # box corners, sideways from the straight line
            lift = p.obstacle_over_m.sample(self.rng)
            around = p.obstacle_around_m.sample(self.rng)
            height = float(self.rng.uniform(0.0, 0.04))

            def over(extra):
                return np.array([0.0, 0.0, top + lift + extra - line_at_box[2]])

            def beside(sign, extra):
                edge = across.max() if sign > 0 else across.min()
                return (edge + sign * (around + extra)) * side_axis + np.array([0.0, 0.0, height])

            routes = [("over", over), ("left", lambda x: beside(1.0, x)), ("right", lambda x: beside(-1.0, x))]
            routes = [routes[i] for i in self.rng.permutation(3)]
            for extra in (0.0, 0.05):
                for name, bump in routes:
                    options.append((name if extra == 0 else f"{name}+", fraction, bump(extra)))
            t1, t2 = max(0.1, fraction - 0.2), min(0.9, fraction + 0.2)
            hop = top + lift + 0.03
            vias = [(t, np.array([*(p0 + t * chord)[:2], hop])) for t in (t1, t2)]
            options.append(("over2", None, vias))

        failures = []
        for name, peak, bump in options:
            if peak is None:
                q = self._via_path(bump, aim0, aim2, sc)
            else:
                q = self._joint_path(p0, p2, peak, bump, aim0, aim2, sc)
            if q is None:
                failures.append(f"{name}: ik")
                continue
            if not all(env.configuration_clear(qi) for qi in _densify(q, 3)):
                failures.append(f"{name}: collision")
                continue
            if self._duration(q, self.speed) > p.max_duration_s:
                # Speed up (within the ramp limits) rather than give up on a long move.
                needed = self.speed * self._duration(q, self.speed) / p.max_duration_s
                if needed > p.max_speed_fraction:
                    failures.append(f"{name}: too slow")
                    continue
                self.speed = needed
            return q, {"route": name, "peak": peak, "bump": bump, "failures": failures}
        if sc.obstacle_position is not None:
            q = self._rrt_path(sc)
            if q is not None and self._duration(q, p.max_speed_fraction) <= p.max_duration_s:
                self.speed = max(self.speed, self.speed * self._duration(q, self.speed) / p.max_duration_s)
                self.speed = min(self.speed, p.max_speed_fraction)
                return q, {"route": "rrt", "peak": None, "bump": None, "failures": failures}
            failures.append("rrt: " + ("no path" if q is None else "too slow"))
        raise PlanningError(f"no path for this scenario ({', '.join(failures)})")

    def _rrt_path(self, sc) -> np.ndarray | None:
        """Fallback: joint-space RRT* (``lerobot_iris.planning``) against the env's MuJoCo collision geoms with the
        planning clearance, shortcut-smoothed, then a Hermite spline through what is left (checked again)."""
        from lerobot_iris.planning import RRTStarParams, plan_rrt_star

        env = self.env
        checker = _SetChecker(env)
        params = RRTStarParams(max_samples=4000, refine_samples=150, goal_bias=0.3, step=0.25)
        result = plan_rrt_star(sc.start_q, sc.goal_q, checker, env.limits.lower, env.limits.upper, self.rng, params)
        if not result.success:
            return None
        path = list(result.path)
        for _ in range(150):  # shortcuts: drop the points between two that see each other
            if len(path) < 3:
                break
            i, j = sorted(self.rng.choice(len(path), 2, replace=False))
            if j - i < 2:
                continue
            checks = max(4, int(np.ceil(np.max(np.abs(path[j] - path[i])) / 0.03)))
            if checker.edge_valid(path[i], path[j], checks):
                path = path[: i + 1] + path[j:]
        q = _hermite(np.array(path), self.params.waypoints * 2)
        if not all(env.configuration_clear(qi) for qi in _densify(q, 3)):
            return None
        return q

    def _joint_path(self, p0, p2, peak, bump, aim0, aim2, sc) -> np.ndarray | None:
        """The joint-space line from the start to the goal configuration, bent through a via configuration.

        The via configuration is the IK solution (camera looking at the cup) at the camera path's bump point;
        joint-space blending between the three keeps every joint's motion smooth and the wrist from spinning, which a
        dense Cartesian IK near this arm's wrist singularity (joint5 ~ 0) does not.
        """
        n = self.params.waypoints
        s = np.linspace(0.0, 1.0, n)
        line = sc.start_q + s[:, None] * (sc.goal_q - sc.start_q)
        if not np.any(bump):
            return line
        blend = peak * peak * (3 - 2 * peak)
        via_position = p0 + peak * (p2 - p0) + bump
        via_rotation = look_at_rotation(via_position, (1 - blend) * aim0 + blend * aim2)
        q_line = sc.start_q + peak * (sc.goal_q - sc.start_q)
        result = self._aim_camera(via_position, via_rotation, q_line, restarts=4)
        if not result.converged:
            return None
        if np.max(np.abs(result.q - q_line)) > 1.5:
            return None
        c = 2.0 * (1.0 - peak) / peak  # s^2 (1 - s)^c peaks at s = peak, zero value and slope at both ends
        shape = s**2 * (1.0 - s) ** c / (peak**2 * (1.0 - peak) ** c)
        return line + shape[:, None] * (result.q - q_line)

    def _aim_camera(self, position, rotation, q0, restarts: int):
        """IK for a via point: the camera at ``position`` looking along ``rotation``, roll free, to 2 mm and 0.6°."""
        return self.env.kinematics.solve_ik(
            position,
            rotation,
            q0=q0,
            frame="camera",
            pointing_only=True,
            restarts=restarts,
            rng=self.rng,
            position_tolerance=2e-3,
            rotation_tolerance=1e-2,
        )

    def _via_path(self, vias, aim0, aim2, sc) -> np.ndarray | None:
        """A smooth joint path from the start through via camera positions to the goal configuration.

        ``vias``: (fraction of the move, camera position) pairs. Each via configuration is the IK solution with the
        camera there looking at the cup (the look-at point blended from the start's aim to the goal's), seeded from
        the joint-space blend of start and goal at that fraction; the joint path is a cubic Hermite spline through
        start, vias and goal (Catmull-Rom tangents, zero velocity at both ends), parameterised by joint distance.
        """
        knots = [sc.start_q]
        for t, position in vias:
            blend = t * t * (3 - 2 * t)
            rotation = look_at_rotation(position, (1 - blend) * aim0 + blend * aim2)
            q_line = sc.start_q + t * (sc.goal_q - sc.start_q)
            best = None
            for q0 in (q_line, knots[-1]):
                result = self._aim_camera(position, rotation, q0, restarts=2)
                if not result.converged:
                    continue
                if self.env.configuration_clear(result.q):
                    jump = np.max(np.abs(result.q - knots[-1]))
                    if best is None or jump < best[0]:
                        best = (jump, result.q)
            if best is None or best[0] > 2.0:
                return None
            knots.append(best[1])
        knots.append(sc.goal_q)
        return _hermite(np.array(knots), self.params.waypoints * (len(knots) - 1))

    # ---------------------------------------------------------------------------------------------- timing
    def _duration(self, q: np.ndarray, fraction: float) -> float:
        """The shortest minimum-jerk duration that keeps every motor under ``fraction`` of its ramp velocity."""
        ds = 1.0 / (len(q) - 1)
        dm_ds = np.abs(np.diff(joints_to_motors(q), axis=0)) / ds
        limits = np.asarray(defaults.VELOCITY_LIMITS) * fraction
        return max(self.params.min_duration_s, 1.875 * float(np.max(dm_ds / limits)))  # min-jerk peak ds/dt = 1.875/T

    def _time(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        env = self.env
        duration = self._duration(q, self.speed)
        self.style["speed_fraction"] = self.speed
        frames = int(math.ceil(duration * env.fps)) + 1
        tau = np.clip(np.arange(frames) / env.fps / duration, 0.0, 1.0)
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        grid = np.linspace(0.0, 1.0, len(q))
        q_t = np.stack([np.interp(s, grid, q[:, j]) for j in range(q.shape[1])], axis=1)
        targets = np.stack([env.sag_compensated_target(qi) for qi in q_t])
        return targets, duration


class _SetChecker:
    """The planner's checker interface (``valid``, ``edge_valid``) over the env's MuJoCo planning copy."""

    def __init__(self, env):
        self.env = env

    def valid(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        flat = q.reshape(-1, q.shape[-1])
        return np.array([self.env.configuration_clear(x) for x in flat]).reshape(q.shape[:-1])

    def edge_valid(self, q_from: np.ndarray, q_to: np.ndarray, checks: int = 8) -> bool:
        s = np.linspace(0.0, 1.0, checks + 1)[1:, None]
        return all(self.env.configuration_clear(x) for x in q_from + s * (q_to - q_from))


def _hermite(knots: np.ndarray, n: int) -> np.ndarray:
    """``n`` points of a C1 cubic Hermite spline through ``knots`` (K, D): chord-length knot times, Catmull-Rom
    tangents inside, zero tangents at both ends (the move starts and ends at rest)."""
    gaps = np.maximum(np.linalg.norm(np.diff(knots, axis=0), axis=1), 1e-6)
    t = np.concatenate([[0.0], np.cumsum(gaps)])
    tangents = np.zeros_like(knots)
    tangents[1:-1] = (knots[2:] - knots[:-2]) / (t[2:] - t[:-2])[:, None]
    out = []
    for u in np.linspace(0.0, t[-1], n):
        i = min(int(np.searchsorted(t, u, side="right")) - 1, len(knots) - 2)
        h = t[i + 1] - t[i]
        x = (u - t[i]) / h
        h00, h10, h01, h11 = 2 * x**3 - 3 * x**2 + 1, x**3 - 2 * x**2 + x, -2 * x**3 + 3 * x**2, x**3 - x**2
        out.append(h00 * knots[i] + h10 * h * tangents[i] + h01 * knots[i + 1] + h11 * h * tangents[i + 1])
    return np.array(out)


def _densify(q: np.ndarray, k: int) -> np.ndarray:
    """``k`` - 1 extra configurations between each pair of neighbours (collision checks between waypoints)."""
    out = [q[0]]
    for a, b in zip(q[:-1], q[1:], strict=True):
        for t in np.arange(1, k + 1) / k:
            out.append((1 - t) * a + t * b)
    return np.array(out)


def plan_expert(env, seed: int, expert_seed: int | None = None) -> tuple[np.ndarray, PushInExpert]:
    """Reset ``env`` with ``seed`` and plan the expert's move without stepping: returns its (T, 6) absolute joint
    targets, one per env step (after them, hold the last), and the expert (route, timing in ``expert.style``).

    Raises :class:`PlanningError` if no path is found. The same seeds give the same targets as
    :func:`run_expert_episode`, so a benchmark can replay the expert's demonstration open loop in any env of that seed.
    """
    env.reset(seed=seed)
    expert = PushInExpert(env.unwrapped, seed=seed if expert_seed is None else expert_seed)
    expert.reset()
    return expert.targets.astype(np.float32).copy(), expert


def record_expert_actions(env, seed: int, expert_seed: int | None = None) -> np.ndarray:
    """The expert's (T, 6) joint targets for ``seed`` (``env`` is reset with it): :func:`plan_expert` without the
    expert object, for replaying the demonstration open loop."""
    return plan_expert(env, seed, expert_seed)[0]


def run_expert_episode(env, seed: int, expert_seed: int | None = None, max_steps: int | None = None):
    """Reset ``env`` (a gym.make'd IRIS env) with ``seed`` and run the expert to the end; returns (frames, info).

    ``frames`` is a list of (observation, action) pairs in the order a dataset stores them.
    """
    obs, info = env.reset(seed=seed)
    expert = PushInExpert(env.unwrapped, seed=seed if expert_seed is None else expert_seed)
    expert.reset()
    max_steps = max_steps or env.spec.max_episode_steps
    frames = []
    for _ in range(max_steps):
        action = expert.act(obs)
        frames.append((obs, action))
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return frames, obs, info, expert
