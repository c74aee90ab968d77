"""A clip as FBX or glTF binary, through Blender's own exporters (what ``pgt2m export --fbx/--glb``
runs in a Python with bpy).

The clip is baked onto a fresh SMPL-22 armature with its mannequin body in an empty scene, the
bones are renamed to the chosen rig's names (``pgt2m_engine.rig.export_names``), and the scene is
exported. For Unreal's naming the pelvis hangs from a ``root`` bone on the ground, which carries
the clip's root motion when the clip was made in place.

    python -m pgt2m_blender.export_file CLIP.npz OUT.fbx|OUT.glb [--rig smpl|mixamo|unreal]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import bpy

from pgt2m_engine.atomic import atomic_path
from pgt2m_engine.motion.clip import MotionClip, load_clip
from pgt2m_engine.errors import Pgt2mError
from pgt2m_engine.rig.export_names import NAMINGS, ROOT_BONE

from . import armature, bake

FORMATS = {".fbx": "FBX", ".glb": "GLB"}


def _scene_at(fps: float) -> bpy.types.Scene:
    """An empty scene running at ``fps`` (Blender keeps an integer rate and a divisor)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = max(1, round(fps))
    scene.render.fps_base = scene.render.fps / fps
    scene.frame_start = 0
    return scene


def _add_root_bone(obj: bpy.types.Object, name: str, clip: MotionClip, scene: bpy.types.Scene) -> None:
    """A bone at the origin that the pelvis hangs from, keyed with the clip's root motion (an
    in-place clip's; else it stays put). Its rest frame is the armature's, so its location is
    the ground motion itself; unposed, it leaves the pelvis where the bake put it."""
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        bones = obj.data.edit_bones
        pelvis = next(b for b in bones if b.parent is None)
        root = bones.new(name)
        root.head, root.tail, root.roll = (0.0, 0.0, 0.0), (0.0, 0.2, 0.0), 0.0
        pelvis.parent = root
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    if clip.root_motion is None:
        return
    pb = obj.pose.bones[name]
    for k, (x, y) in enumerate(clip.root_motion):  # the scene runs at the clip's rate: one key per frame
        pb.location = (float(x), float(y), 0.0)
        pb.keyframe_insert("location", frame=scene.frame_start + k, group=name)


def export_clip(clip: MotionClip, out: Path, rig: str = "smpl") -> dict:
    """Write ``clip`` to ``out`` (.fbx or .glb) with ``rig``'s bone names; returns what was written."""
    fmt = FORMATS.get(out.suffix.lower())
    if fmt is None:
        raise Pgt2mError(f"{out}: must end in .fbx or .glb")
    if rig not in NAMINGS:
        raise Pgt2mError(f"--rig {rig!r}: use one of {', '.join(NAMINGS)}")
    scene = _scene_at(clip.fps)
    obj = armature.create_smpl_armature(bpy.context, clip.rest_offsets, name=f"PG-T2M {rig}")
    result = bake.bake_clip(obj, clip, scene, name=clip.text[:60] or "pgt2m")
    for joint, name in NAMINGS[rig].items():
        obj.pose.bones[joint].name = name  # renames the bone and the action's F-curves with it
    if rig in ROOT_BONE:
        _add_root_bone(obj, ROOT_BONE[rig], clip, scene)
    for other in bpy.context.view_layer.objects:
        other.select_set(True)
    with atomic_path(out, suffix=out.suffix) as tmp:
        if fmt == "FBX":
            bpy.ops.export_scene.fbx(filepath=str(tmp), use_selection=True, object_types={"ARMATURE", "MESH"},
                                     add_leaf_bones=False, bake_anim=True, bake_anim_use_nla_strips=False,
                                     bake_anim_use_all_actions=False, bake_anim_force_startend_keying=True)
        else:
            bpy.ops.export_scene.gltf(filepath=str(tmp), export_format="GLB", use_selection=True, export_animations=True)
    return {"written": str(out), "format": fmt.lower(), "rig": rig, "frames": result.frame_end - result.frame_start + 1, "fps": clip.fps,
            "bones": [b.name for b in obj.data.bones], "blender": bpy.app.version_string}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pgt2m_blender.export_file", description=__doc__.splitlines()[0])
    p.add_argument("clip", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--rig", default="smpl", help=f"bone names: {', '.join(NAMINGS)} (default smpl)")
    args = p.parse_args(argv)
    try:
        info = export_clip(load_clip(args.clip), args.out, args.rig)
    except Pgt2mError as exc:
        print(f"export: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(info))
    return 0


if __name__ == "__main__":
    sys.exit(main())
