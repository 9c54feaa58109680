"""Forward kinematics, Jacobians and damped-least-squares inverse kinematics of IRIS, in NumPy.

One implementation for the real robot, the simulator, the planners and the metrics. It reads the chain from the
packaged MJCF (``description/iris.xml``) so there is no second copy of the geometry, and needs no physics engine.
Forward kinematics is vectorised over leading batch dimensions (planners check thousands of configurations).

Frames: ``"ee"`` is the end-effector mount (the ``ee`` site), ``"camera"`` the wrist camera in MuJoCo's camera
convention (x right, y up in the image, looking along -z). The IK follows iris_facts.md §4: e = [p* - p; rotation
error], Δq = Jᵀ(JJᵀ + λ²I)⁻¹e, clipped to the joint limits, with restarts from random configurations when a solve
stalls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_iris.description import EE_SITE, WRIST_CAMERA, KinematicChain, iris_chain

FRAMES = {"ee": EE_SITE, "camera": WRIST_CAMERA}


def _axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about a fixed unit axis by angles of any shape (Rodrigues)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    s = np.sin(angle)[..., None, None]
    c = np.cos(angle)[..., None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def rotation_error(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World-frame rotation vector (axis × angle) that turns ``current`` into ``target``: log(target · currentᵀ)."""
    r = target @ current.T
    cos_angle = np.clip((np.trace(r) - 1) / 2, -1.0, 1.0)
    angle = np.arccos(cos_angle)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-7:
        return 0.5 * v
    if np.pi - angle < 1e-4:
        # Near a half turn the antisymmetric part vanishes; take the axis from the symmetric part instead.
        b = (r + np.eye(3)) / 2
        axis = np.sqrt(np.clip(np.diag(b), 0, None))
        i = int(np.argmax(axis))
        axis = b[i] / np.sqrt(b[i, i])
        return angle * axis / np.linalg.norm(axis)
    return angle / (2 * np.sin(angle)) * v


def look_at_rotation(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """Camera-frame rotation (MuJoCo convention: looks along -z, image up is +y) at ``eye`` looking at ``target``.

    ``up`` (world +z by default) fixes the roll: the image's up direction is as close to it as the view allows.
    """
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, float)
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:
        raise ValueError("look_at_rotation: viewing direction is parallel to 'up'; the roll is undefined")
    right /= np.linalg.norm(right)
    image_up = np.cross(right, forward)
    return np.stack([right, image_up, -forward], axis=1)


def viewing_direction(rotation: np.ndarray) -> np.ndarray:
    """The unit vector a camera frame (MuJoCo convention) looks along."""
    return -rotation[..., :, 2]


@dataclass(frozen=True)
class _IKTarget:
    position: np.ndarray
    rotation: np.ndarray | None
    frame: str
    pointing_only: bool
    axis_sign: float  # -1 for a camera frame (it looks along -z), +1 otherwise


@dataclass(frozen=True)
class _IKSettings:
    damping: float
    step_size: float
    max_step: float
    max_iterations: int
    position_tolerance: float
    rotation_tolerance: float
    rotation_weight: float


@dataclass(frozen=True)
class IKResult:
    """The outcome of an IK solve. ``q`` is always within the joint limits; trust it only if ``converged``."""

    q: np.ndarray
    converged: bool
    position_error: float  # m
    rotation_error: float  # rad (viewing-direction error when solved with ``pointing_only``)
    iterations: int
    restarts: int


class IrisKinematics:
    """Forward kinematics, Jacobian and IK of a :class:`KinematicChain` (IRIS's by default)."""

    def __init__(self, chain: KinematicChain | None = None):
        self.chain = chain if chain is not None else iris_chain()
        self.n = len(self.chain.joint_names)
        self.lower = self.chain.lower.copy()
        self.upper = self.chain.upper.copy()

    # ----------------------------------------------------------------------------------------------- forward
    def joint_frames(self, q: np.ndarray) -> np.ndarray:
        """World transforms (..., n, 4, 4) of every joint's body frame at configuration(s) ``q`` (..., n)."""
        q = np.asarray(q, dtype=float)
        if q.shape[-1] != self.n:
            raise ValueError(f"expected joint vectors of length {self.n}, got shape {q.shape}")
        batch = q.shape[:-1]
        frames = np.empty((*batch, self.n, 4, 4))
        current = np.broadcast_to(np.eye(4), (*batch, 4, 4))
        for i in range(self.n):
            current = current @ self.chain.joint_offsets[i]
            turn = np.zeros((*batch, 4, 4))
            turn[..., :3, :3] = _axis_rotation(self.chain.axes[i], q[..., i])
            turn[..., 3, 3] = 1.0
            current = current @ turn
            frames[..., i, :, :] = current
        return frames

    def frame_offset(self, frame: str) -> np.ndarray:
        try:
            return self.chain.frames[FRAMES.get(frame, frame)]
        except KeyError:
            known = sorted(FRAMES) + sorted(self.chain.frames)
            raise ValueError(f"unknown frame {frame!r}; known frames: {known}") from None

    def forward(self, q: np.ndarray, frame: str = "ee") -> np.ndarray:
        """World transform (..., 4, 4) of ``frame`` ("ee", "camera" or any site/camera on the end effector)."""
        return self.joint_frames(q)[..., -1, :, :] @ self.frame_offset(frame)

    def position(self, q: np.ndarray, frame: str = "ee") -> np.ndarray:
        """World position (..., 3) of ``frame``."""
        return self.forward(q, frame)[..., :3, 3]

    def link_points(self, q: np.ndarray) -> np.ndarray:
        """Origins of the joint frames plus the end effector and camera, (..., n + 2, 3): the arm's skeleton."""
        frames = self.joint_frames(q)
        tip = frames[..., -1, :, :]
        extra = np.stack([(tip @ self.frame_offset(f))[..., :3, 3] for f in ("ee", "camera")], axis=-2)
        return np.concatenate([frames[..., :3, 3], extra], axis=-2)

    def jacobian(self, q: np.ndarray, frame: str = "ee") -> np.ndarray:
        """Geometric Jacobian (6, n) of ``frame`` at one configuration: rows 0-2 linear, 3-5 angular (world)."""
        frames = self.joint_frames(np.asarray(q, dtype=float).reshape(self.n))
        point = (frames[-1] @ self.frame_offset(frame))[:3, 3]
        axes = np.einsum("nij,nj->ni", frames[:, :3, :3], self.chain.axes)
        origins = frames[:, :3, 3]
        return np.vstack([np.cross(axes, point - origins).T, axes.T])

    # ----------------------------------------------------------------------------------------------- inverse
    def within_limits(self, q: np.ndarray, tol: float = 0.0) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def random_configuration(self, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
        return rng.uniform(self.lower + margin, self.upper - margin)

    def solve_ik(
        self,
        target_position: np.ndarray,
        target_rotation: np.ndarray | None = None,
        *,
        q0: np.ndarray | None = None,
        frame: str = "camera",
        pointing_only: bool = False,
        damping: float = 1e-2,
        step_size: float = 1.0,
        max_step: float = 0.3,
        max_iterations: int = 200,
        position_tolerance: float = 1e-4,
        rotation_tolerance: float = 1e-3,
        rotation_weight: float = 0.3,
        restarts: int = 16,
        rng: np.random.Generator | None = None,
    ) -> IKResult:
        """Damped-least-squares IK for ``frame`` to reach a position (and a rotation, unless ``None``).

        ``pointing_only`` constrains only the frame's viewing direction (-z for the camera, +z otherwise), leaving
        the roll about it free. ``rotation_weight`` (m/rad) trades rotation against position error inside the solve;
        convergence is judged on each tolerance separately. Joint limits are enforced by clipping every step. When a
        solve stalls, it restarts from a random configuration, up to ``restarts`` times; the best result is returned
        with ``converged=False`` if none meets the tolerances.
        """
        target_position = np.asarray(target_position, dtype=float).reshape(3)
        if target_rotation is not None:
            target_rotation = np.asarray(target_rotation, dtype=float).reshape(3, 3)
        if not np.all(np.isfinite(target_position)) or (
            target_rotation is not None and not np.all(np.isfinite(target_rotation))
        ):
            raise ValueError("solve_ik: target contains non-finite values")
        rng = rng if rng is not None else np.random.default_rng(0)
        q = np.clip(np.zeros(self.n) if q0 is None else np.asarray(q0, dtype=float), self.lower, self.upper)
        target = _IKTarget(
            target_position,
            target_rotation,
            frame,
            pointing_only,
            axis_sign=-1.0 if FRAMES.get(frame, frame) in self.chain.cameras else 1.0,
        )
        settings = _IKSettings(
            damping,
            step_size,
            max_step,
            max_iterations,
            position_tolerance,
            rotation_tolerance,
            rotation_weight,
        )

        best: IKResult | None = None
        total_iterations = 0
        for attempt in range(restarts + 1):
            if attempt > 0:
                q = self.random_configuration(rng, margin=0.1)
            result = self._solve_from(q, target, settings)
            total_iterations += result.iterations
            if best is None or _score(result, rotation_weight) < _score(best, rotation_weight):
                best = result
            if result.converged:
                break
        return IKResult(best.q, best.converged, best.position_error, best.rotation_error, total_iterations, attempt)

    def _errors(self, q, target: _IKTarget):
        transform = self.forward(q, target.frame)
        e_pos = target.position - transform[:3, 3]
        if target.rotation is None:
            return e_pos, np.zeros(3), None
        if target.pointing_only:
            current_axis = target.axis_sign * transform[:3, 2]
            target_axis = target.axis_sign * target.rotation[:, 2]
            cross = np.cross(current_axis, target_axis)
            sin_angle = np.linalg.norm(cross)
            angle = np.arctan2(sin_angle, float(current_axis @ target_axis))
            e_rot = cross * (angle / sin_angle) if sin_angle > 1e-12 else np.zeros(3)
            return e_pos, e_rot, current_axis
        return e_pos, rotation_error(transform[:3, :3], target.rotation), None

    def _solve_from(self, q: np.ndarray, target: _IKTarget, cfg: _IKSettings) -> IKResult:
        q = q.copy()
        iterations = 0
        for iterations in range(1, cfg.max_iterations + 1):
            e_pos, e_rot, current_axis = self._errors(q, target)
            pos_err, rot_err = float(np.linalg.norm(e_pos)), float(np.linalg.norm(e_rot))
            if pos_err <= cfg.position_tolerance and rot_err <= cfg.rotation_tolerance:
                return IKResult(q, True, pos_err, rot_err, iterations - 1, 0)
            jac = self.jacobian(q, target.frame)
            if target.rotation is not None:
                j_rot = jac[3:]
                if target.pointing_only:
                    # Rotation about the viewing axis does not change where the camera points: drop that component.
                    j_rot = j_rot - np.outer(current_axis, current_axis @ j_rot)
                j = np.vstack([jac[:3], cfg.rotation_weight * j_rot])
                e = np.concatenate([e_pos, cfg.rotation_weight * e_rot])
            else:
                j, e = jac[:3], e_pos
            # Damping fades as the error shrinks: robust far from the target, Gauss-Newton fast near it.
            dq = self._damped_step(j, e, q, cfg.damping * min(1.0, float(np.linalg.norm(e)) / 0.05) + 1e-5)
            dq *= cfg.step_size
            largest = np.max(np.abs(dq))
            if largest > cfg.max_step:
                dq *= cfg.max_step / largest
            q_next = np.clip(q + dq, self.lower, self.upper)
            if np.max(np.abs(q_next - q)) < 1e-10:
                break  # stuck against a limit or at a singular local minimum
            q = q_next
        e_pos, e_rot, _ = self._errors(q, target)
        pos_err, rot_err = float(np.linalg.norm(e_pos)), float(np.linalg.norm(e_rot))
        converged = pos_err <= cfg.position_tolerance and rot_err <= cfg.rotation_tolerance
        return IKResult(q, converged, pos_err, rot_err, iterations, 0)

    def _damped_step(self, j: np.ndarray, e: np.ndarray, q: np.ndarray, damping: float) -> np.ndarray:
        """Δq = Jᵀ(JJᵀ + λ²I)⁻¹e over the joints that are free to move that way.

        A joint resting on a limit whose step would push it further out is frozen (its column removed) and the step
        recomputed, so the other joints take up the motion instead of the solve stalling against the limit.
        """
        free = np.ones(self.n, dtype=bool)
        eye = damping**2 * np.eye(j.shape[0])
        for _ in range(self.n):
            jf = j * free
            dq = jf.T @ np.linalg.solve(jf @ jf.T + eye, e)
            blocked = free & (((q <= self.lower + 1e-9) & (dq < 0)) | ((q >= self.upper - 1e-9) & (dq > 0)))
            if not blocked.any():
                return dq
            free &= ~blocked
        return dq


def _score(result: IKResult, rotation_weight: float) -> float:
    return result.position_error + rotation_weight * result.rotation_error
