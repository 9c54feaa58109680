"""Scripted-expert success over seeded episodes, per task: the share of episodes that end in ``is_success`` (planning
failures count as failures), the routes taken, move durations, and wall time per episode. Prints a table; ``--out``
writes JSON.

    MUJOCO_GL=egl python benchmarks/bench_expert.py --episodes 50 --out results/expert.json
"""

import argparse
import collections
import json
import time

import gymnasium as gym
import numpy as np

import lerobot_iris.envs.configs  # noqa: F401
from lerobot_iris.envs.expert import PlanningError, run_expert_episode


def bench(task: str, episodes: int, size: int, first_seed: int = 0) -> dict:
    env = gym.make(f"iris/{task}", observation_height=size, observation_width=size)
    successes, routes, durations, failures = 0, collections.Counter(), [], []
    start = time.perf_counter()
    for seed in range(first_seed, first_seed + episodes):
        try:
            _, _, info, expert = run_expert_episode(env, seed)
        except PlanningError as err:
            failures.append({"seed": seed, "why": str(err)})
            continue
        routes[expert.style["route"]] += 1
        durations.append(expert.duration_s)
        if info["is_success"]:
            successes += 1
        else:
            failures.append({"seed": seed, "why": f"not successful: {info['collision_geoms'] or 'no collision'}"})
    wall = time.perf_counter() - start
    env.close()
    return {
        "task": task,
        "episodes": episodes,
        "success_rate": successes / episodes,
        "routes": dict(routes),
        "mean_move_s": float(np.mean(durations)) if durations else float("nan"),
        "wall_s_per_episode": wall / episodes,
        "failures": failures,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", nargs="+", default=["push_in", "push_in_obstacle"])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--size", type=int, default=64, help="image size (success does not depend on it)")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    rows = [bench(t, args.episodes, args.size, args.seed) for t in args.task]
    print(f"{'task':<18} {'success':>8} {'move s':>7} {'wall s/ep':>9}  routes")
    for r in rows:
        print(
            f"{r['task']:<18} {100 * r['success_rate']:>7.0f}% {r['mean_move_s']:>7.1f} "
            f"{r['wall_s_per_episode']:>9.1f}  {r['routes']}"
        )
        for f in r["failures"]:
            print(f"  seed {f['seed']}: {f['why']}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
