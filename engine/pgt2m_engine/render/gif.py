"""Animated GIF (GIF89a) in pure Python + numpy: median-cut palette, LZW, looping forever.

One global palette for all frames (quantised from a 15-bit colour histogram of every frame).
Opaque animations store each frame as the rectangle that changed since the previous one; frames
with transparency (alpha < 128) are stored whole and cleared between frames.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import Sequence

import numpy as np

from ..atomic import write_bytes

MAX_FPS = 50.0  # GIF delays are whole centiseconds; viewers slow down anything under 2 cs
_MAX_CODE = 4095  # codes are at most 12 bits; like giflib, clear the table before code 4095


def _bin15(rgb: np.ndarray) -> np.ndarray:
    """15-bit histogram bin ``(...)`` of uint8 colours ``(..., 3)``."""
    c = rgb.astype(np.int32) >> 3
    return (c[..., 0] << 10) | (c[..., 1] << 5) | c[..., 2]


def _median_cut(colors: np.ndarray, weights: np.ndarray, n: int) -> np.ndarray:
    """Split weighted colours ``(K, 3)`` into ``n`` boxes; return each box's weighted mean ``(<=n, 3)``."""

    def score(idx: np.ndarray) -> float:
        # Wide boxes with many pixels first: a wide box of rare anti-aliasing shades can wait.
        return float(np.ptp(colors[idx], axis=0).max() * np.sqrt(weights[idx].sum())) if len(idx) > 1 else -1.0

    boxes = [np.arange(len(colors))]
    scores = [score(boxes[0])]
    while len(boxes) < n:
        i = int(np.argmax(scores))
        if scores[i] <= 0:
            break
        idx = boxes[i]
        axis = int(np.argmax(np.ptp(colors[idx], axis=0)))
        idx = idx[np.argsort(colors[idx, axis], kind="stable")]
        cum = np.cumsum(weights[idx])
        cut = int(np.clip(np.searchsorted(cum, cum[-1] / 2), 1, len(idx) - 1))
        boxes[i : i + 1] = [idx[:cut], idx[cut:]]
        scores[i : i + 1] = [score(idx[:cut]), score(idx[cut:])]
    return np.array([np.average(colors[b], axis=0, weights=weights[b]) for b in boxes])


def _pack24(rgb: np.ndarray) -> np.ndarray:
    c = rgb.astype(np.int32)
    return (c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]


def quantize(frames: Sequence[np.ndarray], max_colors: int = 256) -> tuple[np.ndarray, list[np.ndarray], int | None]:
    """One palette for RGB/RGBA uint8 frames ``(H, W, 3|4)``; exact when the colours fit.

    Returns ``palette (P, 3)`` uint8, per-frame indices ``(H, W)`` uint8, and the transparent
    index (the last entry, kept for pixels with alpha < 128) or None when no pixel is transparent.
    """
    stack = np.stack([np.asarray(f) for f in frames])
    if stack.dtype != np.uint8 or stack.ndim != 4 or stack.shape[-1] not in (3, 4):
        raise ValueError(f"frames must be uint8 (H, W, 3|4) of one size, got {stack.dtype} {stack.shape[1:]}")
    rgb = stack[..., :3]
    clear = stack[..., 3] < 128 if stack.shape[-1] == 4 else np.zeros(stack.shape[:-1], dtype=bool)
    has_clear = bool(clear.any())
    budget = max_colors - has_clear
    bins = _bin15(rgb)
    counts = np.bincount(bins[~clear], minlength=1 << 15)
    used = np.flatnonzero(counts)
    # Exact colours only when the cheap histogram says they might fit (np.unique is the slow part).
    exact = np.unique(_pack24(rgb[~clear])) if len(used) <= budget else None
    if exact is not None and len(exact) <= budget:
        palette = np.stack([exact >> 16, (exact >> 8) & 255, exact & 255], axis=-1)
        index = np.searchsorted(exact, _pack24(rgb)).clip(0, max(len(exact) - 1, 0)).astype(np.uint8)
    else:
        sums = np.stack([np.bincount(bins[~clear], weights=rgb[..., ch][~clear], minlength=1 << 15) for ch in range(3)], -1)
        means = sums[used] / counts[used, None]
        palette = means if len(used) <= budget else _median_cut(means, counts[used].astype(np.float64), budget)
        # Every used bin -> its nearest palette entry; pixels then map through this table.
        d = (means**2).sum(1)[:, None] - 2 * means @ palette.T + (palette**2).sum(1)[None, :]
        lut = np.zeros(1 << 15, dtype=np.uint8)
        lut[used] = np.argmin(d, axis=1)
        index = lut[bins]
    palette = np.clip(np.rint(palette), 0, 255).astype(np.uint8).reshape(-1, 3)
    transparent = None
    if has_clear:
        transparent = len(palette)
        palette = np.vstack([palette, np.zeros((1, 3), dtype=np.uint8)])
        index[clear] = transparent
    return palette, list(index), transparent


def lzw_encode(data: bytes, min_code_size: int) -> bytes:
    """GIF LZW code stream (clear code first, end code last), packed LSB first; not yet sub-blocked."""
    clear, end = 1 << min_code_size, (1 << min_code_size) + 1
    codes, widths = [clear], [min_code_size + 1]
    width, next_code = min_code_size + 1, end + 1
    table: dict[int, int] = {}
    w = data[0]
    for c in data[1:]:
        key = (w << 8) | c  # (prefix code, next index) as one int: the fastest dict key
        hit = table.get(key)
        if hit is not None:
            w = hit
            continue
        codes.append(w)
        widths.append(width)
        if next_code >= (1 << width) and width < 12:  # the decoder widens here too
            width += 1
        if next_code >= _MAX_CODE:
            codes.append(clear)
            widths.append(width)
            table.clear()
            width, next_code = min_code_size + 1, end + 1
        else:
            table[key] = next_code
            next_code += 1
        w = c
    codes.append(w)
    widths.append(width)
    if next_code >= (1 << width) and width < 12:
        width += 1
    codes.append(end)
    widths.append(width)
    code_arr = np.array(codes, dtype=np.uint16)
    bits = (code_arr[:, None] >> np.arange(12, dtype=np.uint16)) & 1
    keep = np.arange(12)[None, :] < np.array(widths)[:, None]
    return np.packbits(bits[keep].astype(np.uint8), bitorder="little").tobytes()


def _sub_blocks(data: bytes) -> bytes:
    return b"".join(bytes([len(data[i : i + 255])]) + data[i : i + 255] for i in range(0, len(data), 255)) + b"\x00"


def _delays(n: int, fps: float) -> list[int]:
    """Centisecond delays whose running sum tracks ``k / fps`` (e.g. 3, 3, 4 at 30 fps)."""
    ticks = np.rint(np.arange(n + 1) * 100.0 / fps).astype(int)
    return np.diff(ticks).tolist()


def encode_gif(frames: Sequence[np.ndarray], fps: float) -> bytes:
    """GIF89a bytes of RGB/RGBA uint8 frames ``(H, W, 3|4)`` (one size) shown at ``fps``, looping forever."""
    if len(frames) == 0:
        raise ValueError("no frames to write")
    if not 0 < fps <= MAX_FPS:
        raise ValueError(f"fps must be in (0, {MAX_FPS:g}] for GIF delays, got {fps}")
    palette, indices, transparent = quantize(frames)
    h, w = indices[0].shape
    bits = max(1, int(np.ceil(np.log2(len(palette)))))
    table = np.zeros((1 << bits, 3), dtype=np.uint8)
    table[: len(palette)] = palette
    out = [
        b"GIF89a",
        struct.pack("<HHBBB", w, h, 0x80 | 0x70 | (bits - 1), 0, 0),
        table.tobytes(),
        b"\x21\xff\x0bNETSCAPE2.0\x03\x01" + struct.pack("<H", 0) + b"\x00",  # loop forever
    ]
    min_code = max(2, bits)
    for k, (idx, delay) in enumerate(zip(indices, _delays(len(indices), fps))):
        x0, y0, x1, y1 = 0, 0, w, h
        if transparent is None and k > 0:
            changed = idx != indices[k - 1]
            rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
            # An unchanged frame still needs its block (and delay): a one-pixel rectangle.
            y0, y1, x0, x1 = (rows[0], rows[-1] + 1, cols[0], cols[-1] + 1) if len(rows) else (0, 1, 0, 1)
        disposal = 1 if transparent is None else 2  # keep the last frame / clear to transparent
        flags = (disposal << 2) | (transparent is not None)
        out.append(struct.pack("<BBBBHBB", 0x21, 0xF9, 4, flags, int(delay), transparent or 0, 0))
        out.append(struct.pack("<BHHHHB", 0x2C, int(x0), int(y0), int(x1 - x0), int(y1 - y0), 0))
        out.append(bytes([min_code]) + _sub_blocks(lzw_encode(np.ascontiguousarray(idx[y0:y1, x0:x1]).tobytes(), min_code)))
    out.append(b"\x3b")
    return b"".join(out)


def write_gif(path: str | os.PathLike, frames: Sequence[np.ndarray], fps: float) -> Path:
    """Write an animated GIF (see ``encode_gif``) to ``path`` atomically; return the path."""
    write_bytes(path, encode_gif(frames, fps))
    return Path(path)
