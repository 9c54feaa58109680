"""Read the IRIS kinematic chain, joint limits and keyframes straight from the MJCF, without importing MuJoCo.

The MJCF in this folder is the one statement of the robot's geometry. The real robot's driver, the planners and the
metrics need forward kinematics and joint limits but not a physics engine, so this module parses the few MJCF
constructs the IRIS model uses (body ``pos``/``euler``/``quat``, hinge joints, ``<default>`` classes, fixed child
bodies, sites and cameras) with ElementTree. Anything else in the chain is rejected loudly rather than misread.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_iris.description.paths import JOINT_NAMES, ROBOT_XML, WRIST_CAMERA


class ModelFormatError(ValueError):
    """The MJCF uses a construct this reader does not understand, or lacks something IRIS needs."""


@dataclass(frozen=True)
class KinematicChain:
    """A serial chain of hinge joints, each at the origin of its body.

    ``joint_offsets[i]`` is the fixed transform from joint i-1's body frame (world for i = 0) to joint i's body frame
    at q_i = 0; the joint then turns that frame about ``axes[i]`` (a unit vector in the body frame). ``frames`` holds
    fixed transforms from the last joint's body frame to named frames on the end effector.
    """

    joint_names: tuple[str, ...]
    joint_offsets: np.ndarray  # (n, 4, 4)
    axes: np.ndarray  # (n, 3)
    lower: np.ndarray  # (n,) rad
    upper: np.ndarray  # (n,) rad
    frames: dict[str, np.ndarray]  # name -> (4, 4) relative to the last joint's body
    cameras: frozenset[str]  # the names in ``frames`` that are cameras (they look along their -z)


def euler_xyz_to_matrix(angles_rad: np.ndarray) -> np.ndarray:
    """Intrinsic x-y-z Euler angles (MuJoCo's default ``eulerseq="xyz"``) to a rotation matrix."""
    a, b, c = angles_rad
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rx @ ry @ rz


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """A (w, x, y, z) quaternion, as MJCF writes it, to a rotation matrix."""
    w, x, y, z = quat / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _floats(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split()])


class _MjcfReader:
    def __init__(self, path: Path):
        self.path = Path(path)
        self.root = ET.parse(self.path).getroot()
        compiler = self.root.find("compiler")
        compiler = compiler.attrib if compiler is not None else {}
        self.degrees = compiler.get("angle", "degree") == "degree"
        if compiler.get("eulerseq", "xyz") != "xyz":
            raise ModelFormatError(f"{self.path}: eulerseq {compiler['eulerseq']!r} unsupported, expected 'xyz'")
        self.defaults = self._read_defaults()

    def _angle(self, value: float) -> float:
        return math.radians(value) if self.degrees else value

    def _read_defaults(self) -> dict[str, dict[str, dict[str, str]]]:
        """Class name -> element tag -> attributes, with nested classes inheriting from their parents."""
        resolved: dict[str, dict[str, dict[str, str]]] = {}

        def visit(node: ET.Element, inherited: dict[str, dict[str, str]]):
            name = node.get("class", "main")
            own = {tag: dict(attrs) for tag, attrs in inherited.items()}
            for child in node:
                if child.tag != "default":
                    own.setdefault(child.tag, {}).update(child.attrib)
            resolved[name] = own
            for child in node:
                if child.tag == "default":
                    visit(child, own)

        top = self.root.find("default")
        if top is not None:
            visit(top, {})
        return resolved

    def attr(self, element: ET.Element, name: str, cls: str) -> str | None:
        if name in element.attrib:
            return element.attrib[name]
        cls = element.get("class", cls)
        return self.defaults.get(cls, {}).get(element.tag, {}).get(name)

    def local_transform(self, element: ET.Element) -> np.ndarray:
        unsupported = {"axisangle", "xyaxes", "zaxis"} & set(element.attrib)
        if unsupported:
            raise ModelFormatError(f"{self.path}: <{element.tag} name={element.get('name')!r}> uses {unsupported}")
        transform = np.eye(4)
        if "pos" in element.attrib:
            transform[:3, 3] = _floats(element.attrib["pos"])
        if "euler" in element.attrib:
            transform[:3, :3] = euler_xyz_to_matrix(np.array([self._angle(v) for v in _floats(element.get("euler"))]))
        elif "quat" in element.attrib:
            transform[:3, :3] = quat_to_matrix(_floats(element.attrib["quat"]))
        return transform


def read_chain(path: Path = ROBOT_XML, joint_names: tuple[str, ...] = JOINT_NAMES) -> KinematicChain:
    """Walk the body tree from the world to the last joint, collecting fixed offsets, axes and limits."""
    reader = _MjcfReader(path)
    worldbody = reader.root.find("worldbody")
    if worldbody is None:
        raise ModelFormatError(f"{path}: no <worldbody>")

    offsets, axes, lower, upper = [], [], [], []
    pending = np.eye(4)  # fixed transforms accumulated since the last joint
    body, cls = worldbody, "main"
    found: list[str] = []
    while len(found) < len(joint_names):
        children = body.findall("body")
        if len(children) != 1:
            raise ModelFormatError(f"{path}: expected one child body on the way to {joint_names[len(found)]!r}")
        body = children[0]
        cls = body.get("childclass", cls)
        pending = pending @ reader.local_transform(body)
        joints = body.findall("joint")
        if not joints:
            continue
        if len(joints) > 1:
            raise ModelFormatError(f"{path}: body {body.get('name')!r} has {len(joints)} joints, expected one")
        joint = joints[0]
        name = joint.get("name")
        if name != joint_names[len(found)]:
            raise ModelFormatError(f"{path}: found joint {name!r}, expected {joint_names[len(found)]!r}")
        if (reader.attr(joint, "type", cls) or "hinge") != "hinge" or "pos" in joint.attrib:
            raise ModelFormatError(f"{path}: joint {name!r} must be a hinge at its body's origin")
        axis = _floats(reader.attr(joint, "axis", cls) or "0 0 1")
        limits = reader.attr(joint, "range", cls)
        if limits is None:
            raise ModelFormatError(f"{path}: joint {name!r} has no range; IRIS joints are all limited")
        lo, hi = (reader._angle(v) for v in _floats(limits))
        offsets.append(pending)
        axes.append(axis / np.linalg.norm(axis))
        lower.append(lo)
        upper.append(hi)
        found.append(name)
        pending = np.eye(4)

    frames: dict[str, np.ndarray] = {}
    cameras: set[str] = set()

    def collect(node: ET.Element, transform: np.ndarray):
        for site in node.findall("site"):
            frames[site.get("name")] = transform @ reader.local_transform(site)
        for camera in node.findall("camera"):
            frames[camera.get("name")] = transform @ reader.local_transform(camera)
            cameras.add(camera.get("name"))
        for child in node.findall("body"):
            if child.findall("joint") or child.findall("freejoint"):
                raise ModelFormatError(f"{path}: body {child.get('name')!r} past the last joint must be fixed")
            collect(child, transform @ reader.local_transform(child))

    collect(body, np.eye(4))
    if WRIST_CAMERA not in frames:
        raise ModelFormatError(f"{path}: no camera {WRIST_CAMERA!r} on the end effector")
    return KinematicChain(
        joint_names=tuple(found),
        joint_offsets=np.stack(offsets),
        axes=np.stack(axes),
        lower=np.array(lower),
        upper=np.array(upper),
        frames=frames,
        cameras=frozenset(cameras),
    )


@functools.cache
def iris_chain() -> KinematicChain:
    """The IRIS chain from the packaged model, parsed once per process."""
    return read_chain(ROBOT_XML)


def read_keyframe(name: str, path: Path = ROBOT_XML) -> np.ndarray:
    """The ``qpos`` of a named keyframe, e.g. ``home`` or ``ready``."""
    root = ET.parse(path).getroot()
    for key in root.iter("key"):
        if key.get("name") == name:
            return _floats(key.get("qpos"))
    raise KeyError(f"{path}: no keyframe named {name!r}")


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of a square-pixel render in OpenCV convention (u right, v down, pixels)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def fov_deg(self) -> tuple[float, float]:
        return (
            math.degrees(2 * math.atan(self.width / 2 / self.fx)),
            math.degrees(2 * math.atan(self.height / 2 / self.fy)),
        )


def read_camera_intrinsics(
    width: int, height: int, camera: str = WRIST_CAMERA, path: Path = ROBOT_XML
) -> CameraIntrinsics:
    """Intrinsics of an MJCF camera given by ``focal`` and ``sensorsize``, for a render of ``width`` x ``height``."""
    root = ET.parse(path).getroot()
    for element in root.iter("camera"):
        if element.get("name") == camera:
            if "sensorsize" not in element.attrib:
                raise ModelFormatError(f"{path}: camera {camera!r} has no sensorsize; its frustum is not stated")
            focal = _floats(element.get("focal", "1 1"))
            sensor = _floats(element.get("sensorsize"))
            fx = width * focal[0] / sensor[0]
            fy = height * focal[1] / sensor[1]
            return CameraIntrinsics(width, height, fx, fy, width / 2, height / 2)
    raise KeyError(f"{path}: no camera named {camera!r}")
