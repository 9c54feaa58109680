"""The methods the benchmark compares, behind one small interface: ``start(env, seed)`` once per trial (after the
env's reset), then ``act(observation) -> six joint targets`` every 30 Hz step.

- :class:`ExpertReplay` — the paper's "human replay" (teach and repeat): the scripted expert's demonstration for the
  trial's scene, recorded in the clean simulator (randomisation off), replayed open loop in the trial's env, which
  has the randomisation on, so it meets the same gap as a taught move replayed on the real arm.
- :class:`RRTStarMethod` — the classical planner: joint-space RRT* between the IK-solved start and goal
  configurations with the capsule clearance check, time-parameterised and executed open loop.
- :class:`PolicyMethod` — any LeRobot policy checkpoint (act_goal_cvae, its ablations, vanilla BC), closed loop, with
  the checkpoint's own processors, timed from observation to command.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from lerobot_iris.planning import ArmCollisionChecker, RRTStarParams, plan_rrt_star, time_parameterize


class OpenLoopMethod:
    """Plays a precomputed target sequence, then holds its last target."""

    name = "open_loop"
    closed_loop = False

    def __init__(self):
        self.targets: np.ndarray | None = None
        self.step = 0
        self.latencies: list[float] = []
        self.note = ""

    def act(self, observation) -> np.ndarray:
        target = self.targets[min(self.step, len(self.targets) - 1)]
        self.step += 1
        return target


class ExpertReplay(OpenLoopMethod):
    name = "expert_replay"

    def __init__(self, task: str, image_size: int):
        super().__init__()
        from lerobot_iris.envs.iris_env import IrisEnv

        # The demonstration is taught in the clean simulator; the trial's env has the randomisation (or not).
        self.teach_env = IrisEnv(
            task=task, randomize=False, render_mode=None, observation_width=image_size, observation_height=image_size
        )

    def start(self, env, seed: int) -> None:
        from lerobot_iris.envs.expert import record_expert_actions

        self.targets = record_expert_actions(self.teach_env, seed)
        self.step = 0

    def close(self) -> None:
        self.teach_env.close()


class RRTStarMethod(OpenLoopMethod):
    name = "rrt_star"

    def __init__(self, params: RRTStarParams | None = None, max_velocity: float = 0.55, fps: int = 30):
        super().__init__()
        self.params = params or RRTStarParams()
        self.max_velocity = max_velocity
        self.fps = fps

    def start(self, env, seed: int) -> None:
        base = env.unwrapped
        scenario = base.scenario
        checker = ArmCollisionChecker(base.kinematics, base.planner_obstacles())
        t0 = time.perf_counter()
        result = plan_rrt_star(
            scenario.start_q,
            scenario.goal_q,
            checker,
            base.kinematics.lower,
            base.kinematics.upper,
            np.random.default_rng(seed),
            self.params,
        )
        self.planning_time = time.perf_counter() - t0
        if result.success:
            self.targets = time_parameterize(result.path, self.fps, self.max_velocity)
            self.note = f"planned in {self.planning_time:.1f} s, {result.samples} samples"
        else:
            self.targets = np.asarray(scenario.start_q, dtype=float)[None]  # no plan: the arm stays where it is
            self.note = f"planning failed: {result.reason}"
        self.step = 0

    def close(self) -> None:
        pass


class PolicyMethod:
    """A LeRobot policy checkpoint, closed loop through its saved processors."""

    closed_loop = True

    def __init__(
        self,
        name: str,
        checkpoint: str | Path,
        device: str = "cpu",
        lookahead: int | None = None,
        replan_every: int | None = None,
    ):
        """``lookahead`` and ``replan_every`` replace the checkpoint's deployment settings of those names (policies
        that have them; None: keep the checkpoint's)."""
        from lerobot_iris.policies.loading import load_policy_and_processors

        self.name = name
        self.checkpoint = Path(checkpoint)
        self.policy, self.preprocessor, self.postprocessor = load_policy_and_processors(self.checkpoint, device)
        config = self.policy.config
        for setting, value in (("lookahead", lookahead), ("replan_every", replan_every)):
            if value is not None and hasattr(config, setting):
                setattr(config, setting, value)
                config.validate_deployment()  # an assignment skips the config's own checks
        self.latencies: list[float] = []
        self.note = ""
        self.task = ""

    def start(self, env, seed: int) -> None:
        self.policy.reset()
        self.latencies = []
        self.task = env.unwrapped.task_description

    def act(self, observation) -> np.ndarray:
        import torch
        from lerobot.envs.utils import preprocess_observation

        t0 = time.perf_counter()
        batch = preprocess_observation(observation)
        batch["task"] = [self.task]
        batch = self.preprocessor(batch)
        with torch.inference_mode():
            action = self.policy.select_action(batch)
        action = self.postprocessor(action)
        target = action.squeeze(0).cpu().numpy().astype(float)
        # The inference latency: steps on which a policy that plans every n-th frame only repeated its last command
        # are not inference steps (they would make the median the cost of a copy).
        if getattr(self.policy, "planned_last_step", True):
            self.latencies.append(time.perf_counter() - t0)
        return target

    def close(self) -> None:
        pass
