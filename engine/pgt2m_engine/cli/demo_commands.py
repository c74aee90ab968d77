"""``pgt2m demo``: the main job on the shipped defaults — a prompt to a clip, a BVH and previews."""

from __future__ import annotations

import argparse
from pathlib import Path

DEMO_PROMPT = "a person walks forward, then waves with the right hand"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the main job on the shipped defaults",
                       description=f"Generate {DEMO_PROMPT!r} (6 s, seed 0) with the shipped model and write "
                       "demo.npz, demo.bvh (24 fps, Blender's default scene rate), demo.png (contact sheet) and demo.gif.")
    p.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out/)")
    p.add_argument("--prompt", default=DEMO_PROMPT, help=f"what to generate (default {DEMO_PROMPT!r})")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..rig.bvh.writer import write_bvh
    from ..motion.clip import save_clip
    from ..motion.clip_ops import at_fps
    from ..defaults import DEMO_BVH_FPS
    from ..generate import Generator, Settings
    from ..render.preview import write_preview

    result = Generator().generate(args.prompt, Settings(seed=0))
    clip, out = result.clip, args.out
    written = [out / name for name in ("demo.npz", "demo.bvh", "demo.png", "demo.gif")]
    save_clip(clip, written[0])
    write_bvh(at_fps(clip, DEMO_BVH_FPS), written[1])
    for preview in written[2:]:
        write_preview(clip, preview)
    took = sum(result.timings.values())
    print(f"generated {args.prompt!r}: {clip.seconds:.1f} s of motion in {took:.2f} s "
          f"(sub-actions: {'; '.join(clip.sub_actions)}) with {clip.model}")
    print(f"wrote {', '.join(map(str, written))} (the BVH at {DEMO_BVH_FPS} fps, Blender's default scene rate)")
    return 0
