"""Guide-pose thumbnail pixels, drawn with the engine's numpy rasteriser (no bpy: worker threads
draw them, and the main thread only hands them to Blender's previews)."""

from __future__ import annotations

import numpy as np

from pgt2m_engine.memory.pose import pose_positions
from pgt2m_engine.render.raster import render_pose

THUMB_SIZE = 96  # pixels; the panel shows them scaled, and 96 keeps the arms readable


def thumbnail_pixels(pose: np.ndarray, size: int = THUMB_SIZE) -> np.ndarray:
    """A pose ``(132,)`` as the flat float RGBA a preview takes: rows bottom-first, 0..1."""
    rgba = render_pose(pose_positions(pose), size=(size, size))
    return (rgba[::-1].astype(np.float32) / 255.0).ravel()
