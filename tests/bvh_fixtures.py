"""Small BVH files written by the tests: the shapes real-world files come in."""

from __future__ import annotations

from pathlib import Path

import numpy as np

# A 3-joint chain with End Site: ROOT hips -> spine -> head.
HIERARCHY = """HIERARCHY
ROOT Hips
{{
  OFFSET 0 0 0
  CHANNELS {root_channels}
  JOINT Spine
  {{
    OFFSET 0 {spine} 0
    CHANNELS {channels}
    JOINT Head
    {{
      OFFSET 0 {head} 0
      CHANNELS {channels}
      End Site
      {{
        OFFSET 0 0 0
      }}
    }}
  }}
}}
MOTION
Frames:{sep}{frames}
Frame Time:{sep}{frame_time}
"""


def write_chain_bvh(path: Path, *, order: str = "ZXY", root_pos: bool = True, sep: str = " ", unit: float = 1.0,
                    frames: np.ndarray | None = None, frame_time: float = 1 / 30, truncate: int = 0) -> Path:
    """A chain BVH; ``frames`` rows hold [root pos (if any), then 3 angles per joint in ``order``]."""
    rot = " ".join(f"{a}rotation" for a in order)
    root_channels = f"6 Xposition Yposition Zposition {rot}" if root_pos else f"3 {rot}"
    if frames is None:
        n = 4
        frames = np.zeros((n, (3 if root_pos else 0) + 9))
        if root_pos:
            frames[:, 1] = 90 * unit
    text = HIERARCHY.format(root_channels=root_channels, channels=f"3 {rot}", spine=30 * unit, head=20 * unit,
                            sep=sep, frames=len(frames), frame_time=frame_time)
    body = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in frames)
    if truncate:
        body = body[: len(body) - truncate]
    path.write_text(text + body + "\n")
    return path
