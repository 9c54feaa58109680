"""Capsule-style collision checking of the arm against box obstacles, for the classical planner.

As iris_facts.md §9 describes the reference planner: points along each link segment (its ends and midpoint) must stay
``safety_radius`` (7.5 cm) away from every obstacle. Links are the segments between successive joint origins of the
kinematic chain, out to the end effector and the camera. Obstacles are boxes (table top, the obstacle box, the cup's
bounding box), each optionally turned about the vertical, and the floor. Vectorised over configurations: planners
check thousands at a time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SAFETY_RADIUS = 0.075  # m, "capsule checking with a 7.5 cm safety radius"


@dataclass(frozen=True)
class Box:
    """A box by centre and half extents (m), turned by ``yaw`` (rad) about the world z axis."""

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    name: str = "box"
    yaw: float = 0.0


class ArmCollisionChecker:
    def __init__(self, kinematics, obstacles: list[Box], safety_radius: float = SAFETY_RADIUS, floor_z: float = 0.0):
        self.kin = kinematics
        self.safety_radius = safety_radius
        self.floor_z = floor_z
        self.centers = np.array([b.center for b in obstacles], dtype=float).reshape(-1, 3)
        self.half_sizes = np.array([b.half_size for b in obstacles], dtype=float).reshape(-1, 3)
        # World -> box frame rotations (transposed yaw rotations), one per box.
        c, s = np.cos([b.yaw for b in obstacles]), np.sin([b.yaw for b in obstacles])
        self.to_box = np.zeros((len(obstacles), 3, 3))
        self.to_box[:, 0, 0], self.to_box[:, 0, 1], self.to_box[:, 1, 0], self.to_box[:, 1, 1] = c, s, -s, c
        self.to_box[:, 2, 2] = 1.0

    def check_points(self, q: np.ndarray) -> np.ndarray:
        """Check points (..., P, 3): the ends and midpoints of the moving links."""
        skeleton = self.kin.link_points(q)[..., 1:, :]  # from the joint2 axis outward: the base does not move
        mids = 0.5 * (skeleton[..., 1:, :] + skeleton[..., :-1, :])
        return np.concatenate([skeleton, mids], axis=-2)

    def clearance(self, q: np.ndarray) -> np.ndarray:
        """Smallest distance (...,) from any check point to any obstacle or the floor, m."""
        points = self.check_points(q)
        floor = points[..., 2] - self.floor_z
        best = floor.min(axis=-1)
        if len(self.centers):
            local = np.einsum("bij,...pbj->...pbi", self.to_box, points[..., None, :] - self.centers)
            offset = np.abs(local) - self.half_sizes  # (..., P, B, 3)
            outside = np.linalg.norm(np.maximum(offset, 0.0), axis=-1)
            inside = np.minimum(offset.max(axis=-1), 0.0)  # negative depth when a point is inside a box
            best = np.minimum(best, (outside + inside).min(axis=(-1, -2)))
        return best

    def valid(self, q: np.ndarray) -> np.ndarray:
        return self.clearance(q) >= self.safety_radius

    def edge_valid(self, q_from: np.ndarray, q_to: np.ndarray, checks: int = 8) -> bool:
        """The straight joint-space segment, checked at ``checks`` interpolations plus its end."""
        s = np.linspace(0.0, 1.0, checks + 1)[1:, None]
        return bool(np.all(self.valid(q_from + s * (q_to - q_from))))
