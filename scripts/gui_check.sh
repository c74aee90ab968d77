#!/usr/bin/env bash
# The add-on in a real Blender window, as a user meets it: Debian trixie's Blender 4.3.2 in a
# chroot, under Xvfb, driven with real clicks and typing. Not part of `make test`: needs root
# and the Debian archive (for the chroot, built once by scripts/gui_chroot.sh).
#
#   scripts/gui_check.sh [OUT]     (default docs/gui: the screenshots the docs show)
#
# Builds the extension zip, installs it into a fresh Blender user folder, then:
#   1. without python3-numpy: the add-on's message (sidebar and preferences);
#   2. with numpy and python3-requests: tab, Split (load bar), Pick, Generate, Bake, the rig at
#      three frames and an undo, each a screenshot (scripts/gui_check_drive.py);
#   3. `pgt2m demo`'s BVH imported with Blender's own importer into a 24 fps scene: length, height.
set -euo pipefail
REPO="$(cd "$(dirname "$0")/.." && pwd)"
OUT="$(realpath -m "${1:-$REPO/docs/gui}")"
ROOT="${GUI_CHROOT:-$HOME/.cache/pgt2m/gui-chroot}"
ZIP_PY="$REPO/.venv-bpy/bin/python"

"$REPO/scripts/gui_chroot.sh" "$ROOT" | tail -1
[ -x "$ZIP_PY" ] || make -C "$REPO" .venv-bpy/.installed >/dev/null
"$ZIP_PY" "$REPO/scripts/build_extension.py" --platform linux-x64 | tail -1
ZIP="$(ls "$REPO"/dist/pgt2m-*-linux_x64.zip)"

for m in proc sys dev dev/pts; do mountpoint -q "$ROOT/$m" || mount --bind "/$m" "$ROOT/$m"; done
kill_in_root() {  # by process name (comm): a command line would match this very shell
    for p in /proc/[0-9]*; do
        for name in "$@"; do [ "$(cat "$p/comm" 2>/dev/null)" = "$name" ] && kill "${p#/proc/}" 2>/dev/null; done
    done
    return 0
}
cleanup() {
    kill_in_root blender Xvfb
    for m in dev/pts dev sys proc; do umount "$ROOT/$m" 2>/dev/null || true; done
}
trap cleanup EXIT
W=/tmp/gui_check
rm -rf "$ROOT$W"; mkdir -p "$ROOT$W/out"
cp "$ZIP" "$ROOT$W/pgt2m.zip"
cp "$REPO/scripts/gui_check_setup.py" "$REPO/scripts/gui_check_drive.py" "$ROOT$W/"
"$REPO/.venv/bin/pgt2m" demo --out "$ROOT$W/demo" | tail -1

in_root() { chroot "$ROOT" env HOME=$W/home DISPLAY=:99 GUI_GEOMETRY=$W/geom.json GUI_STATE=$W/state.json "$@"; }
apt_in_root() { DEBIAN_FRONTEND=noninteractive chroot "$ROOT" apt-get "$@" >/dev/null; }
start_blender() {
    rm -f "$ROOT$W/state.json" "$ROOT$W/geom.json"
    in_root sh -c "blender -p 0 0 1600 1000 --python $W/gui_check_setup.py >$W/blender-$1.log 2>&1 &"
}
stop_blender() {
    kill_in_root blender
    sleep 2
}
in_root sh -c "Xvfb :99 -screen 0 1600x1000x24 >$W/xvfb.log 2>&1 &"
sleep 2

echo "== 1. Blender without numpy"
apt_in_root remove -y python3-numpy
in_root blender --command extension install-file -r user_default --enable $W/pgt2m.zip | tail -1
start_blender nonumpy
in_root python3 $W/gui_check_drive.py $W/out missing
stop_blender
grep -m1 "PG-T2M needs" "$ROOT$W/blender-nonumpy.log" || { echo "gui_check: no message without numpy"; exit 1; }

echo "== 2. Blender with numpy and python3-requests"
apt_in_root install -y --no-install-recommends python3-numpy python3-requests
rm -rf "$ROOT$W/home"
in_root blender --command extension install-file -r user_default --enable $W/pgt2m.zip | tail -1
start_blender main
in_root python3 $W/gui_check_drive.py $W/out main
stop_blender
if grep -n "Traceback\|Segmentation\|Fatal" "$ROOT$W/blender-main.log"; then echo "gui_check: Blender printed the above"; exit 1; fi

echo "== 3. demo.bvh in Blender's own BVH importer, 24 fps scene"
in_root blender -b --factory-startup --python-expr "
import bpy
bpy.context.scene.render.fps = 24
bpy.ops.import_anim.bvh(filepath='$W/demo/demo.bvh', update_scene_fps=False, update_scene_duration=True)
obj = bpy.context.active_object
sc = bpy.context.scene
first, last = (round(v) for v in obj.animation_data.action.frame_range)
sc.frame_start, sc.frame_end = first, last
zs = []
for f in range(sc.frame_start, sc.frame_end + 1):
    sc.frame_set(f)
    zs += [(obj.matrix_world @ b.head).z for b in obj.pose.bones]
sc.frame_set(sc.frame_start)
heads = [(obj.matrix_world @ b.head).z for b in obj.pose.bones]
print(f'demo.bvh at 24 fps: {(sc.frame_end - sc.frame_start + 1) / 24:.2f} s, frames {sc.frame_start}-{sc.frame_end}; '
      f'height at frame 1 {max(heads) - min(heads):.2f} m, lowest joint over the clip {min(zs):.3f} m')
" 2>&1 | grep "demo.bvh at"

mkdir -p "$OUT"
cp "$ROOT$W"/out/*.png "$OUT/"
echo "gui_check: screenshots in $OUT: $(cd "$OUT" && ls *.png | tr '\n' ' ')"
