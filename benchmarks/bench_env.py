"""Env steps per second of the IRIS simulator with rendering on (wrist + goal observations): one env, and gymnasium
Sync/Async vector envs of 2. Prints a table; ``--out`` writes JSON.

    MUJOCO_GL=egl python benchmarks/bench_env.py --steps 150 --out results/bench_env.json
"""

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import lerobot_iris.envs.configs  # noqa: F401


def _make(task, size):
    return lambda: gym.make(f"iris/{task}", observation_height=size, observation_width=size)


def bench_single(task, size, steps):
    env = _make(task, size)()
    env.reset(seed=0)
    target = env.unwrapped.scenario.goal_q
    t = time.perf_counter()
    for _ in range(steps):
        env.step(target)
    dt = time.perf_counter() - t
    env.close()
    return steps / dt


def bench_vector(cls, task, size, steps, n=2):
    kwargs = {"context": "forkserver"} if cls is gym.vector.AsyncVectorEnv else {}
    env = cls([_make(task, size) for _ in range(n)], **kwargs)
    env.reset(seed=0)
    qs = [sc.goal_q for sc in env.get_attr("scenario")]
    action = np.stack(qs).astype(np.float32)
    t = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    dt = time.perf_counter() - t
    env.close()
    return n * steps / dt


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="push_in")
    parser.add_argument("--size", type=int, default=224)
    parser.add_argument("--steps", type=int, default=150)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    rows = {
        "single": bench_single(args.task, args.size, args.steps),
        "sync x2": bench_vector(gym.vector.SyncVectorEnv, args.task, args.size, args.steps),
        "async x2": bench_vector(gym.vector.AsyncVectorEnv, args.task, args.size, args.steps),
    }
    print(f"{'mode':<10} {'env steps/s':>12}")
    for k, v in rows.items():
        print(f"{k:<10} {v:>12.1f}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"task": args.task, "size": args.size, "steps": args.steps, "steps_per_s": rows}, f, indent=2)


if __name__ == "__main__":
    main()
