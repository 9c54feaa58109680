"""The IRIS model: robot MJCF, scene MJCFs, and light readers for its chain, limits and camera.

``iris.xml`` is the one place that states the geometry, joint limits, actuators and the wrist-camera mount; everything
else (kinematics, the simulator, the real robot's limits, the metrics) reads it from there. Nothing here imports
MuJoCo at module import: :func:`load_model` does so when called.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from lerobot_iris.description.mjcf import (
    CameraIntrinsics,
    KinematicChain,
    ModelFormatError,
    iris_chain,
    read_camera_intrinsics,
    read_chain,
    read_keyframe,
)
from lerobot_iris.description.paths import (
    DESCRIPTION_DIR,
    EE_SITE,
    JOINT_NAMES,
    MOTOR_NAMES,
    ROBOT_XML,
    SCENE_XML,
    WRIST_CAMERA,
)

if TYPE_CHECKING:
    import mujoco

__all__ = [
    "DESCRIPTION_DIR",
    "EE_SITE",
    "JOINT_NAMES",
    "MOTOR_NAMES",
    "ROBOT_XML",
    "SCENE_XML",
    "WRIST_CAMERA",
    "CameraIntrinsics",
    "KinematicChain",
    "ModelFormatError",
    "iris_chain",
    "load_model",
    "read_camera_intrinsics",
    "read_chain",
    "read_keyframe",
]


def load_model(path: Path | str = ROBOT_XML) -> mujoco.MjModel:
    """Compile an MJCF of this package (``ROBOT_XML`` by default, ``SCENE_XML`` for the set) into an ``MjModel``."""
    import mujoco

    return mujoco.MjModel.from_xml_path(str(path))
