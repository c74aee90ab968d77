"""``pgt2m preview``: a clip as a contact sheet (.png) or a looping animation (.gif)."""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from ..motion.clip import load_clip
from ..errors import Pgt2mError
from ..limits import MAX_PREVIEW_FRAMES, MAX_PREVIEW_PIXELS
from ..render.preview import PREVIEW_SUFFIXES, SHEET_FRAMES, write_preview
from ..render.raster import BACKGROUND, DEFAULT_VIEW, VIEWS

MAX_SIDE = 4096


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "preview",
        help="draw a clip as a contact sheet (.png) or an animated GIF (.gif)",
        description="Draw a clip with one fixed camera: evenly spaced frames in a grid (.png) or the "
        "whole motion as a looping animation (.gif). The body's left side is blue, its right side orange.",
    )
    p.add_argument("clip", metavar="CLIP.npz", help="motion clip (pgt2m-motion/1)")
    p.add_argument("--out", required=True, metavar="FILE", help="output: FILE.png (contact sheet) or FILE.gif")
    p.add_argument("--view", default=DEFAULT_VIEW, help=f"camera: {', '.join(VIEWS)} (default {DEFAULT_VIEW})")
    p.add_argument("--size", default="240x240", metavar="WxH", help="pixels of one frame (default 240x240)")
    p.add_argument("--frames", metavar="N", help=f"frames in the sheet (default {SHEET_FRAMES}) or the GIF "
                   "(default all, at most 25 per second of motion)")
    p.add_argument("--transparent", action="store_true", help="transparent background")
    p.add_argument("--json", action="store_true", help="print one JSON object (path written, frames drawn, seconds)")
    p.set_defaults(func=run)


def _size(text: str) -> tuple[int, int]:
    """``"WxH"`` -> ``(h, w)``."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m or not all(8 <= int(v) <= MAX_SIDE for v in m.groups()):
        raise Pgt2mError(f"--size {text!r}: expected WxH with each side 8..{MAX_SIDE}, e.g. 160x160")
    return int(m.group(2)), int(m.group(1))


def _count(text: str | None) -> int | None:
    if text is None:
        return None
    if not text.strip().isdigit() or int(text) < 1:
        raise Pgt2mError(f"--frames {text!r}: expected a positive whole number")
    return int(text)


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    kind = out.suffix.lower()
    if kind not in PREVIEW_SUFFIXES:
        raise Pgt2mError(f"--out {args.out}: unknown extension {out.suffix!r}; use .png (contact sheet) or .gif (animation)")
    if args.view not in VIEWS:
        raise Pgt2mError(f"--view {args.view!r}: expected one of {', '.join(VIEWS)}")
    size, count = _size(args.size), _count(args.frames)
    clip = load_clip(args.clip)
    # what will be drawn, checked before drawing: a long clip's GIF is thinned to MAX_PREVIEW_FRAMES
    drawn = min(count or (SHEET_FRAMES if kind == ".png" else MAX_PREVIEW_FRAMES), clip.num_frames, MAX_PREVIEW_FRAMES)
    if count is not None and count > MAX_PREVIEW_FRAMES:
        raise Pgt2mError(f"--frames {count}: the limit is {MAX_PREVIEW_FRAMES} frames a preview")
    if drawn * size[0] * size[1] > MAX_PREVIEW_PIXELS:
        raise Pgt2mError(f"{drawn} frames of {size[1]}x{size[0]} are {drawn * size[0] * size[1] / 1e6:.0f} Mpx; the limit is "
                         f"{MAX_PREVIEW_PIXELS / 1e6:.0f} Mpx a preview (pass fewer --frames or a smaller --size)")
    background = None if args.transparent else BACKGROUND
    drawn = write_preview(clip, out, drawn, size, args.view, background)
    if args.json:
        print(json.dumps({"written": {kind[1:]: str(out)}, "frames": drawn, "seconds": clip.seconds, "warnings": []}))
        return 0
    print(f"wrote {out}")
    return 0
