"""The tail of frame-to-frame velocity jumps over generated test captions, against the same
test clips (docs/timeline.md, "Guide poses used to make pops of their own").

One motion per test caption (every ``len / N``-th unmirrored test sample longer than 3 s; the
sample's length up to 10 s; seed 0), then the 99.9th percentile of
``evaluation.control.velocity_jumps`` over all their frames and the count above 5 m/s.

Usage: .venv/bin/python scripts/jump_tail.py [N] [POSE_STRENGTH]   (default 80, the engine's)"""
import sys

import numpy as np

from pgt2m_engine import defaults
from pgt2m_engine.corpus.build import Corpus
from pgt2m_engine.evaluation.control import velocity_jumps
from pgt2m_engine.generate import Generator, Settings

count = int(sys.argv[1]) if len(sys.argv) > 1 else 80
strength = float(sys.argv[2]) if len(sys.argv) > 2 else defaults.POSE_STRENGTH
gen, corpus = Generator(), Corpus()
samples = [s for s in corpus.samples if s["split"] == "test" and not s["mirror"] and s["frames"] > 60]
generated, real = [], []
for sample in samples[:: max(1, len(samples) // count)]:
    clip = corpus.materialize(sample)
    seconds = min(clip.num_frames / clip.fps, 10.0)
    made = gen.generate(sample["captions"][0], Settings(seconds=seconds, seed=0, pose_strength=strength)).clip
    generated.append(velocity_jumps(made.positions(), made.fps))
    real.append(velocity_jumps(clip.positions(), clip.fps))
for name, jumps in (("generated", np.concatenate(generated)), ("real", np.concatenate(real))):
    print(f"{name}: {len(generated)} clips, 99.9th percentile {np.percentile(jumps, 99.9):.2f} m/s, "
          f"{(jumps > 5).sum()} of {len(jumps)} frames over 5 m/s")
