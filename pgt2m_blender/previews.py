"""Guide-pose thumbnails: the engine's rasteriser drawn into a ``bpy.utils.previews`` collection."""

import bpy
import bpy.utils.previews
import numpy as np

from pgt2m_engine.memory.pose import pose_positions
from pgt2m_engine.render.raster import render_pose

THUMB_SIZE = 96  # pixels; the panel shows them scaled, and 96 keeps the arms readable
_collection = None


def _previews():
    global _collection
    if _collection is None:
        _collection = bpy.utils.previews.new()
    return _collection


def thumbnail_pixels(pose: np.ndarray, size: int = THUMB_SIZE) -> np.ndarray:
    """A pose ``(132,)`` as the flat float RGBA a preview takes: rows bottom-first, 0..1."""
    rgba = render_pose(pose_positions(pose), size=(size, size))
    return (rgba[::-1].astype(np.float32) / 255.0).ravel()


def pose_icon(pose_id: int, pose: np.ndarray) -> int:
    """The icon id of a pose's thumbnail, drawn on first use (0 in background mode, where
    Blender makes no icons)."""
    key = f"pose{pose_id}"
    pcoll = _previews()
    preview = pcoll.get(key)
    if preview is None:
        preview = pcoll.new(key)
        preview.image_size = (THUMB_SIZE, THUMB_SIZE)
        preview.image_pixels_float.foreach_set(thumbnail_pixels(pose))
    return preview.icon_id


def cached_icon(pose_id: int) -> int:
    """The icon id if the thumbnail was drawn already, else 0 (drawing is for operators, not draw())."""
    preview = _previews().get(f"pose{pose_id}")
    return preview.icon_id if preview is not None else 0


def clear() -> None:
    """Free the thumbnails (on unregister)."""
    global _collection
    if _collection is not None:
        bpy.utils.previews.remove(_collection)
        _collection = None
