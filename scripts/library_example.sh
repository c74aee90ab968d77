#!/usr/bin/env bash
# The small public library of docs/own-mocap.md: 23 CMU Graphics Lab takes (mocap.cs.cmu.edu, on
# the iClone rig, from ../shared/data/cmu-iclone-bvh.tar.xz) in DIR/takes and the tutorial's
# hand-written captions in DIR/captions.csv (docs/examples/library-captions.csv).
#   scripts/library_example.sh DIR
set -euo pipefail
dest=${1:?usage: scripts/library_example.sh DIR}
here=$(cd "$(dirname "$0")/.." && pwd)
archive=${PGT2M_SHARED_DATA:-$here/../shared/data}/cmu-iclone-bvh.tar.xz
[ -f "$archive" ] || { echo "library_example: $archive not found"; exit 2; }
mkdir -p "$dest/takes"
members=$(tail -n +2 "$here/docs/examples/library-captions.csv" | cut -d, -f1 | sort -u |
          while read -r f; do echo "All_BVH/subjects/${f%%_*}/$f"; done)
# names in the captions that the archive lacks (the tutorial's deliberate "missing_take") are skipped
existing=$(tar -tJf "$archive" | grep -Fx -f <(echo "$members") || true)
tar -xJf "$archive" -C "$dest/takes" --strip-components=3 $existing
cp "$here/docs/examples/library-captions.csv" "$dest/captions.csv"
echo "library_example: $(ls "$dest/takes" | wc -l) takes in $dest/takes, captions in $dest/captions.csv"
