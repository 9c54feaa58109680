"""``iris-lowlevel-eval``: the paper's low-level evaluation (§VI-A) on the real arm or on the emulator.

Two studies, both commanded the way LeRobot commands the arm: absolute joint targets through ``Iris.send_action`` at a
fixed rate, shaped by the robot's own 200 Hz low-pass + velocity ramp, with no gravity compensation. The end effector
is always reconstructed from the encoder readings (forward kinematics of the observed joints), as in the paper.

- Repeatability: K cycles through four joint-space waypoints (start, WP2, WP3, WP4) with cosine interpolation and a
  dwell at each; per waypoint, E_rep = mean over the K visits of the distance of the end-effector position to the
  visits' centroid (mm). Paper (K = 10, 6 s segments, 0.2 s dwell): 0.25 / 0.15 / 0.04 / 0.20 mm, max 0.66 mm.
  With ``--rest-mm D`` each visit is measured once the arm is also at rest (it moved < D mm over 0.1 s): on a loaded
  machine, where commands go out late or the emulated plant falls behind, a fixed dwell measures the load instead.
- Circle tracking: a vertical circle (centre (0, 0.3, 0.5) m, radius 0.1 m, in the x-z plane, 0.5 rad/s, two loops),
  IK per command sample (damped least squares, warm-started from the previous solution, position only); RMSE and
  maximum of the measured vs commanded end-effector position (cm). Paper: RMSE 1.53 cm, max 2.10 cm.

The waypoints are this project's choice (the paper does not list them): four well-separated poses in front of the
arm, within every joint's limits, reachable at the ramp's speeds.

    iris-lowlevel-eval --emulator --out lowlevel.json                    # self-contained, on the MuJoCo arm emulator
    iris-lowlevel-eval --emulator --rest-mm 0.05 --out lowlevel.json     # each visit measured at rest (loaded machine)
    iris-lowlevel-eval --emulator --cycles 3 --segment-s 1.5 --loops 1   # a quick run
    iris-lowlevel-eval --robot.port=/dev/ttyUSB0 --robot.id=iris          # the real arm (homed with lerobot-calibrate)
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_iris.motors.state import LatencyRing, LatencyStats

logger = logging.getLogger(__name__)

PAPER = {
    "repeatability_mm": {"start": 0.25, "wp2": 0.15, "wp3": 0.04, "wp4": 0.20},
    "repeatability_max_mm": 0.66,
    "circle_rmse_cm": 1.53,
    "circle_max_cm": 2.10,
}
WAYPOINT_NAMES = ("start", "wp2", "wp3", "wp4")
# Joint-space waypoints (rad), joint1..joint6.
WAYPOINTS = np.array(
    [
        [0.0, 0.35, 0.70, 0.0, 0.50, 0.0],
        [0.50, 0.55, 0.40, 0.25, 0.35, 0.20],
        [-0.45, 0.25, 0.90, -0.25, 0.60, -0.30],
        [0.25, 0.70, 0.20, 0.35, -0.30, 0.10],
    ]
)
# The window over which --rest-mm judges the arm at rest (at 50 Hz: 6 readings).
REST_WINDOW_S = 0.1
# Below this real-time factor the emulator's figures are flagged in the report as slowed down by the machine.
SLOW_EMULATOR_FACTOR = 0.95
CIRCLE_CENTRE = np.array([0.0, 0.3, 0.5])
CIRCLE_RADIUS = 0.1
# The IK seed of the circle's first point: leaning toward +y (negative shoulder and elbow pitch), the branch with the
# elbow up. Seeded from the waypoints instead (leaning toward -y), the solver reaches over backwards with the shoulder
# near -2.5 rad, a valid but gravity-heavy posture.
CIRCLE_SEED = np.array([0.0, -0.35, -0.70, 0.0, -0.50, 0.0])


@dataclass
class EvalSettings:
    rate_hz: float = 50.0
    cycles: int = 10
    segment_s: float = 6.0
    dwell_s: float = 0.2
    loops: float = 2.0
    angular_speed: float = 0.5  # rad/s around the circle
    approach_s: float = 6.0  # cosine move from wherever the arm is to a study's first pose
    settle_s: float = 1.0
    # None: measure at the end of the dwell, as the paper does. A distance (mm): after the dwell, hold the waypoint
    # until the end effector moves less than this over one REST_WINDOW_S window (at most rest_timeout_s), so that a
    # stalled command stream or a slowed plant is not measured as poor repeatability.
    rest_mm: float | None = None
    rest_timeout_s: float = 5.0


def cosine_blend(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """Cosine interpolation: zero velocity at both ends. ``s`` in [0, 1]."""
    w = 0.5 - 0.5 * math.cos(math.pi * min(max(s, 0.0), 1.0))
    return q0 + (q1 - q0) * w


class Commander:
    """Sends joint targets at a fixed rate and records what the encoders say at each step."""

    def __init__(self, robot, rate_hz: float):
        from lerobot_iris.robots.iris.iris import POSITION_KEYS

        self.robot, self.period, self.keys = robot, 1.0 / rate_hz, POSITION_KEYS
        # Per command: how long after its scheduled time it went out. Room for a full default run (~15,000
        # commands), summarised like the 200 Hz loop's tick periods.
        self.lateness = LatencyRing(1 << 16)

    def measured(self) -> np.ndarray:
        obs = self.robot.get_observation()
        return np.array([obs[k] for k in self.keys])

    def run(self, duration_s: float, target_at) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For ``duration_s``, every period: read the encoders, send ``target_at(t)``. Returns times, targets, q."""
        times, targets, measured = [], [], []
        t0 = time.perf_counter()
        k = 0
        while True:
            t = k * self.period
            if t > duration_s + 1e-9:
                break
            delay = t0 + t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            q = self.measured()
            target = np.asarray(target_at(t), dtype=float)
            self.robot.send_action({key: float(v) for key, v in zip(self.keys, target, strict=True)})
            times.append(time.perf_counter() - t0)
            self.lateness.add(max(0.0, times[-1] - t))
            targets.append(target)
            measured.append(q)
            k += 1
        return np.array(times), np.array(targets), np.array(measured)

    def move_to(self, q_goal: np.ndarray, duration_s: float, settle_s: float = 0.0) -> np.ndarray:
        q_start = self.measured()
        self.run(duration_s, lambda t: cosine_blend(q_start, q_goal, t / duration_s))
        if settle_s > 0:
            self.run(settle_s, lambda t: q_goal)
        # A move longer than the ramp allows (0.6 rad/s) is still under way: hold the goal until the arm is there
        # (within 0.02 rad: gravity sag remains, without gravity compensation), for at most 10 s.
        deadline = time.perf_counter() + 10.0
        while np.abs(self.measured() - q_goal).max() > 0.02 and time.perf_counter() < deadline:
            self.run(0.2, lambda t: q_goal)
        return self.measured()

    def hold_until_at_rest(self, q_goal: np.ndarray, kin, rest_mm: float, timeout_s: float) -> tuple[float, bool]:
        """Hold ``q_goal`` until the end effector moves less than ``rest_mm`` over one window; (time held, at rest)."""
        start = time.perf_counter()
        while True:
            _, _, measured = self.run(REST_WINDOW_S, lambda t: q_goal)
            points = np.array([kin.position(q) for q in measured])
            spread_mm = float(np.linalg.norm(points - points[0], axis=1).max() * 1000.0)
            held = time.perf_counter() - start
            if spread_mm < rest_mm:
                return held, True
            if held >= timeout_s:
                return held, False


def repeatability(commander: Commander, kin, settings: EvalSettings, progress=None) -> dict:
    """K cycles start -> WP2 -> WP3 -> WP4 -> start; the arm is measured at the end of each dwell (and at rest, when
    ``settings.rest_mm`` is set)."""
    commander.move_to(WAYPOINTS[0], settings.approach_s, settings.settle_s)
    visits: dict[str, list[np.ndarray]] = {name: [] for name in WAYPOINT_NAMES}
    rest_holds_s: list[float] = []
    not_at_rest = 0
    order = [1, 2, 3, 0]  # every cycle ends back at the start, which is measured last
    for _ in range(settings.cycles):
        current = 0
        for index in order:
            q0, q1 = WAYPOINTS[current], WAYPOINTS[index]
            commander.run(settings.segment_s, lambda t, q0=q0, q1=q1: cosine_blend(q0, q1, t / settings.segment_s))
            commander.run(settings.dwell_s, lambda t, q1=q1: q1)
            if settings.rest_mm is not None:
                held, at_rest = commander.hold_until_at_rest(q1, kin, settings.rest_mm, settings.rest_timeout_s)
                rest_holds_s.append(held)
                not_at_rest += not at_rest
            visits[WAYPOINT_NAMES[index]].append(kin.position(commander.measured()))
            current = index
        if progress is not None:
            progress.update(1)
    per_waypoint, max_dev = {}, 0.0
    for name, points in visits.items():
        p = np.array(points)
        d = np.linalg.norm(p - p.mean(axis=0), axis=1) * 1000.0
        per_waypoint[name] = float(d.mean())
        max_dev = max(max_dev, float(d.max()))
    results = {
        "repeatability_mm": per_waypoint,
        "repeatability_max_mm": max_dev,
        "positions_m": {name: np.array(p).tolist() for name, p in visits.items()},
    }
    if settings.rest_mm is not None:
        results["rest_hold_s"] = {"mean": float(np.mean(rest_holds_s)), "max": float(np.max(rest_holds_s))}
        results["visits_not_at_rest"] = not_at_rest
    return results


def circle_point(t: float, angular_speed: float) -> np.ndarray:
    a = angular_speed * t
    return CIRCLE_CENTRE + CIRCLE_RADIUS * np.array([math.sin(a), 0.0, math.cos(a)])


def circle_tracking(commander: Commander, kin, settings: EvalSettings) -> dict:
    duration = settings.loops * 2 * math.pi / settings.angular_speed
    # Solve the whole path first, warm-started sample to sample, so the IK never stalls the command loop.
    ts = np.arange(0.0, duration + 1e-9, commander.period)
    q = CIRCLE_SEED.copy()
    solutions, ik_errors = [], []
    for t in ts:
        result = kin.solve_ik(circle_point(t, settings.angular_speed), q0=q, frame="ee", restarts=0)
        q = result.q
        solutions.append(q.copy())
        ik_errors.append(result.position_error)
    solutions = np.array(solutions)
    commander.move_to(solutions[0], settings.approach_s, settings.settle_s)

    def target_at(t: float) -> np.ndarray:
        return solutions[min(int(round(t / commander.period)), len(solutions) - 1)]

    times, targets, measured = commander.run(duration, target_at)
    reference = np.array(
        [
            circle_point(min(round(t / commander.period), len(ts) - 1) * commander.period, settings.angular_speed)
            for t in times
        ]
    )
    # Each reading is taken just before the command of its step, i.e. it answers the previous command: compare the
    # encoder position at step k with the circle point commanded at step k-1 (one command period of bookkeeping,
    # not of tracking).
    actual = np.array([kin.position(qm) for qm in measured])[1:]
    desired = reference[:-1]
    err = np.linalg.norm(actual - desired, axis=1) * 100.0
    return {
        "circle_rmse_cm": float(np.sqrt(np.mean(err**2))),
        "circle_max_cm": float(err.max()),
        "ik_max_error_mm": float(np.max(ik_errors) * 1000.0),
        "samples": len(err),
        "trajectory": {"desired_m": desired.tolist(), "actual_m": actual.tolist()},
    }


# ------------------------------------------------------------------------------------------------- emulator
@dataclass
class EmulatorRun:
    """The emulator subprocess as the eval sees it: the port to open, and its stats once it has stopped."""

    port: str
    stats: dict | None = None


@contextmanager
def emulator_process(plant: str = "arm"):
    """``iris-emulator`` in a subprocess on a pty symlink in a temporary folder; yields an :class:`EmulatorRun`."""
    from lerobot_iris.scripts.emulator import STATS_PREFIX

    with tempfile.TemporaryDirectory(prefix="iris-lowlevel-") as tmp:
        link = str(Path(tmp) / "iris-bus")
        cmd = [sys.executable, "-m", "lerobot_iris.scripts.emulator", "--link", link, "--plant", plant]
        # Its log goes to a file: an undrained stderr pipe would fill up and stall the emulator mid-run.
        log_path = Path(tmp) / "emulator.log"
        log = open(log_path, "w")  # noqa: SIM115 - closed in finally, after the process is gone
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, text=True)
        run = EmulatorRun(link)
        try:
            ready, _, _ = select.select([proc.stdout], [], [], 120)
            line = proc.stdout.readline() if ready else ""
            if "ready" not in line:
                proc.kill()
                raise RuntimeError(f"iris-emulator did not start: {line!r} {log_path.read_text()[-2000:]}")
            logger.info("%s", line.strip())
            yield run
        finally:
            proc.send_signal(signal.SIGTERM)
            try:
                remaining, _ = proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                remaining = ""
            log.close()
            for out_line in remaining.splitlines():
                if out_line.startswith(STATS_PREFIX):
                    run.stats = json.loads(out_line.removeprefix(STATS_PREFIX))


# --------------------------------------------------------------------------------------------------- report
def latency_ms(stats: LatencyStats) -> dict:
    return {"p50": stats.p50 * 1e3, "p99": stats.p99 * 1e3, "max": stats.max * 1e3}


def format_report(results: dict) -> str:
    lines = ["", "IRIS low-level evaluation (paper §VI-A)", f"{'metric':<34}{'measured':>12}{'paper':>10}"]
    if "repeatability_mm" in results:
        for name in WAYPOINT_NAMES:
            lines.append(
                f"{'repeatability ' + name + ' (mm)':<34}{results['repeatability_mm'][name]:>12.3f}"
                f"{PAPER['repeatability_mm'][name]:>10.2f}"
            )
        lines.append(
            f"{'repeatability max (mm)':<34}{results['repeatability_max_mm']:>12.3f}"
            f"{PAPER['repeatability_max_mm']:>10.2f}"
        )
    if "circle_rmse_cm" in results:
        lines.append(f"{'circle RMSE (cm)':<34}{results['circle_rmse_cm']:>12.3f}{PAPER['circle_rmse_cm']:>10.2f}")
        lines.append(f"{'circle max (cm)':<34}{results['circle_max_cm']:>12.3f}{PAPER['circle_max_cm']:>10.2f}")
    if results.get("visits_not_at_rest"):
        lines.append(f"note: {results['visits_not_at_rest']} waypoint visits were still moving when measured")
    if "command_lateness_ms" in results:
        late = results["command_lateness_ms"]
        lines.append(f"{'command lateness p99 / max (ms)':<34}{f'{late["p99"]:.0f} / {late["max"]:.0f}':>12}")
    factor = results.get("emulator", {}).get("real_time_factor")
    if factor is not None:
        lines.append(f"{'emulator real-time factor':<34}{factor:>12.3f}")
        if factor < SLOW_EMULATOR_FACTOR:
            lines.append(
                f"note: the emulated arm ran at {factor:.2f}x real time (a loaded machine), so it had less simulated "
                "time to settle and track than the commands gave it: these figures are worse than the model's"
            )
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="iris-lowlevel-eval", description=__doc__.splitlines()[0])
    p.add_argument("--robot.port", dest="port", default="/dev/ttyUSB0", help="the arm's RS-485 adapter")
    p.add_argument("--robot.id", dest="robot_id", default="iris", help="the calibration to use (lerobot-calibrate)")
    p.add_argument("--robot.calibration_dir", dest="calibration_dir", type=Path, default=None)
    p.add_argument(
        "--emulator",
        action="store_true",
        help="start iris-emulator (MuJoCo arm) in a subprocess and home the arm where it starts",
    )
    p.add_argument("--plant", choices=("arm", "independent"), default="arm", help="emulator plant (with --emulator)")
    p.add_argument("--rate-hz", type=float, default=EvalSettings.rate_hz, help="send_action rate")
    p.add_argument("--cycles", type=int, default=EvalSettings.cycles, help="K, repeatability cycles")
    p.add_argument("--segment-s", type=float, default=EvalSettings.segment_s, help="cosine segment duration")
    p.add_argument("--dwell-s", type=float, default=EvalSettings.dwell_s)
    p.add_argument("--loops", type=float, default=EvalSettings.loops, help="circle loops")
    p.add_argument("--angular-speed", type=float, default=EvalSettings.angular_speed, help="rad/s on the circle")
    p.add_argument("--approach-s", type=float, default=EvalSettings.approach_s)
    p.add_argument("--settle-s", type=float, default=EvalSettings.settle_s)
    p.add_argument(
        "--rest-mm",
        type=float,
        default=None,
        help="after each dwell, hold until the end effector moves less than this (mm) over 0.1 s; default: measure "
        "at the end of the dwell (the paper's protocol)",
    )
    p.add_argument("--rest-timeout-s", type=float, default=EvalSettings.rest_timeout_s, help="at most this long")
    p.add_argument("--skip-repeatability", action="store_true")
    p.add_argument("--skip-circle", action="store_true")
    p.add_argument("--out", type=Path, help="write the figures (and the raw positions) as JSON")
    p.add_argument("--plot", type=Path, help="save a figure (PNG): waypoint scatter and the circle")
    p.add_argument("-v", "--verbose", action="store_true")
    return p


def _plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    if "positions_m" in results:
        for name, pts in results["positions_m"].items():
            p = (np.array(pts) - np.mean(pts, axis=0)) * 1000.0
            axes[0].scatter(p[:, 0], p[:, 1], label=name, s=12)
        axes[0].set(xlabel="x - centroid (mm)", ylabel="y - centroid (mm)", title="repeatability (XY)")
        axes[0].legend()
        axes[0].set_aspect("equal")
    if "trajectory" in results:
        d, a = np.array(results["trajectory"]["desired_m"]), np.array(results["trajectory"]["actual_m"])
        axes[1].plot(d[:, 0], d[:, 2], label="commanded")
        axes[1].plot(a[:, 0], a[:, 2], label="encoders (FK)")
        axes[1].set(xlabel="x (m)", ylabel="z (m)", title="circle tracking (x-z)")
        axes[1].legend()
        axes[1].set_aspect("equal")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.rest_mm is not None and args.rest_mm <= 0:
        parser.error(f"--rest-mm must be > 0, got {args.rest_mm}")
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from tqdm import tqdm

    from lerobot_iris.kinematics import IrisKinematics
    from lerobot_iris.robots.iris import Iris, IrisConfig

    settings = EvalSettings(
        rate_hz=args.rate_hz,
        cycles=args.cycles,
        segment_s=args.segment_s,
        dwell_s=args.dwell_s,
        loops=args.loops,
        angular_speed=args.angular_speed,
        approach_s=args.approach_s,
        settle_s=args.settle_s,
        rest_mm=args.rest_mm,
        rest_timeout_s=args.rest_timeout_s,
    )
    kin = IrisKinematics()
    results: dict = {"settings": vars(settings) | {"emulator": args.emulator}, "paper": PAPER}
    emulator: EmulatorRun | None = None
    with ExitStack() as stack:
        calibration_dir = args.calibration_dir
        port = args.port
        if args.emulator:
            emulator = stack.enter_context(emulator_process(args.plant))
            port = emulator.port
            calibration_dir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="iris-cal-")))
        robot = Iris(IrisConfig(port=port, id=args.robot_id, calibration_dir=calibration_dir))
        robot.connect(calibrate=not args.emulator)
        stack.callback(robot.disconnect)
        if args.emulator:
            robot.calibrate_at_current_pose()  # the emulated arm starts upright: its home pose
        commander = Commander(robot, settings.rate_hz)
        if not args.skip_repeatability:
            with tqdm(total=settings.cycles, desc="repeatability cycles", disable=None) as bar:
                results |= repeatability(commander, kin, settings, bar)
        if not args.skip_circle:
            results |= circle_tracking(commander, kin, settings)
        results["command_lateness_ms"] = latency_ms(commander.lateness.stats())
        stats = robot.control_stats()
        results["tick_period_ms"] = latency_ms(stats.period) | {"overruns": stats.overruns}
        commander.move_to(np.zeros(6), settings.approach_s, 0.5)  # back upright before the motors go limp
    if emulator is not None and emulator.stats is not None:
        results["emulator"] = emulator.stats
    print(format_report(results))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=1) + "\n")
        print(f"wrote {args.out}")
    if args.plot is not None:
        _plot(results, args.plot)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
