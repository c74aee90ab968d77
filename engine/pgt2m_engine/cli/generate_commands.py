"""``pgt2m generate``: text to motion, one prompt or a file of prompts (conventions.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import Pgt2mError
from ..generate import DEFAULT_GUIDANCE, DEFAULT_STEPS, MAX_SECONDS, MIN_SECONDS, Settings


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("generate", help="generate motion from a text prompt",
                       description="Generate a motion clip from a prompt with the shipped model. Single form: "
                       "PROMPT --out FILE.npz; batch form: --prompts FILE.txt --out-dir DIR (DIR/0000.npz, ... for the file's "
                       "non-empty lines, in order).")
    p.add_argument("prompt", nargs="?", help="what the character does, e.g. 'a person walks forward, then waves'")
    p.add_argument("--prompts", type=Path, help="text file, one prompt per line (batch form)")
    p.add_argument("--out", type=Path, help="output clip .npz (single form)")
    p.add_argument("--out-dir", type=Path, help="output folder (batch form)")
    p.add_argument("--bvh", type=Path, help="also write this BVH (single form)")
    p.add_argument("--preview", type=Path, help="also write a contact sheet .png (single form)")
    p.add_argument("--seconds", type=float, default=6.0, help=f"length, {MIN_SECONDS:g}..{MAX_SECONDS:g} s (default 6)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=DEFAULT_STEPS, help=f"sampling steps (default {DEFAULT_STEPS})")
    p.add_argument("--guidance", type=float, default=DEFAULT_GUIDANCE, help=f"classifier-free guidance scale (default {DEFAULT_GUIDANCE})")
    p.add_argument("--sampler", default="ddim", help="ddim (default) or ddpm")
    p.add_argument("--pick", action="append", default=[], metavar="I:POSE",
                   help="use memory pose POSE as the guide of sub-action I (1-based); repeatable")
    p.add_argument("--no-cleanup", action="store_true", help="skip foot contact cleanup")
    p.set_defaults(func=run)


def _picks(items: list[str]) -> dict[int, int]:
    out = {}
    for item in items:
        try:
            i, pose = (int(x) for x in item.split(":"))
        except ValueError:
            raise Pgt2mError(f"--pick {item!r}: expected I:POSE, e.g. 2:1534") from None
        if i < 1:
            raise Pgt2mError(f"--pick {item!r}: sub-actions are numbered from 1")
        out[i - 1] = pose
    return out


def _folder_exists(path: Path, what: str) -> None:
    if not path.parent.resolve().is_dir():
        raise Pgt2mError(f"{what} {path}: folder {path.parent} does not exist")


def run(args: argparse.Namespace) -> int:
    from ..bvh.writer import write_bvh
    from ..clip import save_clip
    from ..generate import Generator
    from ..render.png import write_png
    from ..render.preview import make_contact_sheet
    from ..text.split import clean_prompt
    from .split_commands import read_prompt_file

    settings = Settings(seconds=args.seconds, seed=args.seed, steps=args.steps, guidance=args.guidance,
                        sampler=args.sampler, cleanup=not args.no_cleanup, picks=_picks(args.pick))
    settings.check()
    if args.prompts:
        if args.prompt or args.out or args.bvh or args.preview:
            raise Pgt2mError("batch form takes --prompts FILE --out-dir DIR only (no PROMPT, --out, --bvh, --preview)")
        if not args.out_dir:
            raise Pgt2mError("--prompts needs --out-dir DIR")
        prompts = read_prompt_file(str(args.prompts))  # every line checked before anything is written
        _folder_exists(args.out_dir, "--out-dir")
        args.out_dir.mkdir(exist_ok=True)
        gen = Generator()
        for n, p in enumerate(prompts):
            result = gen.generate(p, settings)
            save_clip(result.clip, args.out_dir / f"{n:04d}.npz")
            print(f"{args.out_dir / f'{n:04d}.npz'}: {p}")
        return 0
    if not args.prompt or not args.out:
        raise Pgt2mError("give PROMPT and --out FILE.npz (or --prompts FILE --out-dir DIR)")
    for path, what, suffix in ((args.out, "--out", ".npz"), (args.bvh, "--bvh", ".bvh"), (args.preview, "--preview", ".png")):
        if path is not None and path.suffix.lower() != suffix:
            raise Pgt2mError(f"{what} {path}: must end in {suffix}")
    for path, what in ((args.out, "--out"), (args.bvh, "--bvh"), (args.preview, "--preview")):
        if path is not None:
            _folder_exists(path, what)
    clean_prompt(args.prompt)  # a bad prompt is reported before the model loads
    result = Generator().generate(args.prompt, settings)
    save_clip(result.clip, args.out)
    if args.bvh:
        write_bvh(result.clip, args.bvh)
    if args.preview:
        write_png(args.preview, make_contact_sheet(result.clip, frames=12))
    subs = "; ".join(f"{s} [{g.text}]" for s, g in zip(result.clip.sub_actions, result.guides))
    print(f"wrote {args.out}: {result.clip.seconds:.1f} s, seed {settings.seed}, {settings.steps} steps; sub-actions: {subs}")
    return 0
