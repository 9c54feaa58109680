"""Record scripted push-in demonstrations in the IRIS simulator as a LeRobot v3 dataset.

The dataset has the features ``lerobot-record`` writes on the real arm: ``observation.state`` (float32 joint
values named by ``lerobot_iris.features.STATE_NAMES``), ``observation.images.wrist`` (224 x 224 RGB),
``action`` (6 float32 absolute joint targets) and the task string. The goal image is not stored: training takes each
episode's last frame as the goal. Each episode ends with the observation at which the env reported success (the arm
settled at the goal framing), with the held goal target as its action, so that last frame is the framing the shot ends
on.

Several tasks go into one dataset (one policy is trained on both shot tasks, as in the paper): ``--task push_in
push_in_obstacle`` or ``--task all`` interleaves them, episode ``i`` being task ``i mod len(tasks)``, each frame
carrying its task's description as the ``task`` string. Episode ``i`` is seeded ``base_seed + i`` (env and expert),
so a resumed run (same ``--root`` and ``--task``: the episodes already there are kept and recording continues after
them) produces the same dataset as an uninterrupted one.

    iris-record-sim --task all --episodes 100 --root data/iris_sim
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np

from lerobot_iris.envs.tasks import TASKS
from lerobot_iris.features import ACTION_NAMES, OBS_STATE, OBS_WRIST_IMAGE

FEATURE_NAMES_ACTION = list(ACTION_NAMES)
MAX_PLAN_RETRIES = 20  # an episode whose scenario the expert cannot plan or complete is redrawn from a derived seed


def dataset_features(height: int = 224, width: int = 224, video: bool = False, observe_torque: bool = False) -> dict:
    from lerobot_iris.envs.iris_env import state_names

    names = list(state_names(observe_torque))
    return {
        OBS_STATE: {"dtype": "float32", "shape": (len(names),), "names": names},
        OBS_WRIST_IMAGE: {
            "dtype": "video" if video else "image",
            "shape": (height, width, 3),
            "names": ["height", "width", "channels"],
        },
        "action": {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": FEATURE_NAMES_ACTION},
    }


def episode_seed(base_seed: int, index: int, retry: int = 0) -> int:
    return base_seed + index + 1_000_003 * retry


def record_episode(env, seed: int):
    """Run the expert from ``seed``; returns (frames, info) or None if it did not succeed."""
    from lerobot_iris.envs.expert import PlanningError, run_expert_episode

    try:
        frames, last_obs, info, _ = run_expert_episode(env, seed)
    except PlanningError:
        return None
    if not info["is_success"]:
        return None
    frames.append((last_obs, frames[-1][1]))
    return frames, info


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--task", nargs="+", choices=(*TASKS, "all"), default=["push_in"], help="one or more tasks, or 'all'"
    )
    parser.add_argument("--episodes", type=int, default=50, help="total episodes the dataset should hold")
    parser.add_argument("--repo-id", default=None, help="default: local/iris_sim_<task> (local/iris_sim for several)")
    parser.add_argument("--root", type=Path, required=True, help="dataset folder (re-use it to resume)")
    parser.add_argument("--seed", type=int, default=0, help="base seed; episode i uses seed + i")
    parser.add_argument("--size", type=int, default=224, help="square image size")
    parser.add_argument("--randomize", action="store_true", help="sensor/actuation/visual randomisation")
    parser.add_argument("--observe-torque", action="store_true", help="add jointN.torque to observation.state")
    parser.add_argument("--video", action="store_true", help="store images as video (default: PNG frames)")
    parser.add_argument("--push-to-hub", action="store_true", help="push the finished dataset (needs network)")
    args = parser.parse_args(argv)
    task_names = list(TASKS) if "all" in args.task else list(dict.fromkeys(args.task))
    logging.basicConfig(level=logging.INFO, format="%(message)s")

    import gymnasium as gym
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from tqdm import tqdm

    from lerobot_iris.envs.configs import gym_id

    repo_id = args.repo_id or (f"local/iris_sim_{task_names[0]}" if len(task_names) == 1 else "local/iris_sim")
    features = dataset_features(args.size, args.size, args.video, args.observe_torque)
    if (args.root / "meta" / "info.json").exists():
        dataset = LeRobotDataset.resume(repo_id, root=args.root)
        done = dataset.meta.total_episodes
        logging.info("resuming %s: %d episodes already recorded", args.root, done)
    else:
        dataset = LeRobotDataset.create(
            repo_id, fps=30, features=features, root=args.root, robot_type="iris", use_videos=args.video
        )
        done = 0

    envs = {
        t: gym.make(
            gym_id(t),
            observation_height=args.size,
            observation_width=args.size,
            randomize=args.randomize,
            observe_torque=args.observe_torque,
        )
        for t in task_names
    }
    start = time.perf_counter()
    frames_written, redraws = 0, 0
    label = "+".join(task_names)
    try:
        for index in tqdm(range(done, args.episodes), desc=f"recording {label}", initial=done, total=args.episodes):
            env = envs[task_names[index % len(task_names)]]
            task_text = env.unwrapped.task_description
            for retry in range(MAX_PLAN_RETRIES):
                result = record_episode(env, episode_seed(args.seed, index, retry))
                if result is not None:
                    break
                redraws += 1
            else:
                raise RuntimeError(f"episode {index}: the expert failed on {MAX_PLAN_RETRIES} scenarios")
            frames, _ = result
            for obs, action in frames:
                dataset.add_frame(
                    {
                        OBS_STATE: np.asarray(obs["agent_pos"], dtype=np.float32),
                        OBS_WRIST_IMAGE: obs["pixels"]["wrist"],
                        "action": np.asarray(action, dtype=np.float32),
                        "task": task_text,
                    }
                )
            dataset.save_episode()
            frames_written += len(frames)
    finally:
        dataset.finalize()
        for env in envs.values():
            env.close()
    elapsed = time.perf_counter() - start
    if args.push_to_hub:
        dataset.push_to_hub()
    print(
        f"recorded {args.episodes - done} episodes ({frames_written} frames, {redraws} redrawn scenarios) of "
        f"{label} into {args.root} in {elapsed:.1f} s; dataset now holds {dataset.meta.total_episodes} episodes"
    )


if __name__ == "__main__":
    main()
