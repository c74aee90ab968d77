"""Guide-pose thumbnail pixels, drawn with the engine's numpy rasteriser (no bpy: worker threads
draw them, and the main thread only hands them to Blender's previews)."""

from __future__ import annotations

import numpy as np

from pgt2m_engine.memory.pose import pose_positions
from pgt2m_engine.render.raster import render_pose

THUMB_SIZE = 96  # pixels; the panel shows them scaled, and 96 keeps the arms readable
ICON_SIZE = 32  # the small icon a list row draws (Blender's icon size); a quarter of THUMB_SIZE


def thumbnail_pixels(pose: np.ndarray, size: int = THUMB_SIZE) -> np.ndarray:
    """A pose ``(132,)`` as the flat float RGBA a preview takes: rows bottom-first, 0..1."""
    rgba = render_pose(pose_positions(pose), size=(size, size))
    return (rgba[::-1].astype(np.float32) / 255.0).ravel()


def icon_pixels(pixels: np.ndarray, size: int = THUMB_SIZE, icon: int = ICON_SIZE) -> np.ndarray:
    """The small icon of a thumbnail's flat pixels ``(size * size * 4,)``: each ``size // icon``
    square averaged (a list row draws the icon, not the large preview, and a blank icon shows
    nothing)."""
    k = size // icon
    img = pixels.reshape(size, size, 4)[: icon * k, : icon * k]
    return img.reshape(icon, k, icon, k, 4).mean(axis=(1, 3)).astype(np.float32).ravel()
