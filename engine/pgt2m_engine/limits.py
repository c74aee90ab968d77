"""What the engine accepts from a file or an option, in one place (docs/limits.md lists them).

Every reader checks these before it allocates, so no input, however small the file, can make
the tool use gigabytes or run for hours; the error names the limit.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from .errors import Pgt2mError

MiB = 2**20

MAX_FILE_BYTES = 512 * MiB  # a BVH or clip file (real captures: a few MB to ~100 MB)
MAX_JSON_BYTES = 4 * MiB  # a joint map, a captions or timeline file
MAX_JSON_DEPTH = 32  # nesting of a JSON file (a joint map needs 3)
MAX_FRAMES = 216_000  # frames of one motion: an hour at 60 fps
MAX_SECONDS = 3600.0  # seconds of one motion
MIN_FPS, MAX_FPS = 1.0, 1000.0  # frame rates (BVH frame times 1 ms .. 1 s)
MAX_JOINTS = 1024  # joints of one skeleton (game rigs with fingers and twist bones: ~300)
MAX_CHANNELS = 6  # channels of one BVH joint
MAX_MEMBER_BYTES = 256 * MiB  # one array inside a clip .npz, from its header
MAX_PREVIEW_FRAMES = 2000  # frames of a GIF preview
MAX_PREVIEW_PIXELS = 64_000_000  # pixels of one preview image (a contact sheet of 8k x 8k)


class LimitError(Pgt2mError, ValueError):
    """An input beyond a stated limit; the message names the input and the limit."""


def check_file_size(path: str | os.PathLike, limit: int = MAX_FILE_BYTES, what: str = "file") -> None:
    size = Path(path).stat().st_size
    if size > limit:
        raise LimitError(f"{path}: the {what} is {size / MiB:.1f} MiB; the limit is {limit / MiB:.0f} MiB")


def check_frames(frames: int, fps: float, where: str) -> None:
    """A motion's frame count and rate are within the limits (before any array is made)."""
    if not (np.isfinite(fps) and MIN_FPS <= fps <= MAX_FPS):
        raise LimitError(f"{where}: frame rate {fps:g} fps is outside {MIN_FPS:g}..{MAX_FPS:g} fps")
    if frames > MAX_FRAMES:
        raise LimitError(f"{where}: {frames} frames; the limit is {MAX_FRAMES} frames")
    if frames / fps > MAX_SECONDS:
        raise LimitError(f"{where}: {frames / fps:.0f} s of motion; the limit is {MAX_SECONDS:.0f} s")


def read_json(path: str | os.PathLike, what: str) -> Any:
    """A small JSON file: size, encoding and nesting checked; one-line errors name the file."""
    where = str(path)
    try:
        check_file_size(path, MAX_JSON_BYTES, what)
        text = Path(path).read_bytes().decode("utf-8")
    except OSError as exc:
        raise Pgt2mError(f"{where}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise Pgt2mError(f"{where}: not UTF-8 text (byte {exc.start})") from None
    depth = deepest = 0
    quoted = escaped = False
    for ch in text:  # brackets outside strings: Python's parser would recurse past its limit first
        if quoted:
            escaped, quoted = (False, True) if escaped else (ch == "\\", ch != '"')
        elif ch == '"':
            quoted = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    if deepest > MAX_JSON_DEPTH:
        raise LimitError(f"{where}: JSON nested {deepest} deep; the limit is {MAX_JSON_DEPTH}")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise Pgt2mError(f"{where}: not valid JSON ({exc.msg} at line {exc.lineno})") from None


def npz_member_shapes(path: str | os.PathLike, keys: tuple[str, ...]) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Shape and dtype of the ``keys`` present in an ``.npz``, read from the members' headers
    without loading them; a member whose header declares more than ``MAX_MEMBER_BYTES``, or
    whose compressed stream would inflate past that, is refused."""
    where = str(path)
    out = {}
    try:
        with zipfile.ZipFile(path) as zf:
            for key in keys:
                try:
                    info = zf.getinfo(f"{key}.npy")
                except KeyError:
                    continue
                if info.file_size > MAX_MEMBER_BYTES:
                    raise LimitError(f"{where}: '{key}' inflates to {info.file_size / MiB:.0f} MiB; the limit is "
                                     f"{MAX_MEMBER_BYTES / MiB:.0f} MiB")
                with zf.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    shape, _, dtype = (np.lib.format.read_array_header_1_0(fh) if version == (1, 0)
                                       else np.lib.format.read_array_header_2_0(fh))
                if int(np.prod(shape, dtype=np.float64)) * dtype.itemsize > MAX_MEMBER_BYTES:
                    raise LimitError(f"{where}: '{key}' declares shape {shape}; the limit is {MAX_MEMBER_BYTES / MiB:.0f} MiB an array")
                out[key] = (tuple(shape), dtype)
    # zipfile raises NotImplementedError / RuntimeError for encrypted or unsupported members
    except (zipfile.BadZipFile, ValueError, EOFError, OSError, zlib.error, NotImplementedError, RuntimeError) as exc:
        if isinstance(exc, LimitError):
            raise
        raise Pgt2mError(f"{where}: not a readable .npz ({exc.__class__.__name__}: {exc})") from None
    return out
