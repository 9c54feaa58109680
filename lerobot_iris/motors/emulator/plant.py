"""Mechanical plants the virtual motors drive, in OUTPUT-SHAFT units (rad, rad/s, N·m), stepped at 1 kHz.

- :class:`IndependentMotorsPlant`: each motor turns its own inertia with viscous damping, no coupling. The defaults
  (0.02 kg·m², 0.1 N·m·s/rad) are assumed, not measured: a light load, chosen so the IRIS gains (rotor kp 8 → output
  320 N·m/rad, kd ≤ 0.2 → ≤ 8 N·m·s/rad) are well damped and stable with explicit 1 ms steps (kd·dt/I < 2).
- :class:`ArmPlant`: the IRIS MuJoCo model from ``lerobot_iris.description``. Its actuators are in output units and
  the wrist tendons make ``actuator_length[i]`` motor i's output angle, so no wrist maths is needed here.
  mujoco is imported only when an ArmPlant is built.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

__all__ = ["ArmPlant", "IndependentMotorsPlant", "Plant", "make_plant"]


class Plant(Protocol):
    """What the emulator needs from a plant. Indices are motor indices 0..n-1 (not bus ids)."""

    dt: float
    n: int

    def step(self, torques: Sequence[float]) -> None: ...

    def motor_positions(self) -> list[float]: ...

    def motor_velocities(self) -> list[float]: ...

    def joint_positions(self) -> list[float]: ...

    def set_joint_positions(self, q: Sequence[float]) -> None: ...

    def lock(self, index: int, locked: bool) -> None: ...


class IndependentMotorsPlant:
    """n decoupled rotor+load inertias: I·ddq = tau − b·dq, semi-implicit Euler (damping implicit)."""

    def __init__(
        self,
        n: int = 6,
        inertia: float | Sequence[float] = 0.02,
        damping: float | Sequence[float] = 0.1,
        dt: float = 1e-3,
        initial_positions: Sequence[float] | None = None,
    ) -> None:
        self.n = n
        self.dt = dt
        self._inertia = _per_motor(inertia, n, "inertia")
        self._damping = _per_motor(damping, n, "damping")
        if any(i <= 0 for i in self._inertia):
            raise ValueError(f"inertias must be > 0, got {self._inertia}")
        self._q = [0.0] * n
        self._dq = [0.0] * n
        self._locked = [False] * n
        if initial_positions is not None:
            self.set_joint_positions(initial_positions)

    def step(self, torques: Sequence[float]) -> None:
        dt = self.dt
        q, dq = self._q, self._dq
        for i in range(self.n):
            if self._locked[i]:
                dq[i] = 0.0
                continue
            inertia = self._inertia[i]
            v = (dq[i] + dt * torques[i] / inertia) / (1.0 + dt * self._damping[i] / inertia)
            dq[i] = v
            q[i] += dt * v

    def motor_positions(self) -> list[float]:
        return list(self._q)

    def motor_velocities(self) -> list[float]:
        return list(self._dq)

    def joint_positions(self) -> list[float]:
        return list(self._q)

    def set_joint_positions(self, q: Sequence[float]) -> None:
        if len(q) != self.n:
            raise ValueError(f"expected {self.n} positions, got {len(q)}")
        self._q = [float(x) for x in q]
        self._dq = [0.0] * self.n

    def lock(self, index: int, locked: bool) -> None:
        self._locked[index] = locked
        if locked:
            self._dq[index] = 0.0


class ArmPlant:
    """The IRIS arm in MuJoCo: ``ctrl[i]`` is motor i's output torque, ``actuator_length[i]`` its output angle."""

    def __init__(self, model_path: str | Path | None = None, initial_positions: Sequence[float] | None = None) -> None:
        import mujoco  # lazy: importing the motors package must not pull in MuJoCo

        if model_path is None:
            from lerobot_iris.description import load_model

            self.model = load_model()
        else:
            self.model = mujoco.MjModel.from_xml_path(str(model_path))
        self._mujoco = mujoco
        self.data = mujoco.MjData(self.model)
        self.n = self.model.nu
        self.dt = float(self.model.opt.timestep)
        # Joints by name when the model follows the description's contract, else the first n hinge joints.
        try:
            from lerobot_iris.description import JOINT_NAMES
        except ImportError:
            JOINT_NAMES = tuple(f"joint{i + 1}" for i in range(6))
        self._qadr = [int(self.model.jnt_qposadr[self.model.joint(name).id]) for name in JOINT_NAMES]
        self._dofadr = [int(self.model.jnt_dofadr[self.model.joint(name).id]) for name in JOINT_NAMES]
        self._locked: set[int] = set()
        if initial_positions is not None:
            self.set_joint_positions(initial_positions)
        else:
            mujoco.mj_forward(self.model, self.data)

    def step(self, torques: Sequence[float]) -> None:
        self.data.ctrl[:] = torques
        self._mujoco.mj_step(self.model, self.data)

    def motor_positions(self) -> list[float]:
        return self.data.actuator_length.tolist()

    def motor_velocities(self) -> list[float]:
        return self.data.actuator_velocity.tolist()

    def joint_positions(self) -> list[float]:
        qpos = self.data.qpos
        return [float(qpos[a]) for a in self._qadr]

    def set_joint_positions(self, q: Sequence[float]) -> None:
        if len(q) != len(self._qadr):
            raise ValueError(f"expected {len(self._qadr)} joint positions, got {len(q)}")
        for a, x in zip(self._qadr, q, strict=True):
            self.data.qpos[a] = float(x)
        self.data.qvel[:] = 0.0
        self._mujoco.mj_forward(self.model, self.data)

    def lock(self, index: int, locked: bool) -> None:
        # A seized motor in a coupled arm cannot be frozen without constraint surgery; the emulator freezes its
        # report and its torque instead (see VirtualMotor.stuck), so nothing to do in the plant.
        if locked:
            self._locked.add(index)
        else:
            self._locked.discard(index)


def make_plant(name: str, n: int, initial_positions: Sequence[float] | None = None) -> Plant:
    """Build a plant by its CLI name: ``arm`` (MuJoCo IRIS model) or ``independent``."""
    if name == "independent":
        return IndependentMotorsPlant(n, initial_positions=initial_positions)
    if name == "arm":
        plant = ArmPlant(initial_positions=initial_positions)
        if plant.n != n:
            raise ValueError(f"the arm model has {plant.n} actuators, the emulator was asked for {n} motors")
        return plant
    raise ValueError(f"unknown plant {name!r}; expected 'arm' or 'independent'")


def _per_motor(x: float | Sequence[float], n: int, name: str) -> list[float]:
    if isinstance(x, int | float):
        return [float(x)] * n
    xs = [float(v) for v in x]
    if len(xs) != n:
        raise ValueError(f"{name} must be one value or {n} values, got {len(xs)}")
    return xs
