"""PNG and animated GIF files of RGBA/RGB uint8 images, through Pillow, written atomically."""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Sequence

import numpy as np
from PIL import Image

from ..atomic import write_bytes

MAX_FPS = 50.0  # GIF delays are whole centiseconds; viewers slow down anything under 2 cs


def _image(array: np.ndarray) -> Image.Image:
    img = np.asarray(array)
    if img.dtype != np.uint8 or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (3, 4)) or 0 in img.shape[:2]:
        raise ValueError(f"an image must be uint8 (H, W), (H, W, 3) or (H, W, 4), got {img.dtype} {img.shape}")
    return Image.fromarray(img)


def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of a uint8 image ``(H, W)`` grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA."""
    buf = io.BytesIO()
    _image(image).save(buf, "PNG", optimize=True)
    return buf.getvalue()


def write_png(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write ``image`` (see ``encode_png``) to ``path`` atomically; return the path."""
    write_bytes(path, encode_png(image))
    return Path(path)


def gif_delays(n: int, fps: float) -> list[int]:
    """Milliseconds per frame in whole centiseconds whose running sum tracks ``k / fps`` (e.g.
    30, 30, 40 at 30 fps): GIF stores centiseconds, so a plain 33 ms would run slow."""
    ticks = np.rint(np.arange(n + 1) * 100.0 / fps).astype(int)
    return (np.diff(ticks) * 10).tolist()


def encode_gif(frames: Sequence[np.ndarray], fps: float) -> bytes:
    """Animated GIF bytes of uint8 frames ``(H, W, 3|4)`` (one size) at ``fps``, looping forever."""
    if len(frames) == 0:
        raise ValueError("no frames to write")
    if not 0 < fps <= MAX_FPS:
        raise ValueError(f"fps must be in (0, {MAX_FPS:g}] for GIF delays, got {fps}")
    rgba = [np.asarray(_image(f).convert("RGBA")) for f in frames]
    clear = any((f[..., 3] < 128).any() for f in rgba)
    images = [_paletted(f) for f in rgba] if clear else [Image.fromarray(f[..., :3]) for f in rgba]
    extra = {"transparency": TRANSPARENT_INDEX, "disposal": 2} if clear else {}  # clear each frame before the next
    buf = io.BytesIO()
    images[0].save(buf, "GIF", save_all=True, append_images=images[1:], duration=gif_delays(len(images), fps), loop=0,
                   optimize=False, **extra)
    return buf.getvalue()


TRANSPARENT_INDEX = 255  # palette entry left for pixels with alpha < 128


def _paletted(rgba: np.ndarray) -> Image.Image:
    """A frame with transparency: its colours in 255 palette entries, the clear pixels in the last."""
    quant = Image.fromarray(np.ascontiguousarray(rgba[..., :3])).quantize(colors=TRANSPARENT_INDEX)
    idx = np.array(quant)
    idx[rgba[..., 3] < 128] = TRANSPARENT_INDEX
    out = Image.fromarray(idx, "P")
    palette = quant.getpalette()[: 3 * TRANSPARENT_INDEX]
    out.putpalette(palette + [0] * (3 * 256 - len(palette)))
    return out


def write_gif(path: str | os.PathLike, frames: Sequence[np.ndarray], fps: float) -> Path:
    """Write an animated GIF (see ``encode_gif``) to ``path`` atomically; return the path."""
    write_bytes(path, encode_gif(frames, fps))
    return Path(path)
