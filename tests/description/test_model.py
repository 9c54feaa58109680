"""The MJCF states exactly the kinematic tree and joint parameters of iris_facts.md, and the scene is usable."""

import math

import mujoco
import numpy as np
import pytest

from lerobot_iris.description import (
    JOINT_NAMES,
    MOTOR_NAMES,
    ROBOT_XML,
    SCENE_XML,
    iris_chain,
    load_model,
    read_camera_intrinsics,
    read_keyframe,
)
from lerobot_iris.kinematics import IrisKinematics

# iris_facts.md §1: body (parent), pos, euler (deg), joint, limit (deg), damping, armature, frictionloss.
BODY_TABLE = {
    "shoulder": ("base", (0, 0, 0.2487), (0, 0, 0), "joint1", 170, 4.5),
    "arm_link1": ("shoulder", (0.0218, 0, 0.059), (0, 90, 180), "joint2", 170, 4.5),
    "elbow": ("arm_link1", (0.299774, 0, -0.0218), (0, 0, 0), "joint3", 150, 2.5),
    "arm_link2": ("elbow", (0.02, 0, 0), (0, 90, 0), "joint4", 180, 2.0),
    "wrist1": ("arm_link2", (0, 0, 0.315), (0, -90, 0), "joint5", 100, 2.0),
    "wrist2": ("wrist1", (0.042824, 0, 0), (0, 90, 180), "joint6", 360, 2.0),
}
MASSES = {"shoulder": 0.55, "arm_link1": 0.55, "elbow": 0.55, "arm_link2": 1.1, "wrist1": 0.02, "wrist2": 0.01}


def euler_to_quat(euler_deg):
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.radians(euler_deg), "xyz")
    return quat


@pytest.fixture(scope="module")
def robot():
    return load_model(ROBOT_XML)


@pytest.fixture(scope="module")
def scene():
    return load_model(SCENE_XML)


def test_body_tree_and_joint_parameters_match_the_facts(robot):
    for body, (parent, pos, euler, joint, limit_deg, damping) in BODY_TABLE.items():
        b = robot.body(body)
        assert robot.body(b.parentid[0]).name == parent
        np.testing.assert_allclose(b.pos, pos, atol=1e-12)
        q = euler_to_quat(euler)
        # q and -q are the same rotation.
        assert min(np.abs(b.quat - q).max(), np.abs(b.quat + q).max()) < 1e-12
        j = robot.joint(joint)
        assert j.bodyid[0] == b.id and j.type[0] == mujoco.mjtJoint.mjJNT_HINGE
        np.testing.assert_allclose(j.axis, (0, 0, 1))
        np.testing.assert_allclose(j.range, np.radians([-limit_deg, limit_deg]), atol=1e-12)
        assert robot.dof_damping[j.dofadr[0]] == pytest.approx(damping)
        assert robot.dof_armature[j.dofadr[0]] == pytest.approx(0.01)
        assert robot.dof_frictionloss[j.dofadr[0]] == pytest.approx(0.2)
        assert b.mass[0] == pytest.approx(MASSES[body])
    assert [robot.joint(i).name for i in range(robot.njnt)] == list(JOINT_NAMES)


def test_payload_and_moving_mass(robot):
    payload = robot.body_subtreemass[robot.body("ee_mount").id]
    assert payload == pytest.approx(1.5)
    assert robot.body_subtreemass[robot.body("shoulder").id] == pytest.approx(4.28)
    # Every centre of mass must lie on its link's geometry, not metres away (the reference's placeholder problem).
    for body in MASSES:
        assert np.linalg.norm(robot.body(body).ipos) < 0.2


def test_torque_actuators_in_output_units(robot):
    assert [robot.actuator(i).name for i in range(robot.nu)] == list(MOTOR_NAMES)
    for i in range(robot.nu):
        np.testing.assert_allclose(robot.actuator_ctrlrange[i], (-23.7, 23.7))
        assert robot.actuator_ctrllimited[i]


def test_wrist_motors_drive_the_differential(robot):
    """motor5/6 tendon lengths are the motor angles of iris_facts.md §3 (without the +pi offset)."""
    data = mujoco.MjData(robot)
    rng = np.random.default_rng(1)
    for _ in range(20):
        pitch, roll = rng.uniform(-1.5, 1.5, size=2)
        data.qpos[:] = 0
        data.qpos[4:6] = pitch, roll
        mujoco.mj_forward(robot, data)
        m5, m6 = data.actuator_length[4:6]
        assert m5 == pytest.approx(-pitch - roll)
        assert m6 == pytest.approx(pitch - roll)
        assert -0.5 * (m5 - m6) == pytest.approx(pitch)
        assert -0.5 * (m5 + m6) == pytest.approx(roll)


def test_keyframes_are_collision_free(scene):
    data = mujoco.MjData(scene)
    for key in ("home", "ready"):
        mujoco.mj_resetDataKeyframe(scene, data, scene.key(key).id)
        mujoco.mj_forward(scene, data)
        assert data.ncon == 0, (
            f"{key}: contacts {[(scene.geom(c.geom1).name, scene.geom(c.geom2).name) for c in data.contact]}"
        )
    np.testing.assert_allclose(read_keyframe("home"), np.zeros(6))


def test_visual_geoms_never_collide_and_collision_geoms_exist(robot):
    visual = [g for g in range(robot.ngeom) if robot.geom_group[g] == 2]
    collision = [g for g in range(robot.ngeom) if robot.geom_group[g] == 3]
    assert visual and collision
    assert all(robot.geom_contype[g] == 0 and robot.geom_conaffinity[g] == 0 for g in visual)
    assert all(robot.geom_contype[g] and robot.geom_conaffinity[g] for g in collision)
    bodies_with_collision = {robot.geom_bodyid[g] for g in collision}
    for body in ("base", "shoulder", "arm_link1", "elbow", "arm_link2", "wrist1", "d435"):
        assert robot.body(body).id in bodies_with_collision


def test_adjacent_links_are_excluded_from_contact(robot):
    pairs = {
        frozenset((robot.body(a).name, robot.body(b).name))
        for a, b in zip(robot.exclude_signature >> 16, robot.exclude_signature & 0xFFFF, strict=True)
    }
    chain = ["base", "shoulder", "arm_link1", "elbow", "arm_link2", "wrist1", "wrist2"]
    for a, b in zip(chain, chain[1:], strict=False):
        assert frozenset((a, b)) in pairs


def test_an_arm_driven_into_itself_does_collide(scene):
    """Exclusions are only between neighbours: folding the forearm onto the base is a detected contact."""
    data = mujoco.MjData(scene)
    data.qpos[:6] = np.radians([0, 120, 150, 0, 0, 0])
    mujoco.mj_forward(scene, data)
    names = {
        frozenset((scene.body(scene.geom_bodyid[c.geom1]).name, scene.body(scene.geom_bodyid[c.geom2]).name))
        for c in data.contact[: data.ncon]
    }
    assert names, "expected a self- or environment contact in a folded pose"


def test_wrist_camera_has_the_d435_colour_field_of_view(robot):
    intr = read_camera_intrinsics(224, 224)
    fov_x, fov_y = intr.fov_deg
    assert fov_x == pytest.approx(69.0, abs=0.01)
    assert fov_y == pytest.approx(42.0, abs=0.01)
    assert robot.cam_fovy[robot.camera("wrist").id] == pytest.approx(42.0, abs=0.01)


def test_wrist_camera_renders_the_cup_from_the_ready_pose(scene):
    data = mujoco.MjData(scene)
    mujoco.mj_resetDataKeyframe(scene, data, scene.key("ready").id)
    mujoco.mj_forward(scene, data)
    with mujoco.Renderer(scene, 224, 224) as renderer:
        renderer.update_scene(data, "wrist")
        image = renderer.render()
    assert image.shape == (224, 224, 3) and image.dtype == np.uint8
    assert image.std() > 20, "blank or uniform image"

    # The cup's centre projects into the central half of the image, and the pixels there are the cup's red.
    cup = data.site_xpos[scene.site("cup_center").id]
    transform = IrisKinematics().forward(data.qpos[:6], "camera")
    p_cam = transform[:3, :3].T @ (cup - transform[:3, 3])
    intr = read_camera_intrinsics(224, 224)
    u = intr.cx + intr.fx * p_cam[0] / -p_cam[2]
    v = intr.cy - intr.fy * p_cam[1] / -p_cam[2]
    assert p_cam[2] < 0  # in front of the camera
    assert 56 < u < 168 and 56 < v < 168
    r, g, b = image[int(v), int(u)].astype(int)
    assert r > 100 and r > 2 * g and r > 2 * b, f"pixel at the projected cup centre is {r, g, b}, not cup red"


def test_kinematic_chain_is_read_from_the_mjcf():
    chain = iris_chain()
    assert chain.joint_names == JOINT_NAMES
    np.testing.assert_allclose(np.degrees(chain.upper), [170, 170, 150, 180, 100, 360])
    assert {"ee", "wrist"} <= set(chain.frames)
    assert chain.cameras == frozenset({"wrist"})
    assert math.isclose(chain.joint_offsets[0][2, 3], 0.2487)
