#!/usr/bin/env bash
# The pictures of docs/realism.md, made with the shipped model: a contact sheet and a GIF of each
# prompt issue 26 named (5 s, seed 0), and the realism tables (pgt2m eval realism).
#   scripts/make_realism_docs.sh [OUT_DIR]   (default docs/realism)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-docs/realism}
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
i=0
while IFS= read -r prompt; do
  i=$((i + 1))
  name=$(echo "$prompt" | sed 's/^a person //; s/[^a-z]\+/-/g; s/-$//')
  .venv/bin/pgt2m generate "$prompt" --seconds 5 --seed 0 --out "$tmp/$name.npz" --json > "$tmp/$name.json"
  .venv/bin/pgt2m preview "$tmp/$name.npz" --out "$out/$name.png" --frames 12 > /dev/null
  .venv/bin/pgt2m preview "$tmp/$name.npz" --out "$out/$name.gif" --size 160x160 --frames 50 > /dev/null
  echo "$prompt: $(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["warnings"])' "$tmp/$name.json")"
done <<'PROMPTS'
a person sits down
a person walks forward, then sits down
a person jumps forward twice
a person kicks with the left leg
a person takes three steps back
a person punches with the right fist
PROMPTS
.venv/bin/pgt2m eval realism --out "$out/tables.md" > /dev/null  # ~1 min
echo "wrote $out"
