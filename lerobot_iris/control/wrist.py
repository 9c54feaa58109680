"""The differential wrist: joint space (pitch = joint5, roll = joint6) <-> the two wrist motors' output angles.

Convention (iris_facts.md §3, without the reference's +π roll offset so that a calibrated arm at home reads zero):
    pitch = -(m5 - m6) / 2,  roll = -(m5 + m6) / 2      <=>      m5 = -pitch - roll,  m6 = pitch - roll
where m5, m6 are the calibrated output-shaft angles of motors 5 and 6. Joints 1-4 are their motors' angles. The MJCF
models the same coupling with two fixed tendons (description/iris.xml), and a test pins the two together.

Velocities map like positions. Torques map by virtual work: tau_joint = Mᵀ tau_motor.
"""

from __future__ import annotations

import numpy as np

WRIST_CONVENTION = "differential: m5 = -pitch - roll, m6 = pitch - roll (home reads 0)"

# m = JOINT_TO_MOTOR @ q
JOINT_TO_MOTOR = np.eye(6)
JOINT_TO_MOTOR[4:6, 4:6] = [[-1.0, -1.0], [1.0, -1.0]]
MOTOR_TO_JOINT = np.linalg.inv(JOINT_TO_MOTOR)


def joints_to_motors(q: np.ndarray) -> np.ndarray:
    """Joint positions or velocities (..., 6) to motor output angles or velocities (..., 6)."""
    return np.asarray(q, dtype=float) @ JOINT_TO_MOTOR.T


def motors_to_joints(m: np.ndarray) -> np.ndarray:
    """Motor output angles or velocities (..., 6) to joint positions or velocities (..., 6)."""
    return np.asarray(m, dtype=float) @ MOTOR_TO_JOINT.T


def motor_torques_to_joints(tau_motor: np.ndarray) -> np.ndarray:
    """Motor output torques (..., 6) to the generalised joint torques they produce (..., 6)."""
    return np.asarray(tau_motor, dtype=float) @ JOINT_TO_MOTOR


def joint_torques_to_motors(tau_joint: np.ndarray) -> np.ndarray:
    """Joint torques (..., 6) to the motor output torques that produce them (..., 6)."""
    return np.asarray(tau_joint, dtype=float) @ MOTOR_TO_JOINT
