"""Generate a fixed set of clips and compare them with a recorded run: proof that a refactor
changes no motion.

    python scripts/check_same_clips.py record OUT.npz     # write every clip's arrays
    python scripts/check_same_clips.py compare OLD.npz    # max |difference| per clip; exit 1 if any > 1e-6

The set covers a plain prompt, a picked pose, a start pose continued from a clip, keyed poses, a
ground path, a loop, a resampled in-place clip, a regenerated sub-action and the 40 s timeline of
docs/examples/timeline-40s.json, each with a fixed seed.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from pgt2m_engine.control.trajectory import GroundPath
from pgt2m_engine.control.constraints import Constraints
from pgt2m_engine.generate import Generator, Result, Settings
from pgt2m_engine.control.keys import Key, key_from_clip, start_from
from pgt2m_engine.control.timeline import load_timeline

TOLERANCE = 1e-6
TIMELINE = Path(__file__).resolve().parent.parent / "docs" / "examples" / "timeline-40s.json"


def _cases(gen: Generator) -> dict[str, Callable[[], Result]]:
    """Each clip's name and how it is made; later cases reuse the first clip as a source."""
    base = gen.generate("a person walks forward, then waves with the right hand", Settings(seconds=6, seed=0))
    pose = gen.candidates("a person kicks with the left leg", np.random.default_rng(3), 1, 1)[0][0].pose_id
    start, before = start_from(base.clip, 80)
    keys = [Key(40, base.clip.rotations[60].astype(np.float64), np.array([1.0, 0.5, 0.9])), key_from_clip(base.clip, 100, 90)]
    path = GroundPath(np.array([[0.0, 0.0], [1.5, 1.0], [3.0, 0.0], [4.5, -1.0]]))
    return {
        "plain": lambda: base,
        "pick": lambda: gen.generate("a person walks forward, then kicks", Settings(seconds=5, seed=7, picks={1: pose})),
        "start_pose": lambda: gen.generate("a person jumps", Settings(seconds=4, seed=11),
                                           Constraints([start], None, before)),
        "keys": lambda: gen.generate("a person walks in a circle", Settings(seconds=6, seed=5), Constraints(keys)),
        "path": lambda: gen.generate("a person jogs", Settings(seconds=6, seed=2), Constraints([], path)),
        "loop": lambda: gen.generate("a person walks forward", Settings(seconds=3, seed=4, loop=True, fps=30)),
        "in_place_24fps": lambda: gen.generate("a person turns around, then sits down",
                                               Settings(seconds=5, seed=9, in_place=True, fps=24, steps=12, guidance=2.0)),
        "regenerate": lambda: gen.regenerate(base, 1, replace(Settings(seconds=6), seed=21)),
        "timeline_40s": lambda: gen.generate_timeline(load_timeline(TIMELINE), Settings(seed=3)),
    }


def _arrays(result: Result) -> dict[str, np.ndarray]:
    clip = result.clip
    out = {"rotations": clip.rotations, "root_translation": clip.root_translation,
           "spans": np.array(result.spans), "guide_frames": np.array([-1 if f is None else f for f in result.guide_frames])}
    if clip.root_motion is not None:
        out["root_motion"] = clip.root_motion
    return out


def record(out: Path) -> None:
    gen = Generator()
    arrays = {}
    for name, make in _cases(gen).items():
        for key, value in _arrays(make()).items():
            arrays[f"{name}/{key}"] = np.asarray(value, np.float64)
        print(f"recorded {name}")
    np.savez_compressed(out, **arrays)
    print(f"{out}: {len(arrays)} arrays")


def compare(old_path: Path) -> int:
    old = dict(np.load(old_path))
    gen = Generator()
    worst_all = 0.0
    for name, make in _cases(gen).items():
        new = {f"{name}/{k}": np.asarray(v, np.float64) for k, v in _arrays(make()).items()}
        mine = {k for k in old if k.startswith(name + "/")}
        if mine != set(new):
            print(f"{name}: arrays differ: recorded {sorted(mine)}, now {sorted(new)}")
            worst_all = np.inf
            continue
        worst = 0.0
        for key, value in new.items():
            worst = np.inf if value.shape != old[key].shape else max(worst, float(np.abs(value - old[key]).max(initial=0.0)))
        worst_all = max(worst_all, worst)
        print(f"{name:16s} max |diff| {worst:.3g}")
    same = worst_all <= TOLERANCE
    print("same clips" if same else f"DIFFERENT: max |diff| {worst_all:.3g} > {TOLERANCE:g}")
    return 0 if same else 1


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("record", "compare"):
        print("usage: check_same_clips.py record OUT.npz | compare OLD.npz", file=sys.stderr)
        return 2
    if argv[0] == "record":
        record(Path(argv[1]))
        return 0
    return compare(Path(argv[1]))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
