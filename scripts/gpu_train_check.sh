#!/usr/bin/env bash
# The GPU check of issue 28 (docs/training.md): on one GPU, a few hundred steps of the default and
# the HumanML3D-sized config, samples/s of each, and a GPU-trained checkpoint exported and sampled
# on the CPU. CORPUS: a built corpus folder (pgt2m data build ...); OUT: where runs go.
#   scripts/gpu_train_check.sh CORPUS OUT [STEPS]
set -euo pipefail
corpus=${1:?usage: scripts/gpu_train_check.sh CORPUS OUT [STEPS]}
out=${2:?usage: scripts/gpu_train_check.sh CORPUS OUT [STEPS]}
steps=${3:-300}
here=$(cd "$(dirname "$0")/.." && pwd)
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
for config in default humanml3d; do
  # --steps under the configs' warm-up is expected here (a warning says so); the rate is what is measured
  pgt2m train --config "$here/configs/$config.toml" --corpus "$corpus" --out "$out/$config" --device cuda \
      --steps "$steps" 2>&1 | tr '\r' '\n' | grep -E "^model:|samples/s|^step $steps:|^parameters|^checkpoint" | tail -5
done
python "$here/scripts/train_costs.py" "$here/configs/default.toml" --batch 32 --steps 4   # this machine's CPU, the same step
pgt2m export-model "$out/default/checkpoint.pt" --out "$out/model"
CUDA_VISIBLE_DEVICES= pgt2m generate "a person walks forward, then waves with the right hand" --seconds 4 \
    --model "$out/model" --out "$out/walk.npz"
