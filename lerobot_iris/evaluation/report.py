"""Write the benchmark's results: per-episode CSV, a summary CSV, a markdown table with the paper's columns beside the
paper's Table II, plots (camera paths, framing error over time, per-method bars) and rollout videos."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

# The paper's Table II (10 trials each; iris_facts.md §8): success, S_vis, jerk, framing error (px), SRR, latency.
PAPER_TABLE_II = {
    "expert_replay": ("Human replay", "90 %", "0.874", "3.64", "105.7", "67.1 %", "—"),
    "rrt_star": ("RRT*", "10 %", "0.636", "0.22", "219.6", "10.5 %", "—"),
    "act_goal_cvae": ("ACT-CVAE (ours)", "90 %", "0.847", "0.61", "183.6", "33.1 %", "9.2 ms"),
    "incremental": ("Incremental", "0 %", "", "", "", "", ""),
    "rgb_only": ("RGB only", "0 %", "", "", "", "", ""),
    "rgb_goal": ("RGB + goal", "0 %", "", "", "", "", ""),
}

METHOD_LABELS = {
    "expert_replay": "Expert replay (teach & repeat)",
    "rrt_star": "RRT*",
    "act_goal_cvae": "ACT-CVAE",
    "vanilla_bc": "Vanilla BC",
    "incremental": "ACT-CVAE, incremental actions",
    "rgb_goal": "ACT-CVAE, RGB + goal",
    "rgb_only": "ACT-CVAE, RGB only",
}


def _fmt(value, digits=2, percent=False, unit=""):
    if value is None:
        return "n/a"
    if isinstance(value, float) and math.isnan(value):
        return "—"
    if percent:
        return f"{100 * value:.0f} %"
    return f"{value:.{digits}f}{unit}"


def write_csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def markdown_table(summary: list[dict], s_vis_note: str | None) -> str:
    header = (
        "| task | method | success | S_vis | jerk (m/s³) | framing, last (px) | framing, mean (px) | SRR | latency |"
        " pose error (cm / °) | collisions | min clearance (cm) |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for row in summary:
        lines.append(
            f"| {row['task']} | {METHOD_LABELS.get(row['method'], row['method'])} | "
            f"{_fmt(row['success_rate'], percent=True)} | {_fmt(row['s_vis'], 3)} | {_fmt(row['jerk'], 2)} | "
            f"{_fmt(row['framing_error_last'], 1)} | {_fmt(row['framing_error_mean'], 1)} | "
            f"{_fmt(row['srr'], percent=True)} | {_fmt(row['latency_ms'], 1, unit=' ms')} | "
            f"{_fmt(row['position_error'] * 100, 1)} / {_fmt(row['direction_error_deg'], 1)} | "
            f"{_fmt(row['collision_rate'], percent=True)} | {_fmt(row['min_clearance'] * 100, 1)} |"
        )
    paper = (
        "\nThe paper's Table II (real arm, 10 trials per method, both tasks together):\n\n"
        "| method | success | S_vis | jerk | framing (px) | SRR | latency |\n|---|---|---|---|---|---|---|\n"
        + "\n".join(f"| {' | '.join(v)} |" for v in PAPER_TABLE_II.values())
        + "\n"
    )
    note = f"\nS_vis: {s_vis_note}\n" if s_vis_note else ""
    return header + "\n".join(lines) + "\n" + note + paper


def plot_results(out_dir: Path, trials_by_key: dict, summary: list[dict]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    tasks = sorted({task for task, _ in trials_by_key})
    methods = list(dict.fromkeys(method for _, method in trials_by_key))

    # Camera paths, top view and side view, first trials of each method.
    for task in tasks:
        fig, (top, side) = plt.subplots(1, 2, figsize=(12, 5))
        for i, method in enumerate(methods):
            for j, trial in enumerate(trials_by_key.get((task, method), [])[:3]):
                p = trial.camera_positions
                kw = {"color": f"C{i}", "alpha": 0.8, "label": METHOD_LABELS.get(method, method) if j == 0 else None}
                top.plot(p[:, 0], p[:, 1], **kw)
                side.plot(p[:, 0], p[:, 2], **kw)
                top.plot(*p[-1, :2], "o", color=f"C{i}")
        top.set(xlabel="x (m)", ylabel="y (m)", title=f"{task}: camera paths, top view", aspect="equal")
        side.set(xlabel="x (m)", ylabel="z (m)", title="side view", aspect="equal")
        top.legend(fontsize=8)
        written.append(_save(fig, out_dir / f"camera_paths_{task}.png"))

        fig, ax = plt.subplots(figsize=(8, 4))
        for i, method in enumerate(methods):
            for j, trial in enumerate(trials_by_key.get((task, method), [])[:3]):
                t = trial.record.timestamps
                label = METHOD_LABELS.get(method, method) if j == 0 else None
                ax.plot(t, trial.framing_errors, color=f"C{i}", alpha=0.8, label=label)
        ax.set(xlabel="time (s)", ylabel="framing error (px)", title=f"{task}: framing error over time")
        ax.legend(fontsize=8)
        written.append(_save(fig, out_dir / f"framing_error_{task}.png"))

    # Per-method bars.
    columns = [
        ("success_rate", "success rate"),
        ("jerk", "jerk (m/s³)"),
        ("framing_error_last", "framing, last (px)"),
        ("srr", "SRR"),
    ]
    fig, axes = plt.subplots(1, len(columns), figsize=(4 * len(columns), 4))
    width = 0.8 / max(1, len(tasks))
    for ax, (key, label) in zip(axes, columns, strict=True):
        for k, task in enumerate(tasks):
            values = [
                next((r[key] for r in summary if r["task"] == task and r["method"] == m), np.nan) for m in methods
            ]
            ax.bar(np.arange(len(methods)) + k * width, values, width, label=task)
        ax.set_xticks(np.arange(len(methods)) + width * (len(tasks) - 1) / 2)
        ax.set_xticklabels([METHOD_LABELS.get(m, m) for m in methods], rotation=35, ha="right", fontsize=8)
        ax.set_title(label)
    axes[0].legend(fontsize=8)
    written.append(_save(fig, out_dir / "methods.png"))
    return written


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_videos(out_dir: Path, trials_by_key: dict, fps: int) -> list[Path]:
    from lerobot.utils.io_utils import write_video

    written = []
    for (task, method), trials in trials_by_key.items():
        for trial in trials:
            if not trial.wrist_frames:
                continue
            frames = [_side_by_side(o, w) for o, w in zip(trial.overview_frames, trial.wrist_frames, strict=True)]
            path = out_dir / f"{task}_{method}_seed{trial.record.seed}.mp4"
            write_video(path, frames, fps)
            written.append(path)
    return written


def _side_by_side(overview: np.ndarray, wrist: np.ndarray) -> np.ndarray:
    """The overview render with the wrist view beside it, scaled to the same height."""
    h = overview.shape[0]
    scale = h / wrist.shape[0]
    rows = (np.arange(h) / scale).astype(int).clip(0, wrist.shape[0] - 1)
    cols = (np.arange(int(wrist.shape[1] * scale)) / scale).astype(int).clip(0, wrist.shape[1] - 1)
    return np.concatenate([overview, wrist[rows][:, cols]], axis=1)
