"""IRIS's 200 Hz control loop while LeRobot records at 30 fps: tick period p50 / p99 / max and overruns.

The recording load is emulated in the main thread, as ``lerobot-record`` runs it: at 30 Hz, ``get_observation``
(joints + a 640x480 camera frame resized to 224x224), ``send_action``, and ``LeRobotDataset.add_frame`` (image written
to disk as PNG, ``--dataset.video=false``). The motors are the ``iris-emulator`` CLI in a separate process (MuJoCo
arm plant), reached over a pty, like the real RS-485 adapter. Side by side in one run, for each of the two control
backends (the loop in its own process, the default; the loop as a thread of the robot's process): the loop idle (no
recording) and under the recording load. Target: p99 tick period within 1 ms of 5 ms while recording.

    python benchmarks/bench_robot_loop.py --seconds 20 --out bench_robot_loop.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def _phase(robot, seconds: float, dataset=None, fps: int = 30) -> dict:
    from lerobot_iris.robots.iris.iris import POSITION_KEYS

    robot.control.reset_stats()
    period = 1.0 / fps
    t0 = time.perf_counter()
    k = 0
    late = 0
    while time.perf_counter() - t0 < seconds:
        t = t0 + k * period
        delay = t - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        elif delay < -period:
            late += 1
        phase = 2 * math.pi * 0.2 * k * period
        target = {key: 0.2 * math.sin(phase + i) for i, key in enumerate(POSITION_KEYS)}
        if dataset is not None:
            obs = robot.get_observation()
            sent = robot.send_action(target)
            frame = {
                "observation.state": np.array([obs[key] for key in robot._scalar_keys], dtype=np.float32),
                "observation.images.wrist": obs["wrist"],
                "action": np.array([sent[key] for key in POSITION_KEYS], dtype=np.float32),
                "task": "benchmark",
            }
            dataset.add_frame(frame)
        else:
            robot.send_action(target)
        k += 1
    stats = robot.control.stats()
    return {
        "scheduling": robot.control.scheduling,
        "ticks": stats.ticks,
        "period_p50_ms": stats.period.p50 * 1e3,
        "period_p99_ms": stats.period.p99 * 1e3,
        "period_max_ms": stats.period.max * 1e3,
        "duration_p99_ms": stats.duration.p99 * 1e3,
        "overruns": stats.overruns,
        "recording_frames": k if dataset is not None else 0,
        "recording_late_frames": late,
    }


# (name, IrisConfig.control_process, IrisConfig.realtime_priority): the defaults first, then the loop without a
# real-time priority, then as a thread of the robot's process (how it ran before it had a process of its own).
VARIANTS = (("process", True, 50), ("process-normal", True, None), ("thread-normal", False, None))


def _dataset_features(robot) -> dict:
    from lerobot_iris.robots.iris.iris import POSITION_KEYS

    return {
        "observation.state": {
            "dtype": "float32",
            "shape": (len(robot._scalar_keys),),
            "names": list(robot._scalar_keys),
        },
        "observation.images.wrist": {
            "dtype": "image",
            "shape": (224, 224, 3),
            "names": ["height", "width", "channels"],
        },
        "action": {"dtype": "float32", "shape": (6,), "names": list(POSITION_KEYS)},
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0, help="per phase")
    p.add_argument("--plant", choices=("arm", "independent"), default="arm")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_iris.cameras import PatternCameraConfig
    from lerobot_iris.robots.iris import Iris, IrisConfig
    from lerobot_iris.scripts.lowlevel_eval import emulator_process

    results: dict = {"seconds_per_phase": args.seconds, "plant": args.plant, "backends": {}}
    with tempfile.TemporaryDirectory(prefix="iris-bench-") as tmp, emulator_process(args.plant) as port:
        for backend, in_process, priority in VARIANTS:
            config = IrisConfig(
                port=port,
                id="bench",
                calibration_dir=Path(tmp) / "cal",
                cameras={"wrist": PatternCameraConfig(width=640, height=480, fps=30)},
                control_process=in_process,
                realtime_priority=priority,
            )
            robot = Iris(config)
            robot.connect(calibrate=False)
            try:
                robot.calibrate_at_current_pose()
                dataset = LeRobotDataset.create(
                    f"local/iris_bench_{backend}",
                    fps=30,
                    features=_dataset_features(robot),
                    root=Path(tmp) / f"dataset_{backend}",
                    robot_type="iris",
                    use_videos=False,
                )
                results["backends"][backend] = {
                    "idle": _phase(robot, args.seconds),
                    "recording": _phase(robot, args.seconds, dataset),
                }
                dataset.save_episode()
            finally:
                robot.disconnect()

    print(f"\nIRIS 200 Hz control loop, {args.seconds:.0f} s per phase, emulator plant={args.plant}")
    print(
        f"{'backend':<16}{'phase':<11}{'ticks':>7}{'p50 ms':>9}{'p99 ms':>9}{'max ms':>9}{'work p99':>10}"
        f"{'overruns':>10}{'frames':>8}{'late':>6}  scheduling"
    )
    for backend, phases in results["backends"].items():
        for name, r in phases.items():
            print(
                f"{backend:<16}{name:<11}{r['ticks']:>7}{r['period_p50_ms']:>9.3f}{r['period_p99_ms']:>9.3f}"
                f"{r['period_max_ms']:>9.2f}{r['duration_p99_ms']:>10.3f}{r['overruns']:>10}"
                f"{r['recording_frames']:>8}{r['recording_late_frames']:>6}  {r['scheduling']}"
            )
    ok = abs(results["backends"]["process"]["recording"]["period_p99_ms"] - 5.0) <= 1.0
    results["target_met"] = ok
    print(f"target (default backend, recording: p99 within 1 ms of 5 ms): {'met' if ok else 'NOT met'}")
    if args.out is not None:
        args.out.write_text(json.dumps(results, indent=1) + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
