"""A sheet of captioned poses in titled rows: e.g. the candidate guide poses of the clusters
nearest to a prompt (``pgt2m memory show``), one row per cluster.

Every pose is drawn by one camera at one scale, so sizes compare across cells; by default each
pose is first moved so its pelvis is over the origin (its height is kept: it still stands on the
ground).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..motion.skeleton import JOINT_INDEX, NUM_JOINTS
from .text import LINE_HEIGHT, draw_text, text_height, text_width, wrap_text
from .raster import (BACKGROUND, DEFAULT_VIEW, RGBA, head_centres, make_camera, pose_bounds, render_backdrop,
                     render_pose)

PAPER: RGBA = (255, 255, 255, 255)
BORDER: RGBA = (196, 200, 208, 255)
RULE: RGBA = (222, 225, 230, 255)
TITLE_COLOR: RGBA = (24, 26, 32, 255)
CAPTION_COLOR: RGBA = (72, 76, 86, 255)
PAD = 8  # sheet border
CELL_GAP = 6  # between cells of a row
ROW_GAP = 12  # between rows (a rule runs through its middle)
TITLE_GAP = 5  # below a row's title
CAPTION_GAP = 3  # between a cell and its caption

Cell = tuple[np.ndarray, str]
Row = tuple[str, Sequence[Cell]]


def make_pose_sheet(
    rows: Sequence[Row],
    cell: tuple[int, int] = (128, 128),
    view: str = DEFAULT_VIEW,
    background: RGBA | None = BACKGROUND,
    paper: RGBA = PAPER,
    scale: int = 1,
    caption_lines: int = 2,
    title_lines: int = 2,
    recentre: bool = True,
) -> np.ndarray:
    """Draw ``rows`` of ``(title, [(positions (22, 3), caption), ...])`` as one RGBA image.

    Each row is its title (wrapped to the sheet's width, at most ``title_lines`` lines, the last
    ellipsized), then its cells left to right, each a ``cell (h, w)`` picture of a pose with its
    caption centred under it (wrapped to the cell's width, at most ``caption_lines`` lines).

    Args:
        view: a key of ``raster.VIEWS``; the default three-quarter view sees the front of a pose.
        background: each cell's backdrop (None: transparent); ``paper``: the sheet around cells.
        scale: text scale (1 is legible; 2 for large cells).
        recentre: move each pose so its pelvis is above the origin before framing.

    Returns:
        uint8 ``(H, W, 4)`` with ``W = 2 PAD + cols w + (cols - 1) CELL_GAP`` (``cols``: the most
        cells in a row, at least 1) and ``H = 2 PAD + sum of row heights + (rows - 1) ROW_GAP``;
        a row is ``text_height(t, scale) + TITLE_GAP + h + CAPTION_GAP + text_height(c, scale)``
        high, ``t`` its title's line count (at least 1) and ``c`` the most caption lines of any
        cell of the sheet (0 when no cell has a caption: no caption band and no ``CAPTION_GAP``).
    """
    if not rows:
        raise ValueError("a pose sheet needs at least one row")
    scale = max(1, int(scale))
    h, w = int(cell[0]), int(cell[1])
    if h < 1 or w < 1:
        raise ValueError(f"cell size must be positive, got {cell}")
    poses = []
    for title, cells in rows:
        for pos, _ in cells:
            p = np.array(pos, dtype=np.float64)
            if p.shape != (NUM_JOINTS, 3) or not np.isfinite(p).all():
                raise ValueError(f"positions must be finite with shape ({NUM_JOINTS}, 3), got {p.shape} in row {title!r}")
            if recentre:
                p[:, :2] -= p[JOINT_INDEX["pelvis"], :2]
            poses.append(p)

    cols = max([len(cells) for _, cells in rows] + [1])
    width = 2 * PAD + cols * w + (cols - 1) * CELL_GAP
    captions = [wrap_text(text, w - 4, scale, max_lines=max(caption_lines, 0)) for _, cells in rows for _, text in cells]
    cap_lines = max([len(c) for c in captions] + [0])
    cap_h = CAPTION_GAP + text_height(cap_lines, scale) if cap_lines else 0
    titles = [wrap_text(title, width - 2 * PAD, scale, max_lines=max(title_lines, 1)) or [""] for title, _ in rows]
    row_h = [text_height(len(t), scale) + TITLE_GAP + h + cap_h for t in titles]
    height = 2 * PAD + sum(row_h) + (len(rows) - 1) * ROW_GAP

    sheet = np.empty((height, width, 4), dtype=np.uint8)
    sheet[:] = paper
    images = iter(_render(poses, (h, w), view, background) if poses else [])
    captions_it = iter(captions)
    y = PAD
    for r, ((_, cells), title) in enumerate(zip(rows, titles)):
        if r:
            rule = y - ROW_GAP // 2 - 1
            sheet[rule, PAD : width - PAD] = RULE
        for k, line in enumerate(title):
            draw_text(sheet, line, PAD, y + k * LINE_HEIGHT * scale, scale, TITLE_COLOR)
        top = y + text_height(len(title), scale) + TITLE_GAP
        for c in range(len(cells)):
            x = PAD + c * (w + CELL_GAP)
            sheet[top : top + h, x : x + w] = next(images)
            _frame(sheet, top, x, h, w)
            for k, line in enumerate(next(captions_it)):
                lx = x + (w - text_width(line, scale)) // 2
                draw_text(sheet, line, lx, top + h + CAPTION_GAP + k * LINE_HEIGHT * scale, scale, CAPTION_COLOR)
        y += row_h[r] + ROW_GAP
    return sheet


def _render(poses: list[np.ndarray], size: tuple[int, int], view: str, background: RGBA | None) -> list[np.ndarray]:
    """Every pose ``(22, 3)`` through one camera framing them all, over one shared backdrop."""
    pos = np.stack(poses)
    camera = make_camera(pose_bounds(pos), size, view, points=np.concatenate([pos.reshape(-1, 3), head_centres(pos)]))
    backdrop = render_backdrop(camera, background=background)
    return [render_pose(p, camera=camera, backdrop=backdrop) for p in pos]


def _frame(sheet: np.ndarray, y: int, x: int, h: int, w: int) -> None:
    """A one-pixel border just inside the cell at (y, x)."""
    sheet[y, x : x + w] = BORDER
    sheet[y + h - 1, x : x + w] = BORDER
    sheet[y : y + h, x] = BORDER
    sheet[y : y + h, x + w - 1] = BORDER
