"""Guide-pose thumbnails: the engine's rasteriser drawn into a ``bpy.utils.previews`` collection."""

import bpy
import bpy.utils.previews
import numpy as np

from .thumbnails import ICON_SIZE, THUMB_SIZE, icon_pixels, thumbnail_pixels
_collection = None


def _previews():
    global _collection
    if _collection is None:
        _collection = bpy.utils.previews.new()
    return _collection


def pose_icon(pose_id: int, pose: np.ndarray, pixels: np.ndarray | None = None) -> int:
    """The icon id of a pose's thumbnail, drawn on first use from ``pixels`` (already drawn by
    :func:`thumbnail_pixels`) or the pose (0 in background mode, where Blender makes no icons)."""
    key = f"pose{pose_id}"
    pcoll = _previews()
    preview = pcoll.get(key)
    if preview is None:
        preview = pcoll.new(key)
        pixels = thumbnail_pixels(pose) if pixels is None else pixels
        preview.image_size = (THUMB_SIZE, THUMB_SIZE)
        preview.image_pixels_float.foreach_set(pixels)
        preview.icon_size = (ICON_SIZE, ICON_SIZE)  # what a list row shows
        preview.icon_pixels_float.foreach_set(icon_pixels(pixels))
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
