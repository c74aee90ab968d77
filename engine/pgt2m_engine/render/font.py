"""A small hand-drawn bitmap font for labels on rendered images: printable ASCII (space to '~').

Glyphs are proportional, at most 5 pixels wide, on a 9-row cell: 7 rows from the cap line to the
baseline, then 2 rows of descender (g, j, p, q, y, comma, semicolon, underscore). Letters are
one pixel apart; lines are ``LINE_HEIGHT`` pixels apart. Any other character draws as '?', except
'\\t' (a space) and the ellipsis '\u2026' (which :func:`ellipsize` uses, three dots in one cell).

Everything scales by a whole factor ``scale``: each font pixel becomes ``scale x scale``.
"""

from __future__ import annotations

import numpy as np

RGBA = tuple[int, int, int, int]

CAP_HEIGHT = 7  # cap line to baseline
DESCENT = 2
GLYPH_HEIGHT = CAP_HEIGHT + DESCENT
LINE_HEIGHT = GLYPH_HEIGHT + 2  # baseline to baseline
SPACING = 1  # columns between glyphs
ELLIPSIS = "\u2026"
TEXT_COLOR: RGBA = (40, 44, 52, 255)

# One string per glyph: rows top to bottom, separated by spaces, '#' on. Seven rows (cap line to
# baseline) or nine (with the descender); short ones are padded with blank rows below.
_SOURCE: dict[str, str] = {
    " ": "... ... ... ... ... ... ...",
    "!": "# # # # # . #",
    '"': "#.# #.# ... ... ... ... ...",
    "#": ".#.#. .#.#. ##### .#.#. ##### .#.#. .#.#.",
    "$": "..#.. .#### #.#.. .###. ..#.# ####. ..#..",
    "%": "##..# ##..# ...#. ..#.. .#... #..## #..##",
    "&": ".##.. #..#. #.#.. .#... #.#.# #..#. .##.#",
    "'": "# # . . . . .",
    "(": "..# .#. #.. #.. #.. .#. ..#",
    ")": "#.. .#. ..# ..# ..# .#. #..",
    "*": "..... ..#.. #.#.# .###. #.#.# ..#.. .....",
    "+": "..... ..#.. ..#.. ##### ..#.. ..#.. .....",
    ",": ".. .. .. .. .. .# .# #.",
    "-": ".... .... .... #### .... .... ....",
    ".": ". . . . . . #",
    "/": "....# ....# ...#. ..#.. .#... #.... #....",
    "0": ".###. #...# #..## #.#.# ##..# #...# .###.",
    "1": "..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###.",
    "2": ".###. #...# ....# ...#. ..#.. .#... #####",
    "3": "##### ...#. ..#.. ...#. ....# #...# .###.",
    "4": "...#. ..##. .#.#. #..#. ##### ...#. ...#.",
    "5": "##### #.... ####. ....# ....# #...# .###.",
    "6": "..##. .#... #.... ####. #...# #...# .###.",
    "7": "##### ....# ...#. ..#.. .#... .#... .#...",
    "8": ".###. #...# #...# .###. #...# #...# .###.",
    "9": ".###. #...# #...# .#### ....# ...#. .##..",
    ":": ". . # . . # .",
    ";": ".. .. .# .. .. .# .# #.",
    "<": "...# ..#. .#.. #... .#.. ..#. ...#",
    "=": "..... ..... ##### ..... ##### ..... .....",
    ">": "#... .#.. ..#. ...# ..#. .#.. #...",
    "?": ".###. #...# ....# ...#. ..#.. ..... ..#..",
    "@": ".###. #...# #.### #.#.# #.### #.... .####",
    "A": ".###. #...# #...# ##### #...# #...# #...#",
    "B": "####. #...# #...# ####. #...# #...# ####.",
    "C": ".###. #...# #.... #.... #.... #...# .###.",
    "D": "####. #...# #...# #...# #...# #...# ####.",
    "E": "##### #.... #.... ####. #.... #.... #####",
    "F": "##### #.... #.... ####. #.... #.... #....",
    "G": ".###. #...# #.... #.### #...# #...# .####",
    "H": "#...# #...# #...# ##### #...# #...# #...#",
    "I": "### .#. .#. .#. .#. .#. ###",
    "J": "..### ...#. ...#. ...#. ...#. #..#. .##..",
    "K": "#...# #..#. #.#.. ##... #.#.. #..#. #...#",
    "L": "#.... #.... #.... #.... #.... #.... #####",
    "M": "#...# ##.## #.#.# #.#.# #...# #...# #...#",
    "N": "#...# #...# ##..# #.#.# #..## #...# #...#",
    "O": ".###. #...# #...# #...# #...# #...# .###.",
    "P": "####. #...# #...# ####. #.... #.... #....",
    "Q": ".###. #...# #...# #...# #.#.# #..#. .##.#",
    "R": "####. #...# #...# ####. #.#.. #..#. #...#",
    "S": ".#### #.... #.... .###. ....# ....# ####.",
    "T": "##### ..#.. ..#.. ..#.. ..#.. ..#.. ..#..",
    "U": "#...# #...# #...# #...# #...# #...# .###.",
    "V": "#...# #...# #...# #...# #...# .#.#. ..#..",
    "W": "#...# #...# #...# #.#.# #.#.# #.#.# .#.#.",
    "X": "#...# #...# .#.#. ..#.. .#.#. #...# #...#",
    "Y": "#...# #...# .#.#. ..#.. ..#.. ..#.. ..#..",
    "Z": "##### ....# ...#. ..#.. .#... #.... #####",
    "[": "### #.. #.. #.. #.. #.. ###",
    "\\": "#.... #.... .#... ..#.. ...#. ....# ....#",
    "]": "### ..# ..# ..# ..# ..# ###",
    "^": "..#.. .#.#. #...# ..... ..... ..... .....",
    "_": "..... ..... ..... ..... ..... ..... ..... #####",
    "`": "#. .# .. .. .. .. ..",
    "a": "..... ..... .###. ....# .#### #...# .####",
    "b": "#.... #.... ####. #...# #...# #...# ####.",
    "c": ".... .... .### #... #... #... .###",
    "d": "....# ....# .#### #...# #...# #...# .####",
    "e": "..... ..... .###. #...# ##### #.... .###.",
    "f": "..## .#.. #### .#.. .#.. .#.. .#..",
    "g": "..... ..... .#### #...# #...# #...# .#### ....# .###.",
    "h": "#.... #.... #.##. ##..# #...# #...# #...#",
    "i": "# . # # # # #",
    "j": "...# .... ..## ...# ...# ...# ...# #..# .##.",
    "k": "#... #... #..# #.#. ##.. #.#. #..#",
    "l": "#. #. #. #. #. #. .#",
    "m": "..... ..... ##.#. #.#.# #.#.# #.#.# #.#.#",
    "n": "..... ..... #.##. ##..# #...# #...# #...#",
    "o": "..... ..... .###. #...# #...# #...# .###.",
    "p": "..... ..... ####. #...# #...# #...# ####. #.... #....",
    "q": "..... ..... .#### #...# #...# #...# .#### ....# ....#",
    "r": ".... .... #.## ##.. #... #... #...",
    "s": "..... ..... .#### #.... .###. ....# ####.",
    "t": ".#.. .#.. #### .#.. .#.. .#.. ..##",
    "u": "..... ..... #...# #...# #...# #..## .##.#",
    "v": "..... ..... #...# #...# #...# .#.#. ..#..",
    "w": "..... ..... #...# #...# #.#.# #.#.# .#.#.",
    "x": "..... ..... #...# .#.#. ..#.. .#.#. #...#",
    "y": "..... ..... #...# #...# #...# #...# .#### ....# .###.",
    "z": "..... ..... ##### ...#. ..#.. .#... #####",
    "{": "..# .#. .#. #.. .#. .#. ..#",
    "|": "# # # # # # #",
    "}": "#.. .#. .#. ..# .#. .#. #..",
    "~": "..... ..... .#... #.#.# ...#. ..... .....",
    ELLIPSIS: "..... ..... ..... ..... ..... ..... #.#.#",
}


def _mask(rows: str) -> np.ndarray:
    grid = rows.split()
    if not CAP_HEIGHT <= len(grid) <= GLYPH_HEIGHT or len({len(r) for r in grid}) != 1:
        raise ValueError(f"bad glyph {rows!r}")
    grid += ["." * len(grid[0])] * (GLYPH_HEIGHT - len(grid))
    return np.array([[c == "#" for c in r] for r in grid], dtype=bool)


GLYPHS: dict[str, np.ndarray] = {ch: _mask(rows) for ch, rows in _SOURCE.items()}
"""Character -> ``(GLYPH_HEIGHT, width)`` bool mask."""
PRINTABLE = "".join(chr(c) for c in range(0x20, 0x7F))
assert set(PRINTABLE) <= set(GLYPHS)


def _glyph(ch: str) -> np.ndarray:
    return GLYPHS.get(" " if ch == "\t" else ch, GLYPHS["?"])


def text_width(text: str, scale: int = 1) -> int:
    """Width in pixels of one line of ``text`` at ``scale`` (0 for ""); the longest line if it has '\\n'."""
    if "\n" in text:
        return max(text_width(line, scale) for line in text.split("\n"))
    if not text:
        return 0
    return scale * (sum(_glyph(ch).shape[1] for ch in text) + SPACING * (len(text) - 1))


def text_height(lines: int = 1, scale: int = 1) -> int:
    """Height in pixels of ``lines`` lines of text, descenders included."""
    return 0 if lines <= 0 else scale * ((lines - 1) * LINE_HEIGHT + GLYPH_HEIGHT)


def text_mask(text: str, scale: int = 1) -> np.ndarray:
    """Bool mask ``(text_height(1, scale), text_width(text, scale))`` of one line of text."""
    if not text:
        return np.zeros((GLYPH_HEIGHT * scale, 0), dtype=bool)
    gap = np.zeros((GLYPH_HEIGHT, SPACING), dtype=bool)
    parts = []
    for ch in text:
        parts += [_glyph(ch), gap]
    mask = np.concatenate(parts[:-1], axis=1)
    return np.repeat(np.repeat(mask, scale, axis=0), scale, axis=1) if scale > 1 else mask


def draw_text(image: np.ndarray, text: str, x: int, y: int, scale: int = 1, color: RGBA = TEXT_COLOR,
              bold: bool = False) -> None:
    """Write ``text`` into an RGBA uint8 ``image (H, W, 4)`` in place, its cell's top-left at (x, y).

    The top of the cell is the cap line; the baseline is ``CAP_HEIGHT * scale`` below it. '\\n'
    starts a new line ``LINE_HEIGHT * scale`` lower. Anything outside the image is clipped (x and
    y may be negative). A colour with alpha below 255 is blended over the image. ``bold`` doubles
    each stroke one pixel (of ``scale``) to the right, one pixel wider in all.
    """
    scale = max(1, int(scale))
    if image.ndim != 3 or image.shape[2] != 4 or image.dtype != np.uint8:
        raise ValueError(f"image must be uint8 (H, W, 4), got {image.dtype} {image.shape}")
    for k, line in enumerate(text.split("\n")):
        mask = text_mask(line, scale)
        if bold and mask.shape[1]:
            mask = np.pad(mask, ((0, 0), (0, scale)))
            mask[:, scale:] |= mask[:, :-scale].copy()
        _stamp(image, mask, int(x), int(y) + k * LINE_HEIGHT * scale, color)


def _stamp(image: np.ndarray, mask: np.ndarray, x: int, y: int, color: RGBA) -> None:
    h, w = image.shape[:2]
    y0, x0 = max(y, 0), max(x, 0)
    y1, x1 = min(y + mask.shape[0], h), min(x + mask.shape[1], w)
    if y0 >= y1 or x0 >= x1:
        return
    m = mask[y0 - y : y1 - y, x0 - x : x1 - x]
    region = image[y0:y1, x0:x1]
    a = color[3] / 255.0
    if a >= 1.0:
        region[m] = color
        return
    if a <= 0.0:
        return
    dst = region[m].astype(np.float64) / 255.0  # (n, 4), straight alpha
    src = np.array(color, dtype=np.float64) / 255.0
    out_a = a + dst[:, 3] * (1.0 - a)
    rgb = (src[:3] * a + dst[:, :3] * (dst[:, 3:] * (1.0 - a))) / np.maximum(out_a, 1e-9)[:, None]
    region[m] = np.clip(np.rint(np.concatenate([rgb, out_a[:, None]], axis=1) * 255.0), 0, 255).astype(np.uint8)


def ellipsize(text: str, max_width: int, scale: int = 1) -> str:
    """``text`` if it fits in ``max_width`` pixels, else its longest prefix that fits followed by '\u2026'.

    Returns "" when not even the ellipsis fits.
    """
    if text_width(text, scale) <= max_width:
        return text
    for n in range(len(text) - 1, -1, -1):
        cut = text[:n].rstrip() + ELLIPSIS
        if text_width(cut, scale) <= max_width:
            return cut
    return ""


def wrap_text(text: str, max_width: int, scale: int = 1, max_lines: int | None = None) -> list[str]:
    """Break ``text`` into lines no wider than ``max_width`` pixels at ``scale``.

    Breaks at spaces (a run of spaces inside a line is kept, at a break it is dropped) and at '\\n'; a
    word too long for a line is split between characters. With ``max_lines``, text that does not
    fit ends the last line in '\u2026'. Returns ``[]`` for empty or blank text.
    """
    lines: list[str] = []
    for para in text.split("\n"):
        line = ""
        for word in para.split(" "):
            if not word:
                if line:
                    line += " "  # keep inner runs of spaces ("a  b")
                continue
            trial = f"{line} {word}" if line else word
            if text_width(trial, scale) <= max_width:
                line = trial
                continue
            if line.strip():
                lines.append(line.rstrip())
            line = ""
            while text_width(word, scale) > max_width:  # split a word that is too long for any line
                n = max(1, _fit(word, max_width, scale))
                lines.append(word[:n])
                word = word[n:]
            line = word
        if line.strip():
            lines.append(line.rstrip())
    if max_lines is not None and len(lines) > max_lines:
        if max_lines <= 0:
            return []
        rest = " ".join(lines[max_lines - 1 :])
        lines = lines[: max_lines - 1] + [ellipsize(rest, max_width, scale)]
    return lines


def _fit(text: str, max_width: int, scale: int) -> int:
    """Most leading characters of ``text`` that fit in ``max_width``."""
    n = 0
    while n < len(text) and text_width(text[: n + 1], scale) <= max_width:
        n += 1
    return n
