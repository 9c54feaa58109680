"""Physics and wrist-camera rendering throughput of the IRIS scene on this machine.

Prints a table and, with ``--out``, writes JSON. Not a test: run it by hand (``python benchmarks/bench_model.py``).
Physics is the scene model stepped under a constant torque at its 1 ms timestep; rendering is the wrist camera at
224x224 with the scene's lights (no shadow maps), after a warm-up, arm moving between frames.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from lerobot_iris.description import SCENE_XML, WRIST_CAMERA, load_model  # noqa: E402


def physics_steps_per_second(model, data, seconds: float) -> float:
    mujoco.mj_resetDataKeyframe(model, data, model.key("ready").id)
    data.ctrl[:] = 1.0
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(1000):
            mujoco.mj_step(model, data)
        steps += 1000
    return steps / (time.perf_counter() - start)


def renders_per_second(model, data, size: int, seconds: float) -> float:
    mujoco.mj_resetDataKeyframe(model, data, model.key("ready").id)
    with mujoco.Renderer(model, size, size) as renderer:
        for _ in range(10):  # warm-up: context creation, texture upload
            renderer.update_scene(data, WRIST_CAMERA)
            renderer.render()
        frames, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            data.qpos[0] += 1e-3  # a new pose each frame, as in a rollout
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            renderer.update_scene(data, WRIST_CAMERA)
            renderer.render()
            frames += 1
        return frames / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="duration of each measurement")
    parser.add_argument("--size", type=int, default=224, help="wrist-camera image size (square)")
    parser.add_argument("--out", help="write the results as JSON here")
    args = parser.parse_args()

    model = load_model(SCENE_XML)
    data = mujoco.MjData(model)
    results = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "mujoco": mujoco.__version__,
        "timestep_s": model.opt.timestep,
        "physics_steps_per_s": physics_steps_per_second(model, data, args.seconds),
        f"wrist_renders_per_s_{args.size}px": renders_per_second(model, data, args.size, args.seconds),
    }
    realtime = results["physics_steps_per_s"] * model.opt.timestep
    print(f"{'measure':<32}{'value':>14}")
    print(f"{'physics steps / s':<32}{results['physics_steps_per_s']:>14,.0f}  ({realtime:,.0f}x real time)")
    key = f"wrist_renders_per_s_{args.size}px"
    print(
        f"{f'wrist renders / s ({args.size}x{args.size})':<32}{results[key]:>14,.1f}  "
        f"({1e3 / results[key]:.2f} ms per frame)"
    )
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
