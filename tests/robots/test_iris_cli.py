"""The stock LeRobot CLIs against the emulator, end to end, as a user runs them (no ``--discover_packages_path``).

Every CLI runs in its own process, as installed. The motors are an emulator on a pty: the ``iris-emulator`` CLI for
calibration, and an in-process emulator (served on a pty symlink) for the rest, so that this test can move the joints
"by hand" while a demonstration is recorded, and compare the arm's true motion with the dataset on replay.

Chain: calibrate -> teleoperate -> record (kinesthetic, with a camera) -> replay -> train (stock ACT, 2 steps) ->
rollout. The tests share one LeRobot home and run in file order.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ENCODER_OFFSETS, GEAR, CommandRecorder

from lerobot_iris.control import IrisCalibration, motors_to_joints
from lerobot_iris.motors.emulator import EmulatorConfig, MotorEmulator

pytestmark = pytest.mark.slow

BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parents[2]
ROBOT_ID = "t"
REPO_ID = "local/iris_test"
FPS = 30
UPSAMPLE = 10  # path points per recorded frame, when a replay is compared with its take's path
# A replay ends where disconnect() holds the controller's setpoint, which trails the take's last command by the command
# and shaping lag (about 0.1 s here, more on a loaded machine): at most this much of the take's end is left out.
HELD_WITHIN_S = 0.5


def _env(home: Path) -> dict[str, str]:
    return {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl", "HF_LEROBOT_HOME": str(home), "WANDB_MODE": "off"}


def run_cli(name: str, *args: str, home: Path, timeout: float = 240, stdin: str | None = None):
    proc = subprocess.run(
        [str(BIN / name), *args],
        input=stdin,
        capture_output=True,
        text=True,
        env=_env(home),
        timeout=timeout,
        cwd=home,
    )
    if proc.returncode != 0:
        pytest.fail(
            f"{name} exited {proc.returncode}\n--- stdout\n{proc.stdout[-4000:]}\n--- stderr\n{proc.stderr[-6000:]}"
        )
    return proc


def robot_args(port: str, cameras: str | None = None) -> list[str]:
    args = ["--robot.type=iris", f"--robot.port={port}", f"--robot.id={ROBOT_ID}"]
    if cameras:
        args.append(f"--robot.cameras={cameras}")
    return args


# --------------------------------------------------------------------------------------------- calibrate (CLI emu)
def test_lerobot_calibrate_against_the_emulator_cli(tmp_path):
    link = tmp_path / "iris-bus"
    offsets = ",".join(str(v) for v in ENCODER_OFFSETS)
    emu = subprocess.Popen(
        [str(BIN / "iris-emulator"), "--link", str(link), "--plant", "independent", "--encoder-offsets", offsets],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(tmp_path),
    )
    try:
        ready, _, _ = select.select([emu.stdout], [], [], 60)
        assert ready, f"iris-emulator printed nothing: {emu.stderr.read() if emu.poll() is not None else ''}"
        assert "iris-emulator ready" in emu.stdout.readline()
        proc = run_cli("lerobot-calibrate", *robot_args(str(link)), home=tmp_path, stdin="\n")
        assert "place the arm fully upright" in proc.stdout + proc.stderr
        path = tmp_path / "calibration" / "robots" / "iris" / f"{ROBOT_ID}.json"
        calibration = IrisCalibration.load(path)
        np.testing.assert_allclose(calibration.offsets, np.array(ENCODER_OFFSETS) / GEAR, atol=1e-3)
    finally:
        emu.send_signal(signal.SIGTERM)
        assert emu.wait(timeout=30) == 0
    assert not link.exists()


# ------------------------------------------------------------------------------------ the chain (in-process emu)
class Session:
    def __init__(self, root: Path):
        self.home = root / "home"
        self.home.mkdir()
        self.link = str(root / "iris-bus")
        self.dataset_root = root / "dataset"
        self.video = root / "wrist.avi"
        self.train_dir = root / "train"
        self.emu = MotorEmulator(EmulatorConfig(plant="independent", encoder_offsets=ENCODER_OFFSETS, link=self.link))
        self.emu.start()
        self.rec = CommandRecorder(self.emu)
        # Homed at the emulator's zero pose, as lerobot-calibrate would (tested above).
        raw_home = np.array(ENCODER_OFFSETS) / GEAR
        self.calibration = IrisCalibration.from_home_reading(raw_home, GEAR)
        self.calibration.save(self.home / "calibration" / "robots" / "iris" / f"{ROBOT_ID}.json")
        _write_video(self.video)
        self.cameras = (
            f"{{wrist: {{type: iris_pattern, video_path: {self.video}, width: 640, height: 480, fps: {FPS}}}}}"
        )

    def joints(self) -> np.ndarray:
        return motors_to_joints(np.array(self.emu.true_motor_positions()))

    def set_joints(self, q) -> None:
        from lerobot_iris.control import joints_to_motors

        self.emu.set_joint_positions(joints_to_motors(np.asarray(q, dtype=float)))


def _write_video(path: Path, frames: int = 45) -> None:
    """An MJPG .avi the camera loops: a bright square that moves across a dark frame."""
    import cv2

    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (640, 480))
    for i in range(frames):
        frame = np.full((480, 640, 3), 30, np.uint8)
        x = 40 + i * 12
        frame[200:280, x : x + 80] = (40, 200, 255)
        writer.write(frame)
    writer.release()
    assert path.stat().st_size > 0


# The demonstrator's hand: a slow sway (peak 0.19 rad/s, well below the ramp limits, so the arm can replay it). Slow,
# so that a stall of a loaded machine costs the replay little: any 4 s take of it still moves every joint by 0.69 of
# its amplitude or more.
AMPLITUDE = np.array([0.30, 0.20, -0.25, 0.30, 0.20, -0.30])
PERIOD_S = 10.0


def demonstration(t: float) -> np.ndarray:
    return AMPLITUDE * np.sin(2 * np.pi * t / PERIOD_S)


class Hand(threading.Thread):
    """Moves the emulator's joints along :func:`demonstration` at 100 Hz, as a hand guiding the limp arm."""

    def __init__(self, session: Session):
        super().__init__(daemon=True)
        self.session, self.stop = session, threading.Event()

    def run(self):
        t0 = time.perf_counter()
        while not self.stop.wait(0.01):
            self.session.set_joints(demonstration(time.perf_counter() - t0))


class Sampler(threading.Thread):
    """Records the emulator's true joint positions at 200 Hz."""

    def __init__(self, session: Session):
        super().__init__(daemon=True)
        self.session, self.stop, self.samples = session, threading.Event(), []

    def run(self):
        while not self.stop.wait(0.005):
            self.samples.append((time.perf_counter(), self.session.joints()))


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    s = Session(tmp_path_factory.mktemp("iris-cli"))
    yield s
    s.emu.stop()
    assert s.emu.error is None


def test_lerobot_teleoperate_kinesthetic(session):
    hand = Hand(session)
    t0 = time.perf_counter()
    hand.start()
    try:
        run_cli(
            "lerobot-teleoperate",
            *robot_args(session.link),
            "--teleop.type=iris_kinesthetic",
            f"--teleop.port={session.link}",
            "--teleop_time_s=2",
            f"--fps={FPS}",
            "--display_data=false",
            home=session.home,
        )
    finally:
        hand.stop.set()
        hand.join()
    cycles = session.rec.since(t0)
    assert len(cycles) > 200, "the robot's control thread did not run"
    # Hand-guided throughout: the arm was never driven, and was left passive.
    assert not any(c.stiff for c in cycles)
    assert not np.any(cycles[-1].kp_rotor) and not np.any(cycles[-1].kd_rotor)


def test_lerobot_record_kinesthetic_with_a_camera(session):
    hand = Hand(session)
    hand.start()
    try:
        run_cli(
            "lerobot-record",
            *robot_args(session.link, session.cameras),
            "--teleop.type=iris_kinesthetic",
            f"--teleop.port={session.link}",
            f"--dataset.repo_id={REPO_ID}",
            f"--dataset.root={session.dataset_root}",
            "--dataset.num_episodes=1",
            "--dataset.episode_time_s=4",
            "--dataset.reset_time_s=0",
            f"--dataset.fps={FPS}",
            "--dataset.push_to_hub=false",
            "--dataset.video=false",
            "--dataset.single_task=push in",
            "--display_data=false",
            "--play_sounds=false",
            home=session.home,
        )
    finally:
        hand.stop.set()
        hand.join()
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(REPO_ID, root=session.dataset_root)
    assert ds.meta.total_episodes == 1 and 90 <= ds.num_frames <= 125, ds.num_frames
    assert ds.features["action"]["names"] == [f"joint{i}.pos" for i in range(1, 7)]
    assert ds.features["observation.state"]["shape"] == (12,)
    assert ds.features["observation.state"]["names"][6] == "joint1.vel"
    assert tuple(ds.features["observation.images.wrist"]["shape"]) == (224, 224, 3)
    frame = ds[10]
    assert frame["observation.images.wrist"].shape == (3, 224, 224) and frame["task"] == "push in"
    actions = np.stack([ds[i]["action"].numpy() for i in range(ds.num_frames)])
    states = np.stack([ds[i]["observation.state"].numpy()[:6] for i in range(ds.num_frames)])
    # The action is the taught path: within the hand's sway, and it moved on every joint.
    assert np.all(np.abs(actions) <= np.abs(AMPLITUDE) + 0.01)
    assert np.all(np.ptp(actions, axis=0) > 0.5 * np.abs(AMPLITUDE))
    # Action and state are the measured joints read twice in one loop iteration: they differ by what the hand moved
    # the arm in between. At the hand's top speed that difference is the time between the two reads, which is a few
    # milliseconds, and up to a few hundred when a loaded machine stalls the loop.
    read_gap_s = np.abs(actions - states) / (np.abs(AMPLITUDE) * 2 * np.pi / PERIOD_S)
    assert np.median(read_gap_s) < 0.02 and read_gap_s.max() < 0.3, (np.median(read_gap_s), read_gap_s.max())
    session.recorded = actions


def test_lerobot_replay_follows_the_recorded_joints(session):
    actions = getattr(session, "recorded", None)
    if actions is None:
        pytest.fail("no recorded dataset: test_lerobot_record_kinesthetic_with_a_camera must run (and pass) first")
    session.set_joints(actions[0])  # the operator puts the arm where the take starts
    sampler = Sampler(session)
    t0 = time.perf_counter()
    sampler.start()
    try:
        run_cli(
            "lerobot-replay",
            *robot_args(session.link),
            f"--dataset.repo_id={REPO_ID}",
            f"--dataset.root={session.dataset_root}",
            "--dataset.episode=0",
            f"--dataset.fps={FPS}",
            "--play_sounds=false",
            home=session.home,
        )
    finally:
        sampler.stop.set()
        sampler.join()
    stiff = [c for c in session.rec.since(t0) if c.stiff]
    assert stiff, "replay never drove the arm"
    t_start = stiff[0].t
    times = np.array([t for t, _ in sampler.samples]) - t_start
    truth = np.array([q for _, q in sampler.samples])
    duration = (len(actions) - 1) / FPS
    keep = (times >= 0) & (times <= duration)
    error = tracking_error(times[keep], truth[keep], actions)
    session.replay_error = error
    print(f"replay tracking error: {error}")
    # The path, judged without its timing (a loaded machine delays and stretches a replay). disconnect() stops the arm
    # where the controller's shaped setpoint is (it holds it 0.3 s, then releases through damping only), and that
    # setpoint trails the take's last command by the command and shaping lag: a replay ends on the path, a little short
    # of its end. So: the held pose lies on the take's last HELD_WITHIN_S, and while the robot drove the arm (from its
    # first stiff command to its last, the end of the hold) the arm stayed on the path and went all along it up to
    # there.
    path = recorded_path(actions)
    held = stiff[-1].joints(session.calibration)
    tail = len(path) - 1 - int(HELD_WITHIN_S * FPS * UPSAMPLE)
    held_to_tail = np.abs(path[tail:] - held).max(axis=1)
    held_at = tail + int(held_to_tail.argmin())
    held_off_path = float(held_to_tail.min())
    short_of_end_s = (len(path) - 1 - held_at) / (FPS * UPSAMPLE)
    driven = (times >= 0) & (times <= stiff[-1].t - t_start)
    error_on_path = path_error(truth[driven], path[: held_at + 1])
    print(
        f"replay path error: {error_on_path}; held {held_off_path:.4f} rad off the path, {short_of_end_s:.2f} s "
        f"short of its end; driven for {stiff[-1].t - t_start:.2f} s (the take lasts {duration:.2f} s); "
        f"emulator physics overruns so far: {session.emu.physics_overruns}"
    )
    assert held_off_path < 0.03, f"disconnect held the arm {held_off_path:.3f} rad off the take's end"
    assert error_on_path["off_path_max_rad"] < 0.03 and error_on_path["path_not_reached_max_rad"] < 0.03, error_on_path
    # And its timing, loosely: the best constant lag fits it to within a few centiradians.
    assert error["rms_rad"] < 0.05, error


def recorded_path(actions) -> np.ndarray:
    """The recorded actions, linearly interpolated to UPSAMPLE points per frame (point UPSAMPLE·k is action k)."""
    steps = np.linspace(0, len(actions) - 1, UPSAMPLE * (len(actions) - 1) + 1)
    return np.stack([np.interp(steps, np.arange(len(actions)), actions[:, j]) for j in range(6)], axis=1)


def path_error(truth, path) -> dict[str, float]:
    """Joint-space distances (max over joints) between the arm's samples and a path, whatever the timing: how far the
    arm strayed from the path, and how far the path got from the arm (a part it never reached)."""
    distance = np.abs(truth[:, None, :] - path[None, :, :]).max(axis=2)  # (arm samples, path points)
    not_reached = distance.min(axis=0)
    return {
        "off_path_max_rad": float(distance.min(axis=1).max()),
        "path_not_reached_max_rad": float(not_reached.max()),
        # Where along the path (0 = its start, 1 = its end) the arm came least close: says what went wrong, if it did.
        "path_not_reached_at": float(not_reached.argmax() / (len(path) - 1)),
    }


def tracking_error(times, truth, actions) -> dict[str, float]:
    """Per-sample joint error of the arm vs the recorded actions, at the best lag in 0..1 s (the shaping lag, plus
    what a loaded machine adds)."""
    action_times = np.arange(len(actions)) / FPS
    best = None
    for lag in np.arange(0.0, 1.001, 0.01):
        ref = np.stack([np.interp(times - lag, action_times, actions[:, j]) for j in range(6)], axis=1)
        err = np.abs(truth - ref)
        rms = float(np.sqrt(np.mean(err**2)))
        if best is None or rms < best["rms_rad"]:
            best = {"lag_s": float(lag), "rms_rad": rms, "max_rad": float(err.max())}
    ref0 = np.stack([np.interp(times, action_times, actions[:, j]) for j in range(6)], axis=1)
    best["max_rad_no_lag"] = float(np.abs(truth - ref0).max())
    return best


def test_lerobot_train_and_rollout_a_stock_act_policy(session):
    if getattr(session, "recorded", None) is None:
        pytest.fail("no recorded dataset: test_lerobot_record_kinesthetic_with_a_camera must run (and pass) first")
    run_cli(
        "lerobot-train",
        f"--dataset.repo_id={REPO_ID}",
        f"--dataset.root={session.dataset_root}",
        "--policy.type=act",
        "--policy.pretrained_backbone_weights=null",
        "--policy.push_to_hub=false",
        "--policy.device=cpu",
        "--policy.dim_model=64",
        "--policy.dim_feedforward=128",
        "--policy.n_heads=2",
        "--policy.n_encoder_layers=1",
        "--policy.n_decoder_layers=1",
        "--policy.chunk_size=10",
        "--policy.n_action_steps=10",
        "--steps=2",
        "--batch_size=2",
        "--num_workers=0",
        "--save_freq=2",
        "--log_freq=1",
        f"--output_dir={session.train_dir}",
        "--wandb.enable=false",
        home=session.home,
        timeout=400,
    )
    checkpoint = session.train_dir / "checkpoints" / "last" / "pretrained_model"
    assert (checkpoint / "config.json").is_file() and (checkpoint / "model.safetensors").is_file()

    rollout_and_check_the_arm(session, f"--policy.path={checkpoint}")


def rollout_and_check_the_arm(session, *args: str) -> None:
    """3 s of lerobot-rollout from the zero pose: the policy drove the arm, inside the limits, and left it passive."""
    session.set_joints(np.zeros(6))
    t0 = time.perf_counter()
    run_cli(
        "lerobot-rollout",
        "--strategy.type=base",
        *robot_args(session.link, session.cameras),
        *args,
        "--task=push in",
        "--duration=3",
        f"--fps={FPS}",
        "--device=cpu",
        "--play_sounds=false",
        "--display_data=false",
        home=session.home,
        timeout=300,
    )
    cycles = session.rec.since(t0)
    stiff = [c for c in cycles if c.stiff]
    assert len(stiff) > 100, "the policy never drove the arm"
    # An untrained policy may ask for anything; what reached the motors stayed inside the limits.
    from lerobot_iris.control import JointLimits

    limits = JointLimits.from_model(margin=0.02)
    assert all(limits.contains(c.joints(session.calibration), tol=1e-3) for c in stiff)
    assert not np.any(cycles[-1].kp_rotor) and not np.any(cycles[-1].kd_rotor)  # left passive


def test_lerobot_rollout_a_goal_conditioned_policy_with_the_goal_frame_of_a_take(session):
    """act_goal_cvae on the arm: the goal is the recorded take's last frame (iris-goal-frame), given to the robot as
    --robot.goal_image, so that lerobot-rollout feeds observation.images.goal; the policy plans at 10 Hz."""
    if getattr(session, "recorded", None) is None:
        pytest.fail("no recorded dataset: test_lerobot_record_kinesthetic_with_a_camera must run (and pass) first")
    import cv2
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.utils.feature_utils import dataset_to_policy_features

    from lerobot_iris.policies.act_goal_cvae.configuration_act_goal_cvae import ActGoalCvaeConfig
    from lerobot_iris.policies.act_goal_cvae.modeling_act_goal_cvae import ActGoalCvaePolicy
    from lerobot_iris.policies.act_goal_cvae.processor_act_goal_cvae import make_act_goal_cvae_pre_post_processors

    goal = session.home / "goal.png"
    run_cli(
        "iris-goal-frame",
        f"--dataset-root={session.dataset_root}",
        f"--repo-id={REPO_ID}",
        "--episode=0",
        f"--out={goal}",
        home=session.home,
    )
    ds = LeRobotDataset(REPO_ID, root=session.dataset_root)
    last = (ds[ds.num_frames - 1]["observation.images.wrist"] * 255).round().byte().permute(1, 2, 0).numpy()
    assert np.array_equal(cv2.cvtColor(cv2.imread(str(goal)), cv2.COLOR_BGR2RGB), last)  # lossless, RGB

    # An untrained checkpoint with the take's features and stats, small enough to plan quickly on a loaded CPU.
    features = dataset_to_policy_features(ds.meta.features)
    torch.manual_seed(0)
    config = ActGoalCvaeConfig(
        device="cpu",
        pretrained_backbone_weights=None,
        push_to_hub=False,
        dim_model=64,
        n_heads=2,
        dim_feedforward=128,
        n_encoder_layers=1,
        n_decoder_layers=1,
        input_features={k: f for k, f in features.items() if k != "action"},
        output_features={"action": features["action"]},
    )
    checkpoint = session.home / "act_goal_cvae"
    policy = ActGoalCvaePolicy(config, dataset_stats=ds.meta.stats)
    for part in (policy, *make_act_goal_cvae_pre_post_processors(config, ds.meta.stats)):
        part.save_pretrained(checkpoint)

    rollout_and_check_the_arm(
        session, f"--policy.path={checkpoint}", "--policy.replan_every=3", f"--robot.goal_image={goal}"
    )
