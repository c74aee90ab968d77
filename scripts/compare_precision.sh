#!/usr/bin/env bash
# bfloat16 autocast against float32 on the default config: the same seed, batches and noise,
# 300 steps each, validated every 50; prints both curves. Usage: scripts/compare_precision.sh [STEPS]
set -euo pipefail
steps=${1:-300}
out=${PGT2M_CACHE:-$HOME/.cache/pgt2m}/runs/precision
for p in fp32 bf16; do
  rm -rf "$out/$p"
  .venv/bin/pgt2m train --config configs/default.toml --steps "$steps" --precision "$p" --threads 1 --out "$out/$p" >/dev/null 2>&1 &
done
wait
.venv/bin/python - "$out" <<'PY'
import sys, torch
out = sys.argv[1]
h = {p: torch.load(f"{out}/{p}/checkpoint.pt", weights_only=False)["history"] for p in ("fp32", "bf16")}
print("step  train fp32  train bf16  val fp32  val bf16")
for a, b in zip(h["fp32"], h["bf16"]):
    va, vb = a.get("val_loss"), b.get("val_loss")
    print(f"{a['step']:4d}  {a['loss']:10.4f}  {b['loss']:10.4f}  " + (f"{va:8.4f}  {vb:8.4f}" if va is not None else ""))
PY
