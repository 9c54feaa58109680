"""LeRobot registration of the IRIS simulator: ``lerobot-eval --env.type=iris --env.task=push_in``.

Importing this module registers the ``iris`` ``EnvConfig`` choice and the gymnasium ids ``iris/push_in`` and
``iris/push_in_obstacle``. It must stay free of MuJoCo (LeRobot's plugin discovery imports it in every CLI); the env
class is named by its entry-point string and imported by ``gym.make``. AsyncVectorEnv workers unpickle the config,
which re-imports this module and so re-registers the ids in the worker.

Features match the real robot's dataset keys (``observation.state`` = the joint features of
``lerobot_iris.features.STATE_NAMES``, plus the torques with ``observe_torque`` as on the robot,
``observation.images.wrist``) plus the goal image the env renders at reset (``observation.images.goal``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_iris.envs.tasks import TASKS
from lerobot_iris.features import ACTION_NAMES, OBS_GOAL_IMAGE, OBS_WRIST_IMAGE, STATE_NAMES, TORQUE_KEYS

GYM_NAMESPACE = "iris"
ENTRY_POINT = "lerobot_iris.envs.iris_env:IrisEnv"
DEFAULT_EPISODE_LENGTH = 450  # 15 s at 30 fps; the expert's moves take 2-12 s, then the arm settles
STATE_DIM = len(STATE_NAMES)  # joint1..6 .pos then .vel, as the real robot reports them (+ .torque with observe_torque)
ACTION_DIM = len(ACTION_NAMES)  # joint1..6 .pos, absolute targets


def gym_id(task: str) -> str:
    return f"{GYM_NAMESPACE}/{task}"


def register_envs() -> None:
    for task in TASKS:
        if gym_id(task) not in gym.registry:
            gym.register(
                id=gym_id(task),
                entry_point=ENTRY_POINT,
                max_episode_steps=DEFAULT_EPISODE_LENGTH,
                kwargs={"task": task},
            )


register_envs()


@EnvConfig.register_subclass("iris")
@dataclass
class IrisEnvConfig(EnvConfig):
    """The IRIS push-in shot tasks in MuJoCo. ``randomize`` (off by default, for evaluation) turns on the sensor,
    actuation, dynamics, lighting and colour randomisation described in ``lerobot_iris.envs.iris_env``."""

    task: str | None = "push_in"
    fps: int = 30
    episode_length: int = DEFAULT_EPISODE_LENGTH
    observation_height: int = 224
    observation_width: int = 224
    randomize: bool = False
    observe_torque: bool = False  # as IrisConfig.observe_torque: add jointN.torque to observation.state
    render_mode: str = "rgb_array"
    render_camera: str = "overview"  # or "wrist"
    visualization_width: int = 480
    visualization_height: int = 360
    features: dict[str, PolicyFeature] = field(
        default_factory=lambda: {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,)),
        }
    )
    features_map: dict[str, str] = field(
        default_factory=lambda: {
            ACTION: ACTION,
            "agent_pos": OBS_STATE,
            "pixels/wrist": OBS_WRIST_IMAGE,
            "pixels/goal": OBS_GOAL_IMAGE,
        }
    )

    def __post_init__(self):
        if self.task not in TASKS:
            raise ValueError(f"env.task must be one of {TASKS}, got {self.task!r}")
        if self.fps != 30:
            raise ValueError(f"the IRIS env runs at 30 fps (its camera rate), got fps={self.fps}")
        self.features["agent_pos"] = PolicyFeature(
            type=FeatureType.STATE, shape=(STATE_DIM + (len(TORQUE_KEYS) if self.observe_torque else 0),)
        )
        shape = (self.observation_height, self.observation_width, 3)
        self.features["pixels/wrist"] = PolicyFeature(type=FeatureType.VISUAL, shape=shape)
        self.features["pixels/goal"] = PolicyFeature(type=FeatureType.VISUAL, shape=shape)

    @property
    def package_name(self) -> str:
        return "lerobot_iris.envs.configs"  # importing it registers the gym ids

    @property
    def gym_id(self) -> str:
        return gym_id(self.task)

    @property
    def gym_kwargs(self) -> dict:
        return {
            "observation_height": self.observation_height,
            "observation_width": self.observation_width,
            "randomize": self.randomize,
            "observe_torque": self.observe_torque,
            "render_mode": self.render_mode,
            "render_camera": self.render_camera,
            "visualization_width": self.visualization_width,
            "visualization_height": self.visualization_height,
            "max_episode_steps": self.episode_length,
        }
