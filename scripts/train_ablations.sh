#!/bin/bash
# The equal-budget models of docs/results.md: ours, the no-pose (MDM-style) baseline and the
# no-temporal-encoder ablation, 1,000 steps each from scratch with configs/default.toml, exported
# to ~/.cache/pgt2m/eval/models/<variant> where `pgt2m eval table` finds them. Re-running skips
# finished runs and resumes a cut one. VARIANTS picks some of them; THREADS sets torch's threads
# (1 leaves the other core for other work).
set -euo pipefail
cd "$(dirname "$0")/.."
cache="${PGT2M_CACHE:-$HOME/.cache/pgt2m}"
STEPS=1000
for v in ${VARIANTS:-no_pose ours no_temporal}; do
  case $v in no_pose) flag=--no-pose ;; no_temporal) flag=--no-temporal-encoder ;; *) flag= ;; esac
  run="$cache/runs/abl1000-$v"
  step=$(.venv/bin/python -c "import sys, torch; print(torch.load(sys.argv[1], weights_only=False)['step'])" \
         "$run/checkpoint.pt" 2>/dev/null || echo 0)
  if [ "$step" -lt "$STEPS" ]; then
    resume=; [ "$step" -gt 0 ] && resume=--resume
    .venv/bin/pgt2m train --config configs/default.toml --steps "$STEPS" --max-minutes 0 --out "$run" ${THREADS:+--threads "$THREADS"} $flag $resume
  fi
  [ -f "$cache/eval/models/$v/model/model.json" ] || .venv/bin/pgt2m export-model "$run/checkpoint.pt" --out "$cache/eval/models/$v"
done
