#!/usr/bin/env bash
# The long fuzz run: tests/test_fuzz.py under the "long" Hypothesis profile (100,000 inputs each
# for the BVH reader and the clip loader, 100,000 for the joint-map loader; the prompt tests
# stay at 300), with the accepted/rejected counts written to FILE (default fuzz-report.json).
#   scripts/fuzz.sh [FILE] [PYTEST ARGS...]
set -euo pipefail
cd "$(dirname "$0")/.."
report="$(realpath -m "${1:-fuzz-report.json}")"; shift || true
HYPOTHESIS_PROFILE=long PGT2M_FUZZ_REPORT="$report" .venv/bin/python -m pytest -q -p no:cacheprovider tests/test_fuzz.py "$@"
cat "$report"; echo
