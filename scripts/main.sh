#!/usr/bin/env bash
# The main job: record simulated expert demonstrations -> train act_goal_cvae (and the vanilla BC baseline) with the
# stock lerobot-train -> iris-benchmark (every method, both tasks, seeded trials), ending with the results table.
#
#   scripts/main.sh            the full run (see README for its duration on a 2-core CPU)
#   scripts/main.sh --quick    a smoke run: 3 episodes, 40 training steps per policy, 2 trials per task
#
# Sizes of the full run (environment overrides): IRIS_EPISODES=16 episodes in all (the two tasks alternate),
# IRIS_ACT_STEPS=1400 and IRIS_BC_STEPS=400 training steps at batch 32, IRIS_TRIALS=5 trials per task and method.
#
# Offline and CPU-only. Outputs go to ${IRIS_MAIN_OUT:-outputs/main} (or outputs/main-quick). Each stage is resumable:
# recording continues where it stopped, a finished training run is reused (delete its folder to retrain), and the
# benchmark is re-run every time. The backbone uses ImageNet weights when torchvision's cache has them
# ($TORCH_HOME/hub/checkpoints/resnet18-f37072fd.pth), and a random frozen ResNet-18 otherwise.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$IRIS_ROOT"

quick=0
for arg in "$@"; do
  case "$arg" in
    --quick) quick=1 ;;
    *) echo "usage: scripts/main.sh [--quick]" >&2; exit 2 ;;
  esac
done

if (( quick )); then
  out="${IRIS_MAIN_OUT:-outputs/main-quick}"; episodes=3; act_steps=40; bc_steps=40; trials=2
else
  out="${IRIS_MAIN_OUT:-outputs/main}"; episodes="${IRIS_EPISODES:-16}"; act_steps="${IRIS_ACT_STEPS:-1400}"
  bc_steps="${IRIS_BC_STEPS:-400}"; trials="${IRIS_TRIALS:-5}"
fi
mkdir -p "$out"
start=$SECONDS

weights=null
if python - <<'PY'
import sys
from lerobot_iris.metrics.visual_alignment import imagenet_weights_path
sys.exit(0 if imagenet_weights_path() else 1)
PY
then weights=ResNet18_Weights.IMAGENET1K_V1; fi
echo "[main] output: $out; backbone weights: $weights; $episodes episodes (the tasks alternate);" \
  "$act_steps + $bc_steps training steps; $trials trials per task and method"

echo "[main] 1/3 recording expert demonstrations of both tasks"
iris-record-sim --task all --episodes "$episodes" --root "$out/data" --repo-id local/iris_sim

train() {  # name, config file, steps
  local name=$1 config=$2 steps=$3 dir="$out/train_$1"
  if [[ -f "$dir/checkpoints/last/pretrained_model/model.safetensors" ]]; then
    echo "[main] $name: reusing $dir (delete it to retrain)"; return
  fi
  rm -rf "$dir"
  # One torch thread per process: beside the two data-loader workers, two threads in the training process made a warm
  # step slower here (1.07 vs 0.81 s at batch 32, with the decoded frames kept), and ~10x slower when the workers
  # still decoded every frame of every window.
  OMP_NUM_THREADS=1 lerobot-train --config_path="$config" --dataset.repo_id=local/iris_sim --dataset.root="$out/data" \
    --policy.pretrained_backbone_weights="$weights" --policy.backbone_feature_cache_dir="$out/feature_cache" \
    --steps="$steps" --save_freq="$steps" --output_dir="$dir" --job_name="$name"
}
echo "[main] 2/3 training with lerobot-train"
train act_goal_cvae configs/train_act_goal_cvae.json "$act_steps"
train vanilla_bc configs/train_vanilla_bc.json "$bc_steps"

echo "[main] 3/3 iris-benchmark"
iris-benchmark --policy "$out/train_act_goal_cvae/checkpoints/last/pretrained_model" \
  --bc "$out/train_vanilla_bc/checkpoints/last/pretrained_model" --trials "$trials" --out-dir "$out/benchmark"
echo "[main] done in $(( (SECONDS - start) / 60 )) min $(( (SECONDS - start) % 60 )) s; table: $out/benchmark/results.md"
