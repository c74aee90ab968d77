"""Previews of a whole clip: a contact sheet of evenly spaced frames, or the frames of an animation.

Every frame of a clip is drawn with one fixed camera framing the whole motion, over one backdrop
(ground and the pelvis's path on the ground), so travel through space shows.
"""

from __future__ import annotations

import math

import numpy as np

from pathlib import Path

from ..motion.clip import MotionClip
from .png import MAX_FPS, write_gif, write_png
from ..motion.skeleton import JOINT_INDEX
from .text import LINE_HEIGHT, draw_text, text_height, text_width, wrap_text
from .raster import (BACKGROUND, DEFAULT_VIEW, RGBA, TRANSPARENT, head_centres, make_camera, pose_bounds,
                     render_backdrop, render_pose)

PREVIEW_SUFFIXES = (".png", ".gif")  # a contact sheet, a looping animation
SHEET_FRAMES = 12  # a contact sheet's frames unless asked otherwise
SEPARATOR: RGBA = (190, 194, 202, 255)
LABEL_COLOR = (60, 64, 72, 255)
PAPER: RGBA = (255, 255, 255, 255)
TITLE_COLOR: RGBA = (24, 26, 32, 255)
GAP = 2  # pixels between contact-sheet cells
PAD = 8  # around the sheet's title block
BAND = 4  # the sub-action colour strip under a cell
# one colour per sub-action, repeating (picked to stay apart from the body's blue and orange)
SUB_ACTION_COLORS: tuple[RGBA, ...] = ((46, 160, 90, 255), (150, 80, 190, 255), (200, 160, 20, 255),
                                       (20, 150, 170, 255), (190, 60, 110, 255), (110, 120, 130, 255))
LEGEND = "left side blue, right side orange; frames count from 1, as in Blender; a thick frame: a guide pose"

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
    scale = label_scale(size)
    out = []
    for i in indices:
        img = render_pose(pos[i], camera=camera, backdrop=backdrop)
        if labels:
            draw_text(img, frame_label(i, clip.fps), 3 * scale, 3 * scale, scale, LABEL_COLOR)
        out.append(img)
    return out


def label_scale(size: tuple[int, int]) -> int:
    """Text scale for a cell of ``size`` (h, w): 1x below 300 px, 2x to 500."""
    return max(1, round(min(size) / 200))


def frame_label(index: int, fps: float) -> str:
    """``"frame 15 | 0.70 s"`` for 0-based ``index``: frames count from 1, as Blender's do."""
    return f"frame {index + 1} | {index / fps:.2f} s"


def sub_action_at(clip: MotionClip, index: int) -> int | None:
    """Which sub-action frame ``index`` belongs to (its guide's ``frames`` span), or None."""
    for k, guide in enumerate(clip.guides):
        a, b = guide.get("frames", (0, 0))
        if a <= index < b:
            return k
    return None


def guide_cells(clip: MotionClip, indices: np.ndarray) -> set[int]:
    """The cells (positions in ``indices``) nearest each sub-action's guide-pose frame (none for a
    guide that was not imposed: no room, or a body standing still)."""
    return {int(np.abs(indices - g["guide_frame"]).argmin()) for g in clip.guides if g.get("guide_frame") is not None}


def make_contact_sheet(
    clip: MotionClip,
    frames: int = 24,
    cols: int | None = None,
    cell: tuple[int, int] = (240, 240),
    view: str = DEFAULT_VIEW,
    background: RGBA | None = BACKGROUND,
    trail: bool = True,
    labels: bool = True,
) -> np.ndarray:
    """A titled grid of ``frames`` evenly spaced frames (fewer if the clip is shorter), row by row.

    Above the grid: the clip's text and a legend (which colour is which side). Each cell names its
    frame (from 1, as Blender counts) and time, a strip under it has its sub-action's colour, and
    the cell nearest each sub-action's guide-pose frame has a thick frame in that colour.

    Args:
        cell: each frame's ``(h, w)``; cells are ``GAP`` pixels apart.
        cols: columns (default: about 3:2 columns to rows).
        trail: draw the pelvis's path on the ground.
        labels: the title block, the cells' labels and the sub-action strips.

    Returns:
        RGBA uint8 ``(T + rows * (h + B) + (rows - 1) * GAP, cols * w + (cols - 1) * GAP, 4)``, ``T``
        the title block's height and ``B`` the strip's (both 0 without labels).
    """
    idx = frame_indices(clip.num_frames, frames)
    n = len(idx)
    if cols is None:
        cols = math.ceil(n / max(1, round(math.sqrt(n / 1.5))))  # 24 -> 6 x 4, 4 -> 2 x 2
    cols = min(n, cols)
    rows = math.ceil(n / cols)
    h, w = cell
    width = cols * w + (cols - 1) * GAP
    title = _title_block(clip, width, label_scale(cell)) if labels else np.zeros((0, width, 4), np.uint8)
    band = BAND if labels else 0
    grid = np.empty((rows * (h + band) + (rows - 1) * GAP, width, 4), dtype=np.uint8)
    grid[:] = TRANSPARENT if background is None else SEPARATOR
    blank = TRANSPARENT if background is None else background
    images = _frames(clip, idx, cell, view, background, trail, labels)
    marked = guide_cells(clip, idx) if labels else set()
    for k in range(rows * cols):
        r, c = divmod(k, cols)
        y, x = r * (h + band + GAP), c * (w + GAP)
        grid[y : y + h, x : x + w] = images[k] if k < n else blank
        sub = sub_action_at(clip, int(idx[k])) if k < n and labels else None
        if sub is not None:
            color = SUB_ACTION_COLORS[sub % len(SUB_ACTION_COLORS)]
            grid[y + h : y + h + band, x : x + w] = color
            if k in marked:
                _thick_frame(grid, y, x, h, w, color, max(3, w // 60))
    return np.concatenate([title, grid])


def _title_block(clip: MotionClip, width: int, scale: int) -> np.ndarray:
    """The clip's text, its sub-actions in their strip colours, and the legend, on paper."""
    lines: list[tuple[str, RGBA]] = [(t, TITLE_COLOR) for t in wrap_text(clip.text or "motion", width - 2 * PAD, scale, 2)]
    for k, text in enumerate(clip.sub_actions):
        for t in wrap_text(f"{k + 1}. {text}", width - 2 * PAD, scale, 1):
            lines.append((t, SUB_ACTION_COLORS[k % len(SUB_ACTION_COLORS)]))
    lines += [(t, LABEL_COLOR) for t in wrap_text(LEGEND, width - 2 * PAD, scale, 2)]
    block = np.empty((2 * PAD + text_height(len(lines), scale), width, 4), dtype=np.uint8)
    block[:] = PAPER
    for k, (text, color) in enumerate(lines):
        draw_text(block, text, PAD, PAD + k * LINE_HEIGHT * scale, scale, color)
    return block


def _thick_frame(img: np.ndarray, y: int, x: int, h: int, w: int, color: RGBA, t: int) -> None:
    img[y : y + t, x : x + w] = color
    img[y + h - t : y + h, x : x + w] = color
    img[y : y + h, x : x + t] = color
    img[y : y + h, x + w - t : x + w] = color


def make_animation(
    clip: MotionClip,
    size: tuple[int, int] = (240, 240),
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


def write_preview(clip: MotionClip, path: str | Path, frames: int | None = None, size: tuple[int, int] | None = None,
                  view: str = DEFAULT_VIEW, background: RGBA | None = BACKGROUND) -> int:
    """Write ``clip``'s preview by ``path``'s suffix: ``.png`` a contact sheet of ``frames``
    (default ``SHEET_FRAMES``), ``.gif`` a looping animation (default every frame, capped by
    ``make_animation``); ``size`` (h, w) per frame. The one preview path of ``pgt2m preview`` and
    ``pgt2m generate --preview``. Returns the number of frames drawn."""
    path = Path(path)
    if path.suffix.lower() == ".png":
        count = min(frames or SHEET_FRAMES, clip.num_frames)
        write_png(path, make_contact_sheet(clip, count, view=view, background=background,
                                           **({"cell": size} if size else {})))
        return count
    drawn = make_animation(clip, view=view, frames=frames, background=background, **({"size": size} if size else {}))
    write_gif(path, drawn, min(len(drawn) / clip.seconds, MAX_FPS))  # MAX_FPS: a clip under 1/50 s
    return len(drawn)
