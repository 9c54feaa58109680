"""``iris-goal-frame``: write an episode's goal image (its last camera frame) to a picture file.

    iris-goal-frame --dataset-root data/iris_push_in --repo-id you/iris_push_in --episode 3 --out goal.png
    lerobot-rollout --strategy.type=base --robot.type=iris ... --robot.goal_image=goal.png --policy.path=...

The goal-conditioned policies (``act_goal_cvae``, ``vanilla_bc``) train with each episode's last frame as its goal;
on the arm, the goal of a new take is a picture of the wanted framing: this one, or any wrist-camera photo of it.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from lerobot_iris.features import OBS_WRIST_IMAGE


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="iris-goal-frame", description=__doc__.splitlines()[0])
    parser.add_argument("--dataset-root", required=True, help="LeRobot dataset folder")
    parser.add_argument("--repo-id", default="local/iris_sim", help="the dataset's repo id (as recorded)")
    parser.add_argument("--episode", type=int, required=True, help="episode index")
    parser.add_argument("--camera", default=OBS_WRIST_IMAGE, help="the camera feature whose last frame is the goal")
    parser.add_argument("--out", required=True, help="picture file to write (.png keeps it lossless)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")

    import cv2
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

    meta = LeRobotDatasetMetadata(args.repo_id, root=args.dataset_root)
    if not 0 <= args.episode < meta.total_episodes:
        parser.error(f"--episode {args.episode}: the dataset has episodes 0..{meta.total_episodes - 1}")
    if args.camera not in meta.camera_keys:
        parser.error(f"--camera {args.camera}: the dataset's cameras are {meta.camera_keys}")
    episode = LeRobotDataset(args.repo_id, root=args.dataset_root, episodes=[args.episode])
    frame = episode[len(episode) - 1][args.camera]  # (3, H, W) float in [0, 1], RGB
    rgb = (frame.clamp(0, 1) * 255).round().byte().permute(1, 2, 0).numpy()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise SystemExit(f"iris-goal-frame: could not write {out} (is the extension a picture format OpenCV knows?)")
    print(f"{out}: episode {args.episode}'s last {args.camera} frame ({rgb.shape[1]} x {rgb.shape[0]})")


if __name__ == "__main__":
    main()
