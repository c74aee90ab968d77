#!/usr/bin/env bash
# Regenerates the model's pictures and tables in docs/ from the shipped model (docs/model.md).
#   scripts/make_model_docs.sh [CHECKPOINT]   (the checkpoint only for the training curve)
set -euo pipefail
cd "$(dirname "$0")/.."
B=.venv/bin/pgt2m
ckpt="${1:-${PGT2M_CACHE:-$HOME/.cache/pgt2m}/runs/default/checkpoint.pt}"
[ -f "$ckpt" ] && $B eval curve "$ckpt" --out docs/training-curve.png
i=0
while IFS= read -r prompt; do
  i=$((i + 1))
  $B generate "$prompt" --seconds 6 --seed 0 --out "/tmp/pgt2m-doc-$i.npz" --preview "docs/generated-$i.png"
done <<'PROMPTS'
a person raises the right hand
a person bows
a person jumps twice and then sits down
a person walks forward, then waves with the right hand
a person walks and turns left
PROMPTS
i=0
while IFS= read -r text; do
  i=$((i + 1))
  $B memory show "$text" --out "docs/memory-$i.png"
done <<'TEXTS'
a person bows
a person raises the right hand
a person kicks
a person waves with the left hand
a person walks and turns left
TEXTS
.venv/bin/python scripts/make_figure3.py
$B eval probes --on-data --out docs/probes.md
$B eval picks --n 20 > docs/picks.txt
$B bench generate --json > docs/bench-generate.json
# docs/bench-train.json is the AMX machine's measurement (bfloat16 is slower than float32 without
# AMX): a run elsewhere is printed, not written over it.
train_json="$($B bench train --json)"
echo "$train_json"
if echo "$train_json" | grep -q '"amx": true'; then echo "$train_json" > docs/bench-train.json; fi
