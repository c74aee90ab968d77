"""``pgt2m demo``: the main job on the shipped defaults.

Until the text-to-motion model ships, the main job is the data path it stands on: a real
Bandai-Namco walk imported from ../shared/data onto the canonical skeleton, written as a clip,
a BVH and previews.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..bvh.writer import write_bvh
from ..clip import save_clip
from ..corpus.paths import unpacked_raw
from ..importers import import_motion
from ..render.gif import write_gif
from ..render.png import write_png
from ..render.preview import make_animation, make_contact_sheet

DEMO_BVH = "dataset/Bandai-Namco-Research-Motiondataset-1/data/dataset-1_walk_normal_001.bvh"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the main job on the shipped defaults",
                       description="Import a real Bandai-Namco walk from ../shared/data and write a clip, a BVH "
                       "and previews (contact sheet .png, animation .gif).")
    p.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out/)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    src = unpacked_raw() / DEMO_BVH
    result = import_motion(src, text="a person walks forward")
    clip = result.clip
    out: Path = args.out
    save_clip(clip, out / "demo.npz")
    write_bvh(clip, out / "demo.bvh")
    write_png(out / "demo.png", make_contact_sheet(clip, frames=12, view="front"))
    frames = make_animation(clip)
    write_gif(out / "demo.gif", frames, fps=len(frames) / clip.seconds)
    print(f"imported {src.name}: {clip.num_frames} frames ({clip.seconds:.1f} s at 20 fps), retarget error "
          f"mean {result.error_mean * 100:.1f} cm, max {result.error_max * 100:.1f} cm")
    print(f"wrote {out / 'demo.npz'}, {out / 'demo.bvh'}, {out / 'demo.png'}, {out / 'demo.gif'}")
    return 0
