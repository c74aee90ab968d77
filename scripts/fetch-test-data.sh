#!/usr/bin/env bash
# Test fixtures that come from a package registry rather than from the repository:
#   cmu-01_01.bvh  CMU subject 01 trial 01 in the common cgspeed/MotionBuilder naming, from Debian's
#                  assimp-testmodels (BSD-3-clause package; CMU data terms: free for research and
#                  commercial use). The retargeting test uses it as a skeleton no map was tuned on.
# Best effort: without apt-get (or not root) it says so and the test that needs it skips.
set -u
dest="${PGT2M_CACHE:-$HOME/.cache/pgt2m}/testdata"
want=1d9ee909452ee62784306545cf1fcd634243db1173e0c90cecbed793e50361a8
mkdir -p "$dest"
if [ -f "$dest/cmu-01_01.bvh" ] && echo "$want  $dest/cmu-01_01.bvh" | sha256sum -c --status; then exit 0; fi
command -v apt-get >/dev/null 2>&1 || { echo "fetch-test-data: no apt-get; CMU-naming BVH test will skip"; exit 0; }
work=$(mktemp -d); chmod 777 "$work"
(
  cd "$work" || exit 1
  apt-get download assimp-testmodels >/dev/null 2>&1 || { [ "$(id -u)" = 0 ] && apt-get update -qq >/dev/null 2>&1 && apt-get download assimp-testmodels >/dev/null 2>&1; } || exit 1
  dpkg-deb --fsys-tarfile assimp-testmodels_*.deb | tar -xO ./usr/share/assimp/models/BVH/01_01.bvh > 01_01.bvh || exit 1
  echo "$want  01_01.bvh" | sha256sum -c --status || { echo "fetch-test-data: checksum mismatch for 01_01.bvh"; exit 1; }
  mv 01_01.bvh "$dest/cmu-01_01.bvh"
) || echo "fetch-test-data: could not get assimp-testmodels; CMU-naming BVH test will skip"
rm -rf "$work"
exit 0
