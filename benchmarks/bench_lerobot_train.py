"""Training throughput through the stock ``lerobot-train``: act_goal_cvae on a recorded sim dataset, one after the
other in one run, in setups that each add one of this package's changes to the one before:

- ``lerobot``: LeRobot 0.6.1's dataset reader, torch's dropout and LeRobot's (looped) AdamW: all stock;
- ``columns``: + column-wise reads (``lerobot_iris.compat.dataset_columns``);
- ``kept_frames``: + decoded frames kept in memory (``lerobot_iris.compat.decoded_frames``);
- ``fast_update``: + NumPy-drawn dropout masks and the fused AdamW (``lerobot_iris.policies.dropout`` / ``optim``):
  the default, everything on.

Each run trains from scratch, with a feature cache of its own, for ``--epochs`` passes over the dataset, logging once
per pass; the samples per second come from the last pass's average step time (``updt_s`` + ``data_s``, as LeRobot logs
them), when both caches are warm. The first pass is reported too. Prints a table; ``--out`` writes JSON.

    MUJOCO_GL=egl python benchmarks/bench_lerobot_train.py --episodes 4 --epochs 2 --out results/lerobot_train.json
    python benchmarks/bench_lerobot_train.py --dataset-root outputs/main/data --repo-id local/iris_sim \
        --setups kept_frames fast_update
"""

import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "configs" / "train_act_goal_cvae.json"
BIN = Path(sys.executable).parent
LOG_LINE = re.compile(r"step:\S+ .*?epch:(?P<epoch>[\d.]+) .*?updt_s:(?P<update>[\d.]+) data_s:(?P<data>[\d.]+)")
# The setups compared: environment settings of the lerobot-train process and its DataLoader workers (the dataset
# reader), and lerobot-train arguments (the update step).
TORCH_UPDATE = ["--policy.fast_cpu_dropout=false", "--policy.optimizer_fused=false"]
SETUPS = {
    "lerobot": ({"LEROBOT_IRIS_KEEP_LEROBOT_DATASET_READER": "1"}, TORCH_UPDATE),  # LeRobot 0.6.1's reader
    "columns": ({"LEROBOT_IRIS_FRAME_CACHE_MB": "0"}, TORCH_UPDATE),  # column-wise reads, frames decoded every read
    "kept_frames": ({}, TORCH_UPDATE),  # column-wise reads and decoded frames kept
    "fast_update": ({}, []),  # and the cheaper dropout masks and fused AdamW: the default
}
EPOCH_OF_THE_PAPER = 11_000  # clips in the paper's dataset (iris_facts.md §6): the epoch the target is about


def record(root: Path, episodes: int) -> None:
    cmd = [str(BIN / "iris-record-sim"), "--task", "all", "--episodes", str(episodes), "--root", str(root)]
    subprocess.run(cmd + ["--repo-id", "local/iris_bench"], check=True, stdout=subprocess.DEVNULL)


def frame_count(root: Path) -> int:
    return json.loads((root / "meta" / "info.json").read_text())["total_frames"]


def train(root: Path, repo_id: str, steps_per_epoch: int, epochs: int, batch: int, threads: int, setup: str, workers):
    """One lerobot-train run; its per-pass (updt_s, data_s) averages and wall time."""
    reader_env, update_args = SETUPS[setup]
    with tempfile.TemporaryDirectory(prefix="bench_lerobot_train_") as tmp:
        env = dict(os.environ, HF_HUB_OFFLINE="1", OMP_NUM_THREADS=str(threads), **reader_env)
        steps = steps_per_epoch * epochs
        cmd = [
            str(BIN / "lerobot-train"),
            f"--config_path={CONFIG}",
            f"--dataset.repo_id={repo_id}",
            f"--dataset.root={root}",
            "--policy.pretrained_backbone_weights=null",
            f"--policy.backbone_feature_cache_dir={tmp}/feature_cache",
            f"--batch_size={batch}",
            f"--steps={steps}",
            f"--log_freq={steps_per_epoch}",
            f"--save_freq={steps}",
            f"--output_dir={tmp}/train",
            *update_args,
        ]
        if workers is not None:
            cmd.append(f"--num_workers={workers}")
        start = time.perf_counter()
        result = subprocess.run(cmd, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - start
    if result.returncode != 0:
        sys.exit(f"lerobot-train failed (setup {setup}):\n{result.stderr[-4000:]}")
    passes = [m.groupdict() for m in LOG_LINE.finditer(result.stdout + result.stderr)]
    if len(passes) != epochs:
        sys.exit(f"expected {epochs} log lines from lerobot-train, found {len(passes)}:\n{result.stderr[-4000:]}")
    samples_per_s = [batch / (float(p["update"]) + float(p["data"])) for p in passes]
    return {
        "wall_s": wall,
        "samples_per_s_first_pass": samples_per_s[0],
        "samples_per_s_last_pass": samples_per_s[-1],
        "update_s_last_pass": float(passes[-1]["update"]),
        "data_s_last_pass": float(passes[-1]["data"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dataset-root", type=Path, default=None, help="a LeRobot dataset (default: record one)")
    parser.add_argument("--repo-id", default="local/iris_bench")
    parser.add_argument("--episodes", type=int, default=4, help="episodes to record when no dataset is given")
    parser.add_argument("--epochs", type=int, default=3, help="passes over the dataset per run (at least 2)")
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--threads", type=int, default=1, help="torch threads of the training process (main.sh: 1)")
    parser.add_argument("--num-workers", type=int, default=None, help="DataLoader workers (default: the config's, 2)")
    parser.add_argument("--setups", nargs="+", choices=list(SETUPS), default=list(SETUPS), help="in this order")
    parser.add_argument("--out", default=None, help="write the results as JSON here")
    args = parser.parse_args()
    if args.epochs < 2:
        parser.error(f"--epochs must be at least 2 (the last pass is measured with warm caches), got {args.epochs}")

    with tempfile.TemporaryDirectory(prefix="bench_lerobot_train_data_") as tmp:
        root = args.dataset_root
        if root is None:
            root = Path(tmp) / "data"
            print(f"recording {args.episodes} expert episodes ...", flush=True)
            record(root, args.episodes)
        frames = frame_count(root)
        steps_per_epoch = math.ceil(frames / args.batch_size)
        res = {"frames": frames, "batch_size": args.batch_size, "epochs": args.epochs, "threads": args.threads}
        res["num_workers"] = args.num_workers
        for setup in args.setups:
            print(f"lerobot-train, {args.epochs} x {steps_per_epoch} steps, setup: {setup} ...", flush=True)
            res[setup] = train(
                root, args.repo_id, steps_per_epoch, args.epochs, args.batch_size, args.threads, setup, args.num_workers
            )
    base = res[args.setups[0]]
    for setup in args.setups:
        res[setup]["speedup_last_pass"] = res[setup]["samples_per_s_last_pass"] / base["samples_per_s_last_pass"]
        res[setup]["paper_epoch_s"] = EPOCH_OF_THE_PAPER / res[setup]["samples_per_s_last_pass"]

    print(f"\nlerobot-train act_goal_cvae, {frames} frames, batch {args.batch_size}, {args.threads} torch thread(s)")
    print(
        f"{'setup':12s} {'first pass':>11s} {'last pass':>10s} {'ratio':>7s} {'update s':>9s} {'data s':>7s} "
        f"{EPOCH_OF_THE_PAPER:,}-clip epoch"
    )
    for setup in args.setups:
        r = res[setup]
        print(
            f"{setup:12s} {r['samples_per_s_first_pass']:9.1f}/s {r['samples_per_s_last_pass']:8.1f}/s "
            f"{r['speedup_last_pass']:6.2f}x {r['update_s_last_pass']:9.3f} {r['data_s_last_pass']:7.3f} "
            f"{r['paper_epoch_s']:8.0f} s"
        )
    print(f"(ratio: to {args.setups[0]}, warm; the paper's epoch: 300 s on an RTX 4090)")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=2))
        print("wrote", args.out)


if __name__ == "__main__":
    main()
