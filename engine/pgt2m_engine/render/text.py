"""Text on RGBA images for the command line's pictures (contact sheets, pose sheets), drawn
with Pillow's bundled font. Blender's thumbnails never draw text, so the add-on needs no Pillow.

``scale`` multiplies the base size (1 is legible at the sizes pictures use; 2 for large cells).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

RGBA = tuple[int, int, int, int]
TEXT_COLOR: RGBA = (40, 44, 52, 255)
BASE_SIZE = 11  # px: the font's em at scale 1
LINE_HEIGHT = 13  # baseline to baseline at scale 1
ELLIPSIS = "\u2026"


@lru_cache(maxsize=8)
def _font(scale: int) -> ImageFont.FreeTypeFont:
    return ImageFont.load_default(size=BASE_SIZE * scale)


def text_width(text: str, scale: int = 1) -> int:
    """Width in pixels of ``text`` at ``scale`` (0 for ""); the longest line if it has '\\n'."""
    return max((int(np.ceil(_font(scale).getlength(line))) for line in text.split("\n")), default=0)


def text_height(lines: int = 1, scale: int = 1) -> int:
    """Height in pixels of ``lines`` lines of text."""
    return LINE_HEIGHT * scale * max(lines, 0)


def draw_text(image: np.ndarray, text: str, x: int, y: int, scale: int = 1, color: RGBA = TEXT_COLOR,
              bold: bool = False) -> None:
    """Write ``text`` into an RGBA uint8 ``image (H, W, 4)`` in place, its top-left at (x, y);
    '\\n' starts a new line; what falls outside the image is clipped."""
    if image.ndim != 3 or image.shape[2] != 4 or image.dtype != np.uint8:
        raise ValueError(f"draw_text needs an RGBA uint8 image, got {image.dtype} {image.shape}")
    layer = Image.fromarray(image, "RGBA")
    draw = ImageDraw.Draw(layer)
    for k, line in enumerate(text.split("\n")):
        draw.text((x, y + k * LINE_HEIGHT * scale), line, font=_font(scale), fill=tuple(color),
                  stroke_width=1 if bold else 0, stroke_fill=tuple(color))
    image[:] = np.asarray(layer)


def ellipsize(text: str, max_width: int, scale: int = 1) -> str:
    """``text`` if it fits in ``max_width`` pixels, else its longest prefix that fits followed by
    '\u2026' ("" when not even that fits)."""
    if text_width(text, scale) <= max_width:
        return text
    for n in range(len(text), -1, -1):
        cut = text[:n].rstrip() + ELLIPSIS
        if text_width(cut, scale) <= max_width:
            return cut if n else ""
    return ""


def wrap_text(text: str, max_width: int, scale: int = 1, max_lines: int | None = None) -> list[str]:
    """Break ``text`` into lines no wider than ``max_width`` pixels at word boundaries (a word
    too long for a line is split); with ``max_lines``, the last kept line is ellipsized."""
    lines: list[str] = []
    for word in text.split():
        pieces = _pieces(word, max_width, scale)
        if lines and text_width(f"{lines[-1]} {pieces[0]}", scale) <= max_width:
            lines[-1] = f"{lines[-1]} {pieces.pop(0)}"
        lines.extend(pieces)
    if max_lines is not None and len(lines) > max_lines:
        kept = lines[:max_lines]
        if kept:
            kept[-1] = ellipsize(f"{kept[-1]} {lines[max_lines]}", max_width, scale)
        return kept
    return lines


def _pieces(word: str, max_width: int, scale: int) -> list[str]:
    """``word`` cut into runs that each fit ``max_width`` (one character at least)."""
    out = []
    while word:
        n = len(word)
        while n > 1 and text_width(word[:n], scale) > max_width:
            n -= 1
        out.append(word[:n])
        word = word[n:]
    return out
