"""Previews of a whole clip: a contact sheet of evenly spaced frames, or the frames of an animation.

Every frame of a clip is drawn with one fixed camera framing the whole motion, over one backdrop
(ground and the pelvis's path on the ground), so travel through space shows.
"""

from __future__ import annotations

import math

import numpy as np

from ..clip import MotionClip
from ..skeleton import JOINT_INDEX
from .text import draw_text
from .raster import (BACKGROUND, DEFAULT_VIEW, RGBA, TRANSPARENT, head_centres, make_camera, pose_bounds,
                     render_backdrop, render_pose)

SEPARATOR: RGBA = (190, 194, 202, 255)
LABEL_COLOR = (60, 64, 72, 255)
GAP = 2  # pixels between contact-sheet cells

def frame_indices(num_frames: int, count: int) -> np.ndarray:
    """``min(count, num_frames)`` distinct frame indices ``(n,)`` spread evenly from first to last."""
    n = max(1, min(int(count), num_frames))
    # floor(x + 0.5), not rint: rint's ties-to-even can repeat an index when the step is 1.
    return np.floor(np.linspace(0, num_frames - 1, n) + 0.5).astype(int)


def _frames(clip: MotionClip, indices: np.ndarray, size: tuple[int, int], view: str,
            background: RGBA | None, trail: bool, labels: bool) -> list[np.ndarray]:
    pos = clip.positions()
    path = pos[:, JOINT_INDEX["pelvis"]].copy()
    path[:, 2] = 0.0  # the pelvis's track on the ground
    points = np.concatenate([pos.reshape(-1, 3), head_centres(pos), path])
    camera = make_camera(pose_bounds(pos), size, view, points=points)
    backdrop = render_backdrop(camera, background=background, trail=path if trail else None)
    scale = max(1, round(min(size) / 200))  # label size: 1x below 300 px, 2x to 500
    out = []
    for i in indices:
        img = render_pose(pos[i], camera=camera, backdrop=backdrop)
        if labels:
            draw_text(img, f"{i} {i / clip.fps:.2f}s", 3 * scale, 3 * scale, scale, LABEL_COLOR)
        out.append(img)
    return out


def make_contact_sheet(
    clip: MotionClip,
    frames: int = 24,
    cols: int | None = None,
    cell: tuple[int, int] = (160, 160),
    view: str = DEFAULT_VIEW,
    background: RGBA | None = BACKGROUND,
    trail: bool = True,
    labels: bool = True,
) -> np.ndarray:
    """A grid of ``frames`` evenly spaced frames (fewer if the clip is shorter), row by row.

    Args:
        cell: each frame's ``(h, w)``; cells are ``GAP`` pixels apart.
        cols: columns (default: about 3:2 columns to rows).
        trail: draw the pelvis's path on the ground.
        labels: write frame number and time in each cell.

    Returns:
        RGBA uint8 ``(rows * h + (rows - 1) * GAP, cols * w + (cols - 1) * GAP, 4)``.
    """
    idx = frame_indices(clip.num_frames, frames)
    n = len(idx)
    if cols is None:
        cols = math.ceil(n / max(1, round(math.sqrt(n / 1.5))))  # 24 -> 6 x 4, 4 -> 2 x 2
    cols = min(n, cols)
    rows = math.ceil(n / cols)
    h, w = cell
    sheet = np.empty((rows * h + (rows - 1) * GAP, cols * w + (cols - 1) * GAP, 4), dtype=np.uint8)
    sheet[:] = TRANSPARENT if background is None else SEPARATOR
    blank = TRANSPARENT if background is None else background
    images = _frames(clip, idx, cell, view, background, trail, labels)
    for k in range(rows * cols):
        r, c = divmod(k, cols)
        sheet[r * (h + GAP) : r * (h + GAP) + h, c * (w + GAP) : c * (w + GAP) + w] = images[k] if k < n else blank
    return sheet


def make_animation(
    clip: MotionClip,
    size: tuple[int, int] = (160, 160),
    view: str = DEFAULT_VIEW,
    frames: int | None = None,
    max_fps: float = 25.0,
    background: RGBA | None = BACKGROUND,
    trail: bool = True,
    labels: bool = True,
) -> list[np.ndarray]:
    """Frames ``(h, w, 4)`` uint8 of the clip, evenly spaced over its whole length.

    ``frames`` caps the count (default: every frame), and so does ``max_fps`` per second of clip.
    Shown at ``len(result) / clip.seconds`` fps they last as long as the clip.
    """
    count = min(frames or clip.num_frames, max(1, math.floor(clip.seconds * max_fps)))
    return _frames(clip, frame_indices(clip.num_frames, count), size, view, background, trail, labels)
