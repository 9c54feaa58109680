"""Forward kinematics against the DH table of iris_facts.md and MuJoCo; Jacobian; IK accuracy, limits, failure."""

import mujoco
import numpy as np
import pytest

from lerobot_iris.description import SCENE_XML, load_model
from lerobot_iris.kinematics import IrisKinematics, look_at_rotation, rotation_error, viewing_direction

# iris_facts.md §1: standard DH, A_i = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i); frame 6 = ee_mount.
DH = [
    (np.pi / 2, 0.3077, 0.0, np.pi / 2),
    (np.pi / 2, 0.0, 0.299774, 0.0),
    (np.pi / 2, 0.0, 0.0, np.pi / 2),
    (0.0, 0.335, 0.0, -np.pi / 2),
    (0.0, 0.0, 0.0, np.pi / 2),
    (np.pi / 2, 0.042824, 0.0, 0.0),
]


def dh_forward(q):
    transform = np.eye(4)
    for qi, (offset, d, a, alpha) in zip(q, DH, strict=True):
        th = qi + offset
        c, s, ca, sa = np.cos(th), np.sin(th), np.cos(alpha), np.sin(alpha)
        transform = transform @ np.array(
            [[c, -s * ca, s * sa, a * c], [s, c * ca, -c * sa, a * s], [0, sa, ca, d], [0, 0, 0, 1]]
        )
    return transform


@pytest.fixture(scope="module")
def kin():
    return IrisKinematics()


def workspace_configurations(kin, rng, n):
    """Random configurations in the part of the joint space where the camera is used (arm above the table)."""
    lo = np.array([-2.5, -1.5, -2.2, -2.5, -1.5, -3.0])
    return rng.uniform(lo, -lo, size=(n, kin.n))


def test_zero_pose_is_upright(kin):
    np.testing.assert_allclose(kin.position(np.zeros(6)), (0, 0, 0.985298), atol=1e-12)


def test_forward_kinematics_matches_the_dh_table(kin):
    rng = np.random.default_rng(0)
    q = rng.uniform(kin.lower, kin.upper, size=(500, 6))
    ours = kin.forward(q, "ee")  # batched
    for qi, transform in zip(q, ours, strict=True):
        reference = dh_forward(qi)
        assert np.abs(transform[:3, 3] - reference[:3, 3]).max() < 1e-9
        assert np.abs(transform[:3, :3] - reference[:3, :3]).max() < 1e-9


def test_forward_kinematics_matches_mujoco_for_ee_and_camera(kin):
    model = load_model(SCENE_XML)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    for q in rng.uniform(kin.lower, kin.upper, size=(100, 6)):
        data.qpos[:6] = q
        mujoco.mj_forward(model, data)
        ee = kin.forward(q, "ee")
        cam = kin.forward(q, "camera")
        np.testing.assert_allclose(ee[:3, 3], data.site_xpos[model.site("ee").id], atol=1e-9)
        np.testing.assert_allclose(cam[:3, 3], data.cam_xpos[model.camera("wrist").id], atol=1e-9)
        np.testing.assert_allclose(cam[:3, :3].ravel(), data.cam_xmat[model.camera("wrist").id], atol=1e-9)


def test_jacobian_matches_finite_differences(kin):
    rng = np.random.default_rng(2)
    eps = 1e-6
    for q in workspace_configurations(kin, rng, 20):
        for frame in ("ee", "camera"):
            jac = kin.jacobian(q, frame)
            base = kin.forward(q, frame)
            for i in range(6):
                dq = np.zeros(6)
                dq[i] = eps
                moved = kin.forward(q + dq, frame)
                np.testing.assert_allclose(jac[:3, i], (moved[:3, 3] - base[:3, 3]) / eps, atol=1e-5)
                np.testing.assert_allclose(jac[3:, i], rotation_error(base[:3, :3], moved[:3, :3]) / eps, atol=1e-5)


@pytest.mark.parametrize("frame", ["camera", "ee"])
def test_ik_recovers_random_reachable_poses(kin, frame):
    rng = np.random.default_rng(3)
    targets = workspace_configurations(kin, rng, 60)
    for q_true in targets:
        target = kin.forward(q_true, frame)
        result = kin.solve_ik(target[:3, 3], target[:3, :3], q0=np.zeros(6), frame=frame, rng=rng)
        assert result.converged, f"no solution for a reachable pose {q_true}: {result}"
        reached = kin.forward(result.q, frame)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-3
        assert np.degrees(np.linalg.norm(rotation_error(reached[:3, :3], target[:3, :3]))) < 0.5
        assert kin.within_limits(result.q)
        assert result.position_error < 1e-3


def test_ik_respects_joint_limits_when_the_nearest_solution_lies_beyond_them(kin):
    """Reaching behind the base wants joint1 past ±170°: the result stays within the limits."""
    rng = np.random.default_rng(4)
    for _ in range(10):
        q_true = workspace_configurations(kin, rng, 1)[0]
        target = kin.forward(q_true, "camera")
        q0 = np.clip(q_true + rng.normal(0, 0.8, size=6), kin.lower, kin.upper)
        q0[0] = kin.upper[0]
        result = kin.solve_ik(target[:3, 3], target[:3, :3], q0=q0, rng=rng)
        assert kin.within_limits(result.q)
        assert result.converged


def test_ik_reports_failure_on_unreachable_targets(kin):
    far = np.array([1.5, 0.0, 0.5])  # more than twice the arm's 0.68 m reach from the shoulder
    result = kin.solve_ik(far, None, q0=np.zeros(6), restarts=3)
    assert not result.converged
    assert result.position_error > 0.5
    assert kin.within_limits(result.q)

    # Just past the reach: the camera 0.80 m from the shoulder axis (the arm reaches about 0.72 m to the camera).
    just_out = np.array([0.0, 0.0, 0.3077 + 0.80])
    result = kin.solve_ik(just_out, None, q0=np.zeros(6), restarts=3)
    assert not result.converged
    assert result.position_error > 0.05


def test_ik_rejects_non_finite_targets(kin):
    with pytest.raises(ValueError, match="non-finite"):
        kin.solve_ik(np.array([np.nan, 0, 0.5]))


def test_pointing_only_ik_aims_the_camera_and_leaves_roll_free(kin):
    eye, subject = np.array([0.35, 0.1, 0.6]), np.array([0.65, 0.0, 0.35])
    rotation = look_at_rotation(eye, subject)
    result = kin.solve_ik(eye, rotation, q0=np.radians([-90, 15, -85, 0, -60, 0]), pointing_only=True)
    assert result.converged
    reached = kin.forward(result.q, "camera")
    direction = (subject - eye) / np.linalg.norm(subject - eye)
    assert np.degrees(np.arccos(np.clip(viewing_direction(reached[:3, :3]) @ direction, -1, 1))) < 0.1
    np.testing.assert_allclose(reached[:3, 3], eye, atol=1e-4)


def test_look_at_rotation_is_a_proper_camera_frame():
    rotation = look_at_rotation(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 1.0]))
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    np.testing.assert_allclose(viewing_direction(rotation), (1, 0, 0), atol=1e-12)
    np.testing.assert_allclose(rotation[:, 1], (0, 0, 1), atol=1e-12)  # image up is world up
    with pytest.raises(ValueError):
        look_at_rotation(np.zeros(3), np.array([0.0, 0.0, 1.0]))
