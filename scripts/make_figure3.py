"""docs/figure3-picked-poses.png: one prompt, two picked guide poses, two motions (paper Fig. 3).

    python scripts/make_figure3.py
"""

import numpy as np

from pgt2m_engine.generate import Generator, Settings
from pgt2m_engine.memory.pose import pose_positions
from pgt2m_engine.render.text import draw_text
from pgt2m_engine.render.png import write_png
from pgt2m_engine.render.preview import make_contact_sheet
from pgt2m_engine.render.raster import render_pose
from pgt2m_engine.motion.skeleton import JOINT_INDEX

PROMPT = "a person waves"
gen = Generator()
mem = gen.retriever.memory


def pick(side: str) -> int:
    """A memory pose filed under a 'waves ... <side> hand' text with that wrist clearly up."""
    for i in np.flatnonzero([("wave" in t and f"{side} hand" in t) for t in mem.key_text.astype(str)[mem.pose_key]]):
        p = pose_positions(mem.poses[i].astype(np.float32))
        other = "left" if side == "right" else "right"
        if p[JOINT_INDEX[f"{side}_wrist"], 2] > p[JOINT_INDEX["head"], 2] and p[JOINT_INDEX[f"{other}_wrist"], 2] < 1.1:
            return int(i)
    raise SystemExit(f"no clear {side}-hand wave pose in the memory")


rows = []
for side in ("right", "left"):
    pid = pick(side)
    clip = gen.generate(PROMPT, Settings(seconds=4.0, seed=0, picks={0: pid})).clip
    sheet = make_contact_sheet(clip, frames=8, cell=(150, 150))
    thumb = render_pose(pose_positions(mem.poses[pid].astype(np.float32)), size=(sheet.shape[0], 150), view="front")
    row = np.concatenate([thumb, np.full((sheet.shape[0], 6, 4), 255, np.uint8), sheet], axis=1)
    label = np.full((22, row.shape[1], 4), 255, np.uint8)
    draw_text(label, f'"{PROMPT}", seed 0, guide = memory pose {pid} ({mem.key_text[mem.pose_key[pid]]})', 4, 6)
    rows += [label, row]
write_png("docs/figure3-picked-poses.png", np.concatenate(rows, axis=0))
print("wrote docs/figure3-picked-poses.png")
