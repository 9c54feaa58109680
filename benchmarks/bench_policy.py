"""Benchmark of the act_goal_cvae policy: deployment latency and training throughput, fast path vs naive, side by side.

1. `select_action` latency per step at 224 × 224: the feature history (one backbone pass per new frame, the goal's
   features cached per episode) vs recomputing all nine backbone passes (8 history frames + goal) every step.
2. Training samples per second (forward + backward + AdamW step on batches as lerobot-train hands them over): with the
   backbone feature cache warm vs without the cache; and, both with the cache warm, the policies' update step
   (NumPy-drawn dropout masks, fused AdamW) vs torch's dropout and LeRobot's looped AdamW.

Prints a table and, with --out, writes JSON. Numbers are wall-clock on whatever machine runs it; the ratios are what
matter (both sides run in the same process, interleaved).

    python benchmarks/bench_policy.py --out results/bench_policy.json
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import torch
from lerobot.configs import FeatureType, PolicyFeature

from lerobot_iris.policies.act_goal_cvae.configuration_act_goal_cvae import GOAL_IMAGE_KEY, ActGoalCvaeConfig
from lerobot_iris.policies.act_goal_cvae.modeling_act_goal_cvae import ActGoalCvaePolicy, count_parameters

CAM = "observation.images.wrist"


def make_policy(size: int, device: str, cache: bool, **overrides) -> ActGoalCvaePolicy:
    torch.manual_seed(0)
    cfg = ActGoalCvaeConfig(
        **overrides,
        device=device,
        pretrained_backbone_weights=None,
        image_size=(size, size),
        cache_backbone_features=cache,
        push_to_hub=False,
        input_features={
            "observation.state": PolicyFeature(FeatureType.STATE, (6,)),
            CAM: PolicyFeature(FeatureType.VISUAL, (3, size, size)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (6,))},
    )
    stats = {k: {"mean": torch.zeros(6), "std": torch.ones(6)} for k in ("observation.state", "action")}
    return ActGoalCvaePolicy(cfg, dataset_stats=stats).to(device)


def sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


BLOCK = 10  # latency steps per side before switching to the other
TRAIN_WARMUP_STEPS = 2  # training steps per side that are run but not timed


def bench_latency(policy: ActGoalCvaePolicy, size: int, steps: int, device: str) -> dict:
    g = torch.Generator().manual_seed(0)
    frames = [torch.randn(1, 3, size, size, generator=g).to(device) for _ in range(steps + 8)]
    states = [torch.randn(1, 6, generator=g).to(device) for _ in range(steps + 8)]
    goal = torch.randn(1, 3, size, size, generator=g).to(device)
    s = policy.config.n_obs_steps

    def fast(t):
        return policy.select_action({CAM: frames[t], "observation.state": states[t], GOAL_IMAGE_KEY: goal})

    def naive(t):
        # Keep raw images and recompute every backbone pass (8 history frames + the goal) each step.
        idx = [max(0, t - s + 1 + j) for j in range(s)]
        batch = {
            CAM: torch.stack([frames[i][0] for i in idx]).unsqueeze(0),
            "observation.state": torch.stack([states[i][0] for i in idx]).unsqueeze(0),
            GOAL_IMAGE_KEY: goal,
        }
        chunk = policy.predict_action_chunk(batch)
        target = policy._action_to_raw(chunk[:, policy.config.lookahead - 1])
        return policy._action_from_raw(policy.filter_command(target, policy._state_to_raw(states[t])))

    times = {"history": [], "recompute": []}
    policy.reset()
    for t in range(3):  # warm-up
        fast(t)
        naive(t)
    policy.reset()
    # Alternating blocks of BLOCK steps, not single calls: a deployment runs one path step after step, and a naive
    # call between two fast ones evicts the fast path's working set (about 75 MB of weights) from the CPU caches.
    # Blocks still cancel slow drift between the two sides.
    for start in range(0, steps, BLOCK):
        for name, fn in (("history", fast), ("recompute", naive)):
            for t in range(start, min(start + BLOCK, steps)):
                sync(device)
                t0 = time.perf_counter()
                with torch.inference_mode():  # as lerobot-eval and lerobot-rollout call select_action
                    fn(t)
                sync(device)
                times[name].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) * 1e3 for k, v in times.items()}
    return {
        "select_action_ms_median_history": med["history"],
        "select_action_ms_median_recompute": med["recompute"],
        "select_action_ms_p90_history": sorted(times["history"])[int(0.9 * steps)] * 1e3,
        "latency_speedup": med["recompute"] / med["history"],
    }


def train_batches(n_batches: int, batch_size: int, size: int, n_frames: int, device: str):
    """Batches shaped like lerobot-train's (window of 8 + goal frame), drawn from `n_frames` dataset frames."""
    g = torch.Generator().manual_seed(1)
    images = torch.randn(n_frames, 3, size, size, generator=g)
    ep_len = 50
    batches = []
    for _ in range(n_batches):
        index = torch.randint(0, n_frames, (batch_size,), generator=g)
        ep = index // ep_len
        start, last = ep * ep_len, torch.clamp((ep + 1) * ep_len - 1, max=n_frames - 1)
        offsets = torch.arange(-7, 1)
        frames = torch.maximum(index[:, None] + offsets, start[:, None])
        pad = torch.cat([(index[:, None] + offsets) < start[:, None], torch.ones(batch_size, 1, dtype=torch.bool)], 1)
        win = torch.cat([frames, last[:, None]], dim=1)
        batches.append(
            {
                CAM: images[win].to(device),
                f"{CAM}_is_pad": pad.to(device),
                "observation.state": torch.randn(batch_size, 9, 6, generator=g).to(device),
                "action": torch.randn(batch_size, 15, 6, generator=g).to(device),
                "action_is_pad": torch.zeros(batch_size, 15, dtype=torch.bool).to(device),
                "index": index.to(device),
                "episode_index": ep.to(device),
            }
        )
    return batches


def bench_training(size: int, batch_size: int, steps: int, device: str) -> dict:
    n_frames = 200
    batches = train_batches(steps, batch_size, size, n_frames, device)
    results = {}
    policies = {
        "cached": make_policy(size, device, cache=True),
        "uncached": make_policy(size, device, cache=False),
        # The cache warm too, but torch's dropout and LeRobot's looped AdamW: what the update step's speed-ups give.
        "torch_update": make_policy(size, device, cache=True, fast_cpu_dropout=False, optimizer_fused=False),
    }
    # Warm the caches on every frame once (the first epoch), as lerobot-train would after one pass over the data.
    warm_batches = train_batches(max(1, 4 * n_frames // batch_size), batch_size, size, n_frames, device)
    for name in ("cached", "torch_update"):
        warm = policies[name]
        warm.eval()
        t0 = time.perf_counter()
        for b in warm_batches:
            warm._window_inputs(b, use_cache=True)
        results.setdefault("cache_fill_s", time.perf_counter() - t0)  # the first's (both fill the same frames)
        results.setdefault("cache_entries", len(warm._feature_cache))
    times = {name: [] for name in policies}
    # The optimizer lerobot-train builds: the policy's preset (the fused AdamW).
    optims = {name: p.config.get_optimizer_preset().build(p.get_optim_params()) for name, p in policies.items()}
    for p in policies.values():
        p.train()
    for i, batch in enumerate(batches):
        for name, p in policies.items():
            sync(device)
            t0 = time.perf_counter()
            loss, _ = p.forward(batch)
            optims[name].zero_grad()
            loss.backward()
            optims[name].step()
            sync(device)
            if i >= TRAIN_WARMUP_STEPS:
                times[name].append(time.perf_counter() - t0)
    for name, ts in times.items():
        results[f"train_samples_per_s_{name}"] = batch_size / statistics.median(ts)
    results["train_speedup"] = results["train_samples_per_s_cached"] / results["train_samples_per_s_uncached"]
    results["update_speedup"] = results["train_samples_per_s_cached"] / results["train_samples_per_s_torch_update"]
    results["cache_mismatches"] = policies["cached"]._feature_cache.mismatches
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=224)
    parser.add_argument("--latency-steps", type=int, default=30)
    parser.add_argument("--train-steps", type=int, default=12)
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--out", default=None, help="write the results as JSON here")
    args = parser.parse_args()
    if args.latency_steps < 1:
        parser.error(f"--latency-steps must be at least 1, got {args.latency_steps}")
    if args.train_steps <= TRAIN_WARMUP_STEPS:
        parser.error(f"--train-steps must exceed the {TRAIN_WARMUP_STEPS} untimed warm-up steps: {args.train_steps}")
    if args.threads:
        torch.set_num_threads(args.threads)

    policy = make_policy(args.size, args.device, cache=False)
    res = {
        "device": args.device if args.device == "cpu" else torch.cuda.get_device_name(),
        "cpu": platform.processor() or platform.machine(),
        "torch_threads": torch.get_num_threads(),
        "image_size": args.size,
        "batch_size": args.batch_size,
        "parameters": count_parameters(policy),
    }
    res.update(bench_latency(policy, args.size, args.latency_steps, args.device))
    res.update(bench_training(args.size, args.batch_size, args.train_steps, args.device))

    rows = [
        ("select_action median (ms)", res["select_action_ms_median_history"], res["select_action_ms_median_recompute"]),
        ("train samples/s", res["train_samples_per_s_cached"], res["train_samples_per_s_uncached"]),
        ("  with torch's update", res["train_samples_per_s_cached"], res["train_samples_per_s_torch_update"]),
    ]
    where = f"{res['device']} ({res['torch_threads']} threads)"
    print(f"\nact_goal_cvae on {where}, {args.size} px, batch {args.batch_size}")
    print(f"{'':28s} {'fast path':>12s} {'naive':>12s} {'ratio':>8s}")
    for name, fast, naive in rows:
        ratio = naive / fast if "ms" in name else fast / naive
        print(f"{name:28s} {fast:12.2f} {naive:12.2f} {ratio:7.1f}x")
    print(
        "(fast path: feature history / warm feature cache, NumPy dropout masks, fused AdamW; naive: 9 backbone passes "
        "per step / no cache; torch's update: the cache, torch's dropout and the looped AdamW)"
    )
    print("parameters:", json.dumps(res["parameters"]))
    if args.out:
        from pathlib import Path

        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=2))
        print("wrote", args.out)


if __name__ == "__main__":
    main()
