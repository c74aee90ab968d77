"""``pgt2m demo``: the main job on the shipped defaults — a prompt to a clip, a BVH and previews."""

from __future__ import annotations

import argparse
from pathlib import Path

DEMO_PROMPT = "a person walks forward, then waves with the right hand"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the main job on the shipped defaults",
                       description=f"Generate {DEMO_PROMPT!r} (6 s, seed 0) with the shipped model and write "
                       "demo.npz, demo.bvh, demo.png (contact sheet) and demo.gif.")
    p.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out/)")
    p.add_argument("--prompt", default=DEMO_PROMPT, help=f"what to generate (default {DEMO_PROMPT!r})")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..bvh.writer import write_bvh
    from ..clip import save_clip
    from ..generate import Generator, Settings
    from ..render.png import write_gif, write_png
    from ..render.preview import make_animation, make_contact_sheet

    result = Generator().generate(args.prompt, Settings(seed=0))
    clip, out = result.clip, args.out
    save_clip(clip, out / "demo.npz")
    write_bvh(clip, out / "demo.bvh")
    write_png(out / "demo.png", make_contact_sheet(clip, frames=12))
    frames = make_animation(clip)
    write_gif(out / "demo.gif", frames, fps=len(frames) / clip.seconds)
    took = sum(result.timings.values())
    print(f"generated {args.prompt!r}: {clip.seconds:.1f} s of motion in {took:.2f} s "
          f"(sub-actions: {'; '.join(clip.sub_actions)}) with {clip.model}")
    print(f"wrote {out / 'demo.npz'}, {out / 'demo.bvh'}, {out / 'demo.png'}, {out / 'demo.gif'}")
    return 0
