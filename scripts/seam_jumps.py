"""Velocity jumps of the 40 s timeline of `pgt2m eval control` inside its jog (16-26 s): at the
window seams that fall in it against the jog's other frames (docs/timeline.md, "Measured").

Usage: .venv/bin/python scripts/seam_jumps.py [SEEDS]   (default 3)"""
import sys

import numpy as np

from pgt2m_engine.evaluation.control import TIMELINE_40S, near_seams, velocity_jumps, window_seams
from pgt2m_engine.generate import Generator, Settings
from pgt2m_engine.timeline import Timeline, TimelineEntry

gen = Generator()
timeline = Timeline(tuple(TimelineEntry(t, a, b) for t, a, b in TIMELINE_40S), 40.0)
_, jog_start, jog_end = next(e for e in TIMELINE_40S if "jogs" in e[0])
print("| seed | jog, at seams | jog, elsewhere: max | jog, elsewhere: 95th percentile |\n|---|---|---|---|")
for seed in range(int(sys.argv[1]) if len(sys.argv) > 1 else 3):
    clip = gen.generate_timeline(timeline, Settings(seed=seed)).clip
    jumps = velocity_jumps(clip.positions(), clip.fps)
    near = near_seams(clip.num_frames, window_seams(clip.num_frames, gen.model.max_frames))
    frame = np.arange(1, clip.num_frames - 1)  # the frame each jump is at
    jog = (frame >= jog_start * clip.fps) & (frame < jog_end * clip.fps)
    print(f"| {seed} | {jumps[jog & near].max():.2f} m/s | {jumps[jog & ~near].max():.2f} m/s | "
          f"{np.percentile(jumps[jog & ~near], 95):.2f} m/s |")
