"""The pictures of docs/timeline.md, made with the shipped model:

- timeline-40s.png: a 40 s timeline of five sub-actions (pgt2m eval control's), a row each;
- inbetween.png: the motion between two keyed poses of a real test clip, keys marked;
- path-s.png: a walk along an S-shaped path (its pelvis trail on the ground);
- loop-x3.png: a 4 s walk loop played three times.

    .venv/bin/python scripts/make_control_docs.py [OUT_DIR]   (default docs/)
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from pgt2m_engine.motion.clip_ops import close_cycle
from pgt2m_engine.control.constraints import Constraints
from pgt2m_engine.corpus.build import Corpus
from pgt2m_engine.evaluation.control import S_PATH, TIMELINE_40S
from pgt2m_engine.generate import Generator, Settings
from pgt2m_engine.control.keys import key_from_clip
from pgt2m_engine.render.png import write_png
from pgt2m_engine.render.preview import make_contact_sheet
from pgt2m_engine.render.sheet import make_pose_sheet
from pgt2m_engine.control.timeline import Timeline, TimelineEntry


def main(out: Path) -> None:
    gen = Generator()
    timeline = Timeline(tuple(TimelineEntry(t, a, b) for t, a, b in TIMELINE_40S), 40.0)
    r = gen.generate_timeline(timeline, Settings(seed=0))
    pos = r.clip.positions()
    rows = []
    for entry, (a, b) in zip(timeline.entries, r.spans):
        frames = np.linspace(a, b - 1, 6).round().astype(int)
        rows.append((f"{entry.start:g}-{entry.end:g} s: {entry.text}", [(pos[f], f"{f / 20:.1f} s") for f in frames]))
    write_png(out / "timeline-40s.png", make_pose_sheet(rows, cell=(120, 120)))

    corpus = Corpus()
    real = next(corpus.materialize(s) for s in corpus.samples
                if s["split"] == "test" and s["kind"] == "single" and not s["mirror"] and s["frames"] > 80
                and "walk" in s["captions"][0])
    keys = [key_from_clip(real, 0, 0), key_from_clip(real, 80, 60)]  # 4 s of the real walk squeezed into 3
    clip = gen.generate(real.text, Settings(seconds=3.05, seed=0), Constraints(keys)).clip
    pos = clip.positions()
    cells = [(pos[f], f"{f / 20:.2f} s" + (" (key)" if f in (0, 60) else "")) for f in np.linspace(0, 59, 10).round().astype(int)]
    cells[-1] = (pos[60], "3.00 s (key)")
    write_png(out / "inbetween.png", make_pose_sheet([(f"between two keyed poses of a test clip: {real.text}", cells)],
                                                     cell=(120, 120), recentre=False))

    walk = gen.generate("a person walks forward", Settings(seconds=8.0, seed=0), Constraints(path=S_PATH)).clip
    write_png(out / "path-s.png", make_contact_sheet(walk, frames=8, cols=4, cell=(220, 220)))

    loop = gen.generate("a person walks forward", Settings(seconds=4.0, seed=0, loop=True)).clip
    body = loop.slice(0, loop.num_frames - 1)
    offset = loop.root_translation[-1] - loop.root_translation[0]
    three = body
    for k in (1, 2):
        shifted = replace(body, root_translation=body.root_translation + k * np.r_[offset[:2], 0.0])
        three = replace(three, rotations=np.concatenate([three.rotations, shifted.rotations]),
                        root_translation=np.concatenate([three.root_translation, shifted.root_translation]))
    three = close_cycle(three, 3 * offset)
    write_png(out / "loop-x3.png", make_contact_sheet(three, frames=12, cols=6, cell=(160, 160)))
    print(f"wrote {out}/timeline-40s.png, inbetween.png, path-s.png, loop-x3.png ({gen.model.id})")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs"))
