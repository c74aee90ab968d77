#!/usr/bin/env bash
# Builds (once) a Debian trixie chroot holding the distribution's Blender and the tools that
# drive a real window: Xvfb, xdotool, ImageMagick. Needs root and the Debian archive.
# Usage: scripts/gui_chroot.sh [DIR]   (default ~/.cache/pgt2m/gui-chroot)
set -euo pipefail
ROOT="${1:-${GUI_CHROOT:-$HOME/.cache/pgt2m/gui-chroot}}"
MIRROR="${DEBIAN_MIRROR:-http://deb.debian.org/debian}"
PACKAGES="blender xvfb xdotool imagemagick python3-numpy x11-utils"

if [ "$(id -u)" != 0 ]; then echo "gui_chroot: needs root (debootstrap, chroot)"; exit 2; fi
if ! command -v debootstrap >/dev/null; then
    apt-get install -y debootstrap >/dev/null || { apt-get update >/dev/null && apt-get install -y debootstrap >/dev/null; }
fi
if [ ! -x "$ROOT/usr/bin/apt-get" ]; then
    mkdir -p "$ROOT"
    debootstrap --variant=minbase trixie "$ROOT" "$MIRROR"
fi
if ! chroot "$ROOT" sh -c "command -v blender && command -v Xvfb && command -v xdotool && command -v import" >/dev/null; then
    chroot "$ROOT" apt-get update
    DEBIAN_FRONTEND=noninteractive chroot "$ROOT" apt-get install -y --no-install-recommends $PACKAGES
fi
chroot "$ROOT" blender --version | head -1
echo "gui_chroot: ready at $ROOT"
