#!/usr/bin/env bash
# The long fuzz run: tests/test_fuzz.py under the "long" Hypothesis profile (100,000 inputs for
# each reader: the reader gate, BVH, joint map, clip, keys, HumanML3D, timeline, path, captions;
# PGT2M_FUZZ_EXAMPLES=N for another count; the prompt tests stay at 300), with the
# accepted/rejected counts written to FILE (default fuzz-report.json).
#   scripts/fuzz.sh [FILE] [PYTEST ARGS...]     e.g. scripts/fuzz.sh r.json -k "keys or timeline"
set -euo pipefail
cd "$(dirname "$0")/.."
report="$(realpath -m "${1:-fuzz-report.json}")"; shift || true
HYPOTHESIS_PROFILE=long PGT2M_FUZZ_REPORT="$report" .venv/bin/python -m pytest -q -p no:cacheprovider tests/test_fuzz.py "$@"
cat "$report"; echo
