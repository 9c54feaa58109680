"""``iris-chunk-error``: a policy checkpoint's open-loop chunk error on recorded episodes, against holding still.

    iris-chunk-error --policy outputs/main/train_act_goal_cvae/checkpoints/last/pretrained_model \
        --dataset-root outputs/main/data                       # the training episodes: can it fit them?
    iris-record-sim --task all --episodes 8 --seed 1000 --root outputs/heldout
    iris-chunk-error --policy ... --dataset-root outputs/heldout  # new scenes: does it generalise?

Prints one line (see ``lerobot_iris.evaluation.chunk_error`` for what the numbers mean); ``--out`` writes JSON.
"""

from __future__ import annotations

import argparse
import logging


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="iris-chunk-error", description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True, help="checkpoint (a pretrained_model folder)")
    parser.add_argument("--dataset-root", required=True, help="LeRobot dataset folder")
    parser.add_argument("--repo-id", default="local/iris_sim", help="the dataset's repo id (as recorded)")
    parser.add_argument("--episodes", type=int, nargs="*", help="episode indices (default: all)")
    parser.add_argument("--samples", type=int, default=96, help="frames drawn (seeded) from those episodes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", help="also write the report as JSON here")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if args.samples < 1:
        parser.error("--samples must be at least 1")

    from lerobot_iris.evaluation.chunk_error import policy_chunk_error, write_report

    report = policy_chunk_error(
        args.policy,
        args.dataset_root,
        args.repo_id,
        samples=args.samples,
        episodes=args.episodes,
        seed=args.seed,
        device=args.device,
    )
    print(report.format())
    if args.out:
        write_report(report, args.out)


if __name__ == "__main__":
    main()
