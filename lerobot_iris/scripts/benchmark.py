"""``iris-benchmark``: the paper's experiments in simulation. Every method runs on the same seeded trials of both
shot tasks, with the simulator's randomisation on for every method (``--no-randomize`` turns it off), and the same
metrics are computed for all of them.

Writes, under ``--out-dir``: ``episodes.csv`` (one row per trial), ``summary.csv`` and ``results.md`` (the table, the
paper's Table II beside it), ``results.json``, plots (camera paths, framing error over time, per-method bars) and
rollout videos (overview and wrist views side by side).

Example (what the main job runs):

    iris-benchmark --policy outputs/main/train_act_goal_cvae/checkpoints/last/pretrained_model \
        --bc outputs/main/train_vanilla_bc/checkpoints/last/pretrained_model --trials 5 --out-dir outputs/main/benchmark
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

EVAL_SEED_BASE = 100_000  # far from the recording seeds (0, 1, 2, ...): evaluation scenes are never training scenes


def build_methods(args, task: str) -> list:
    from lerobot_iris.evaluation.methods import ExpertReplay, PolicyMethod, RRTStarMethod

    methods = []
    wanted = set(args.methods) if args.methods else None

    def want(name):
        return wanted is None or name in wanted

    if want("expert_replay"):
        methods.append(ExpertReplay(task, args.image_size))
    if want("rrt_star"):
        methods.append(RRTStarMethod())
    checkpoints = {"act_goal_cvae": args.policy, "vanilla_bc": args.bc}
    for spec in args.ablation or []:
        name, _, path = spec.partition("=")
        if not path:
            raise SystemExit(f"--ablation expects NAME=PATH (e.g. rgb_only=outputs/rgb_only/...), got {spec!r}")
        checkpoints[name] = path
    for name, path in checkpoints.items():
        if path and want(name):
            methods.append(
                PolicyMethod(name, path, device=args.device, lookahead=args.lookahead, replan_every=args.replan_every)
            )
    return methods


def deployment_settings(args) -> str:
    """The policies' deployment overrides, for the results header ('' when the checkpoints' own are used)."""
    parts = []
    if args.lookahead is not None:
        parts.append(f"lookahead k = {args.lookahead}")
    if args.replan_every is not None:
        parts.append(f"re-planning every {args.replan_every} steps")
    return f"policies' {' and '.join(parts)}, " if parts else ""


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--policy", help="act_goal_cvae checkpoint (a pretrained_model folder)")
    parser.add_argument("--bc", help="vanilla_bc checkpoint")
    parser.add_argument("--ablation", action="append", help="NAME=PATH of an ablation checkpoint (repeatable)")
    parser.add_argument("--methods", nargs="*", help="run only these methods (default: all available)")
    parser.add_argument("--tasks", nargs="*", default=["push_in", "push_in_obstacle"])
    parser.add_argument("--trials", type=int, default=10, help="seeded trials per task and method (paper: 10)")
    parser.add_argument("--seed", type=int, default=EVAL_SEED_BASE, help="seed of the first trial")
    parser.add_argument("--no-randomize", action="store_true", help="evaluate in the clean simulator")
    parser.add_argument("--max-steps", type=int, default=540, help="30 Hz steps per trial (18 s)")
    parser.add_argument("--videos", type=int, default=1, help="trials per task and method recorded to video")
    parser.add_argument("--image-size", type=int, default=224)
    parser.add_argument("--imagenet-weights", help="ResNet-18 ImageNet weights for S_vis (else torchvision's cache)")
    parser.add_argument(
        "--lookahead",
        type=int,
        help="deployment lookahead k of the policy checkpoints (the command is the chunk's q̂_{t+k});\n"
        "default: each checkpoint's own (the paper's k = 1)",
    )
    parser.add_argument(
        "--replan-every",
        type=int,
        help="the policy checkpoints plan on every n-th step and repeat their command between (the paper's\n"
        "10 Hz over 30 Hz frames: 3); default: each checkpoint's own (1, every step)",
    )
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out-dir", default="outputs/benchmark")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")

    from tqdm import tqdm

    from lerobot_iris.envs.iris_env import IrisEnv
    from lerobot_iris.evaluation import report
    from lerobot_iris.evaluation.rollout import run_trial
    from lerobot_iris.kinematics import IrisKinematics
    from lerobot_iris.metrics import compute_episode_metrics, summarize
    from lerobot_iris.metrics.visual_alignment import VisualAlignment

    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    kin = IrisKinematics()
    visual = VisualAlignment(args.imagenet_weights)
    seeds = [args.seed + i for i in range(args.trials)]

    trials_by_key: dict = {}
    episode_rows, metrics_by_key = [], {}
    started = time.perf_counter()
    for task in args.tasks:
        env = IrisEnv(
            task=task,
            randomize=not args.no_randomize,
            observation_width=args.image_size,
            observation_height=args.image_size,
        )
        methods = build_methods(args, task)
        with tqdm(total=len(methods) * len(seeds), desc=f"iris-benchmark {task}", unit="trial") as bar:
            for method in methods:
                for i, seed in enumerate(seeds):
                    bar.set_postfix_str(f"{method.name} seed {seed}")
                    trial = run_trial(env, method, seed, args.max_steps, keep_frames=i < args.videos)
                    metrics = compute_episode_metrics(trial.record, kin, visual if visual.available else None)
                    trials_by_key.setdefault((task, method.name), []).append(trial)
                    metrics_by_key.setdefault((task, method.name), []).append(metrics)
                    episode_rows.append(
                        {
                            **metrics.as_dict(),
                            "ended_by": trial.terminated_by,
                            "note": trial.note,
                            "steps": len(trial.record.timestamps),
                        }
                    )
                    bar.update()
                method.close()
        env.close()

    summary = [summarize(m) for m in metrics_by_key.values()]
    report.write_csv(out_dir / "episodes.csv", episode_rows)
    report.write_csv(out_dir / "summary.csv", summary)
    table = report.markdown_table(summary, visual.reason)
    settings = (
        f"{args.trials} seeded trials per task and method (seeds {seeds[0]}..{seeds[-1]}), randomisation "
        f"{'off' if args.no_randomize else 'on'}, at most {args.max_steps} steps of 1/30 s per trial, "
        f"{deployment_settings(args)}"
        f"{time.perf_counter() - started:.0f} s wall clock."
    )
    (out_dir / "results.md").write_text(f"# iris-benchmark\n\n{settings}\n\n{table}")
    (out_dir / "results.json").write_text(json.dumps({"settings": vars(args), "summary": summary}, indent=2))
    report.plot_results(out_dir, trials_by_key, summary)
    (out_dir / "videos").mkdir(exist_ok=True)
    report.write_videos(out_dir / "videos", trials_by_key, fps=30)
    print(f"\n{settings}\n\n{table}\nwritten to {out_dir}/")


if __name__ == "__main__":
    main()
