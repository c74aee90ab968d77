#!/usr/bin/env bash
# Shared libraries Blender's bpy module needs on Debian (docs/blender.md). Installs only what
# is missing, only as root with apt-get; otherwise says what to install and carries on.
set -eu
pkgs="libgl1 libegl1 libxi6 libxkbcommon0 libsm6 libxrender1 libxfixes3 libxext6 libx11-6 libegl-mesa0 libgl1-mesa-dri"
command -v dpkg-query >/dev/null 2>&1 || { echo "install-system-deps: not Debian; make sure these are present: $pkgs"; exit 0; }
missing=""
for p in $pkgs; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "install-system-deps: installing$missing"
  DEBIAN_FRONTEND=noninteractive apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing
else
  echo "install-system-deps: missing$missing (run as root: apt-get install$missing)"
fi
