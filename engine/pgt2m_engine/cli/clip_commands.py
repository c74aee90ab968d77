"""``pgt2m import`` and ``pgt2m export``: motion files in and out of the clip format."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..atomic import atomic_outputs, write_text
from ..rig.bvh.writer import DEFAULT_UNIT, UNIT_SCALE, write_bvh
from ..motion.clip import load_clip, save_clip
from ..motion.clip_ops import at_fps
from ..errors import Pgt2mError
from ..rig.export_names import NAMINGS
from ..rig.importers import import_motion
from ..limits import MAX_FPS, MAX_SECONDS, MIN_FPS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import", help="import a BVH or HumanML3D new_joints file as a clip",
                       description="Retarget a BVH (any skeleton with a joint map) or a HumanML3D new_joints .npy "
                       "onto the canonical SMPL-22 skeleton at 20 fps and write a clip.")
    p.add_argument("file", help="input .bvh or .npy")
    p.add_argument("--out", required=True, help="output clip .npz")
    p.add_argument("--map", help="joint map JSON (default: a shipped map that fits, else one inferred from the skeleton)")
    p.add_argument("--write-map", metavar="MAP.json", help="also save the joint map used (inferred or shipped) for editing")
    p.add_argument("--text", default="", help="caption stored in the clip")
    p.add_argument("--max-seconds", type=float, metavar="S", help="import only the take's first S seconds (a take longer "
                   "than the limit in docs/limits.md, or a quick look at a long one)")
    p.add_argument("--json", action="store_true", help="print one JSON object (paths written, frames, seconds, map, errors)")
    p.set_defaults(func=_import)

    p = sub.add_parser("export", help="export a clip as BVH, FBX or glTF binary",
                       description="Write a clip as a BVH file (Y up), or as FBX / GLB through Blender's own exporters "
                       "(a Python with the bpy module: --python, default .venv-bpy in the checkout).")
    p.add_argument("clip", help="input clip .npz")
    out = p.add_mutually_exclusive_group(required=True)
    out.add_argument("--bvh", help="output .bvh")
    out.add_argument("--fbx", help="output .fbx (armature, mannequin mesh and the action)")
    out.add_argument("--glb", help="output .glb (glTF binary: armature, mannequin mesh and the animation)")
    p.add_argument("--unit", choices=sorted(UNIT_SCALE), default=DEFAULT_UNIT, help="length unit of the BVH (default "
                   f"{DEFAULT_UNIT}: Blender's BVH importer reads units as metres, so the body imports at its size; "
                   "cm for tools that expect centimetres)")
    p.add_argument("--fps", type=float, metavar="F", help="BVH frame rate, e.g. your scene's (default the clip's own): "
                   "Blender's importer places one BVH frame on each scene frame, so a clip at another rate plays too "
                   "fast or too slow there")
    p.add_argument("--rig", choices=sorted(NAMINGS), default="smpl", help="FBX/GLB bone names: smpl, mixamo "
                   "(mixamorig:Hips, ...) or unreal (pelvis, thigh_l, ..., under a root bone) (default smpl)")
    p.add_argument("--python", type=Path, help="FBX/GLB: a Python with the bpy module (default .venv-bpy/bin/python)")
    p.add_argument("--json", action="store_true", help="print one JSON object (path written, frames, seconds)")
    p.set_defaults(func=_export)


def _import(args: argparse.Namespace) -> int:
    if Path(args.out).suffix.lower() != ".npz":
        raise Pgt2mError(f"{args.out}: the output clip must end in .npz")
    if args.write_map and Path(args.write_map).suffix.lower() != ".json":
        raise Pgt2mError(f"{args.write_map}: --write-map must end in .json")
    if args.max_seconds is not None and not 0 < args.max_seconds <= MAX_SECONDS:
        raise Pgt2mError(f"--max-seconds {args.max_seconds:g}: give 0..{MAX_SECONDS:g} s")
    imported = import_motion(args.file, args.map, text=args.text, max_seconds=args.max_seconds)
    result = imported.retarget
    paths = {"clip": args.out, "map": args.write_map if imported.joint_map is not None else None}
    with atomic_outputs(paths, {"clip": ".npz"}) as tmp:  # both files or neither
        save_clip(result.clip, tmp["clip"])
        if "map" in tmp:
            note = "inferred by pgt2m import; edit and pass with --map" if imported.auto else ""
            write_text(tmp["map"], json.dumps(imported.joint_map.to_json(note), indent=2) + "\n")
    written = {k: str(v) for k, v in paths.items() if v is not None}
    auto = imported.auto
    c = result.clip
    if args.json:
        print(json.dumps({"written": written, "source": str(args.file), "frames": c.num_frames,
                          "seconds": c.seconds, "fps": c.fps, "map": result.map_name, "unit": result.unit,
                          "map_inferred": auto is not None, "map_confidence": auto.confidence if auto else None,
                          "map_guesses": auto.guesses if auto else [],
                          "error_mean_m": result.error_mean, "error_max_m": result.error_max,
                          "warnings": auto.warnings if auto else []}))
        return 0
    if auto is not None:
        print("\n".join(auto.lines()))
        if not args.write_map:
            print("  (save it for editing with --write-map MAP.json)")
    print(
        f"wrote {', '.join(written.values())}: {c.num_frames} frames ({c.seconds:.1f} s at {c.fps:g} fps) from {args.file} "
        f"[map {result.map_name}, unit ~{result.unit}]; retarget error mean {result.error_mean * 100:.1f} cm, "
        f"max {result.error_max * 100:.1f} cm"
    )
    return 0


def _export(args: argparse.Namespace) -> int:
    if args.bvh is None:
        return _export_blender(args)
    if Path(args.bvh).suffix.lower() != ".bvh":
        raise Pgt2mError(f"{args.bvh}: the output must end in .bvh")
    if args.fps is not None and not MIN_FPS <= args.fps <= MAX_FPS:
        raise Pgt2mError(f"--fps {args.fps:g}: give {MIN_FPS:g}..{MAX_FPS:g} frames per second")
    clip = load_clip(args.clip)
    if args.fps is not None and args.fps != clip.fps:
        clip = at_fps(clip, args.fps)
    write_bvh(clip, args.bvh, unit=args.unit)
    if args.json:
        print(json.dumps({"written": {"bvh": str(args.bvh)}, "frames": clip.num_frames, "seconds": clip.seconds,
                          "fps": clip.fps, "unit": args.unit, "warnings": []}))
        return 0
    print(f"wrote {args.bvh}: {clip.num_frames} frames at {clip.fps:g} fps ({clip.seconds:.2f} s), in {args.unit}")
    return 0


def _export_blender(args: argparse.Namespace) -> int:
    """FBX / GLB: the add-on's exporter in a Python with bpy (this engine never imports bpy)."""
    from .blender_runner import run_addon

    out, suffix = (args.fbx, ".fbx") if args.fbx else (args.glb, ".glb")
    if Path(out).suffix.lower() != suffix:
        raise Pgt2mError(f"{out}: the output must end in {suffix}")
    if not Path(out).resolve().parent.is_dir():
        raise Pgt2mError(f"{out}: folder {Path(out).parent} does not exist")
    clip = load_clip(args.clip)  # a bad clip is reported before Blender starts
    info = run_addon(args.python, "export_file", f"{suffix[1:].upper()} export",
                     str(Path(args.clip).resolve()), str(Path(out).resolve()), "--rig", args.rig)
    if args.json:
        print(json.dumps({"written": {suffix[1:]: str(out)}, "frames": clip.num_frames, "seconds": clip.seconds,
                          "fps": clip.fps, "rig": args.rig, "blender": info["blender"], "warnings": []}))
        return 0
    print(f"wrote {out}: {clip.num_frames} frames at {clip.fps:g} fps, {args.rig} bone names (Blender {info['blender']})")
    return 0
