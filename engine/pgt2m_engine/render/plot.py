"""A minimal line chart into an RGBA array (training curves), with the project's bitmap font."""

from __future__ import annotations

import numpy as np

from .font import draw_text, text_width

SERIES_COLORS = ((40, 100, 200, 255), (220, 110, 40, 255), (60, 150, 80, 255))
_AXIS = (90, 94, 102, 255)
_GRID = (225, 228, 234, 255)


def _line(img: np.ndarray, x0: float, y0: float, x1: float, y1: float, color, width: int = 2) -> None:
    n = int(max(abs(x1 - x0), abs(y1 - y0))) + 1
    xs = np.linspace(x0, x1, n).round().astype(int)
    ys = np.linspace(y0, y1, n).round().astype(int)
    h, w = img.shape[:2]
    for dx in range(-(width // 2), width - width // 2):
        for dy in range(-(width // 2), width - width // 2):
            ok = (xs + dx >= 0) & (xs + dx < w) & (ys + dy >= 0) & (ys + dy < h)
            img[ys[ok] + dy, xs[ok] + dx] = color


def line_chart(series: dict[str, tuple[np.ndarray, np.ndarray]], size: tuple[int, int] = (360, 640), title: str = "",
               xlabel: str = "", log_y: bool = True) -> np.ndarray:
    """Draw ``{name: (x (n,), y (n,))}`` as lines; returns ``(H, W, 4)`` uint8 with a legend."""
    h, w = size
    img = np.full((h, w, 4), 255, np.uint8)
    left, right, top, bottom = 58, 16, 30, 40
    xs = np.concatenate([s[0] for s in series.values()])
    ys = np.concatenate([s[1] for s in series.values()])
    ty = np.log10(ys) if log_y else ys
    x_lo, x_hi = float(xs.min()), float(xs.max()) or 1.0
    y_lo, y_hi = float(ty.min()), float(ty.max())
    pad = 0.05 * (y_hi - y_lo or 1.0)
    y_lo, y_hi = y_lo - pad, y_hi + pad

    def px(x, y):
        yy = np.log10(y) if log_y else y
        return left + (x - x_lo) / max(x_hi - x_lo, 1e-9) * (w - left - right), top + (y_hi - yy) / (y_hi - y_lo) * (h - top - bottom)

    for k in range(5):  # horizontal grid with value labels
        v = y_lo + (y_hi - y_lo) * k / 4
        yp = top + (y_hi - v) / (y_hi - y_lo) * (h - top - bottom)
        _line(img, left, yp, w - right, yp, _GRID, 1)
        label = f"{10 ** v if log_y else v:.3g}"
        draw_text(img, label, left - 6 - text_width(label), int(yp) - 4, color=_AXIS)
    for k in range(5):
        v = x_lo + (x_hi - x_lo) * k / 4
        xp = left + (v - x_lo) / max(x_hi - x_lo, 1e-9) * (w - left - right)
        label = f"{v:.0f}"
        draw_text(img, label, int(xp) - text_width(label) // 2, h - bottom + 6, color=_AXIS)
    _line(img, left, top, left, h - bottom, _AXIS, 1)
    _line(img, left, h - bottom, w - right, h - bottom, _AXIS, 1)
    for (name, (x, y)), color in zip(series.items(), SERIES_COLORS):
        pts = [px(a, b) for a, b in zip(x, y)]
        for (ax, ay), (bx, by) in zip(pts, pts[1:]):
            _line(img, ax, ay, bx, by, color)
    draw_text(img, title, left, 8, color=(40, 44, 52, 255))
    draw_text(img, xlabel, w - right - text_width(xlabel), h - 16, color=_AXIS)
    x = left + 10
    for name, color in zip(series, SERIES_COLORS):
        img[top + 8 : top + 12, x : x + 16] = color
        draw_text(img, name, x + 20, top + 6, color=(40, 44, 52, 255))
        x += 30 + text_width(name)
    return img


def bar_chart(labels: list[str], values: list[float], errors: list[float] | None = None, title: str = "",
              width: int = 640, row: int = 22) -> np.ndarray:
    """Horizontal bars ``values`` with optional +-``errors`` whiskers; returns ``(H, W, 4)`` uint8."""
    left = 12 + max(text_width(label) for label in labels)
    right, top = 70, 30
    h = top + row * len(labels) + 12
    img = np.full((h, width, 4), 255, np.uint8)
    errs = [0.0 if e is None or not np.isfinite(e) else e for e in (errors or [0.0] * len(values))]
    hi = max(v + e for v, e in zip(values, errs)) or 1.0
    scale = (width - left - right) / hi
    for i, (label, v, e) in enumerate(zip(labels, values, errs)):
        y = top + i * row
        draw_text(img, label, left - 6 - text_width(label), y + 5, color=(40, 44, 52, 255))
        img[y + 3 : y + row - 5, left : left + max(1, int(v * scale))] = SERIES_COLORS[0]
        if e:
            _line(img, left + (v - e) * scale, y + row // 2 - 1, left + (v + e) * scale, y + row // 2 - 1, _AXIS, 1)
        draw_text(img, f"{v:.3g}", left + int((v + e) * scale) + 6, y + 5, color=_AXIS)
    _line(img, left, top - 2, left, h - 10, _AXIS, 1)
    draw_text(img, title, 12, 8, color=(40, 44, 52, 255))
    return img
