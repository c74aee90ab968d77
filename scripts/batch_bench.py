"""The batch-generation measurement of docs/training.md: a JSONL prompts file of many lines, and a
check that no two clips of different seeds are the same motion.

    python scripts/batch_bench.py prompts OUT.jsonl [--lines 1000] [--distinct 250] [--variations 4]
    time pgt2m generate --prompts OUT.jsonl --out-dir DIR --shard 0/4
    python scripts/batch_bench.py check DIR
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import json
import random
from pathlib import Path

import numpy as np

ACTIONS = ["walks forward", "runs forward", "waves with the right hand", "waves with the left hand", "kicks with the right leg",
           "punches with the left hand", "bows", "jumps in place", "turns around", "walks backward", "raises both hands",
           "sits down", "dances", "walks to the left", "jogs forward", "stands still"]


def write_prompts(out: Path, lines: int, distinct: int, variations: int) -> None:
    """``lines`` lines cycling through ``distinct`` prompts of one to three sub-actions, 3-6 s each."""
    rng = random.Random(0)
    prompts: set[str] = set()
    while len(prompts) < distinct:
        prompts.add("a person " + ", then ".join(rng.sample(ACTIONS, rng.choice([1, 2, 2, 3]))))
    ordered = sorted(prompts)
    out.write_text("".join(json.dumps({"prompt": ordered[i % distinct], "seconds": rng.choice([3, 4, 5, 6]),
                                       "variations": variations}) + "\n" for i in range(lines)))
    print(f"wrote {out}: {lines} lines, {distinct} distinct prompts, {variations} variations each")


def check(folder: Path) -> None:
    """Seeds and motions of every clip in ``folder``, and the closest two clips of one prompt."""
    from pgt2m_engine.motion.clip import load_clip

    clips = {p.stem: load_clip(p) for p in sorted(folder.glob("*.npz"))}
    motions = {hashlib.sha256(c.rotations.tobytes() + c.root_translation.tobytes()).hexdigest() for c in clips.values()}
    by_prompt = collections.defaultdict(list)
    for name, c in clips.items():
        by_prompt[c.text].append(name)
    closest = min((float(np.abs(clips[a].positions() - clips[b].positions()).max()), a, b)
                  for names in by_prompt.values() for i, a in enumerate(names) for b in names[i + 1:]
                  if clips[a].num_frames == clips[b].num_frames)
    print(f"{len(clips)} clips, {len({c.seed for c in clips.values()})} distinct seeds, {len(motions)} distinct motions; "
          f"{len(by_prompt)} prompts; the closest two clips of one prompt and length differ by {closest[0]:.3f} m "
          f"at their worst joint ({closest[1]}, {closest[2]})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("prompts")
    p.add_argument("out", type=Path)
    p.add_argument("--lines", type=int, default=1000)
    p.add_argument("--distinct", type=int, default=250)
    p.add_argument("--variations", type=int, default=4)
    c = sub.add_parser("check")
    c.add_argument("folder", type=Path)
    args = ap.parse_args()
    if args.command == "prompts":
        write_prompts(args.out, args.lines, args.distinct, args.variations)
    else:
        check(args.folder)


if __name__ == "__main__":
    main()
