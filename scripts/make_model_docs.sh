#!/usr/bin/env bash
# Regenerates the model's pictures and tables in docs/ from the shipped model (docs/model.md).
#   scripts/make_model_docs.sh [CHECKPOINT]   (the checkpoint only for the training curve)
set -euo pipefail
cd "$(dirname "$0")/.."
B=.venv/bin/pgt2m
ckpt="${1:-$HOME/.cache/pgt2m/runs/default/checkpoint.pt}"
[ -f "$ckpt" ] && $B eval curve "$ckpt" --out docs/training-curve.png
i=0
while IFS= read -r prompt; do
  i=$((i + 1))
  $B generate "$prompt" --seconds 6 --seed 0 --out "/tmp/pgt2m-doc-$i.npz" --preview "docs/generated-$i.png"
done <<'PROMPTS'
a person walks forward
an elderly person walks slowly
a person kicks with the right leg
a person walks forward, then waves with the right hand
a person bows, then raises both hands
PROMPTS
.venv/bin/python scripts/make_figure3.py
$B eval probes --out docs/probes.md
$B bench generate --json > docs/bench-generate.json
