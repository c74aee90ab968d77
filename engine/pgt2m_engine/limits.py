"""What the engine accepts from a file or an option, and the one gate every file goes through
(docs/limits.md lists both).

Every reader opens its file through :func:`read_bytes` / :func:`read_text` / :func:`read_json` /
:func:`npz_members` / :func:`npy_header`: a regular file (a FIFO would block, a device never
ends), its size checked against the limit before a byte is read, text decoded with one clear
error, array sizes known from their headers before anything is inflated. So no input, however
small the file, can make the tool use gigabytes or run for hours; the error names the limit.
"""

from __future__ import annotations

import json
import os
import stat
import sys
import tokenize
import zipfile
import zlib
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from .errors import Pgt2mError

MiB = 2**20

MAX_FILE_BYTES = 512 * MiB  # a BVH or clip file (real captures: a few MB to ~100 MB)
MAX_JSON_BYTES = 4 * MiB  # a joint map, a captions or timeline file
MAX_TEXT_BYTES = 4 * MiB  # a prompts or captions file
MAX_JSON_DEPTH = 32  # nesting of a JSON file (a joint map needs 3)
MAX_FRAMES = 216_000  # frames of one motion: an hour at 60 fps
MAX_SECONDS = 3600.0  # seconds of one motion
MIN_FPS, MAX_FPS = 1.0, 1000.0  # frame rates (BVH frame times 1 ms .. 1 s)
MAX_JOINTS = 1024  # joints of one skeleton (game rigs with fingers and twist bones: ~300)
MAX_CHANNELS = 6  # channels of one BVH joint
# Joints x frames of one BVH take: each costs ~60 bytes in the reader and ~250 in the import that
# follows, so this keeps an import under ~1.5 GB (a 60-joint take: 60 min at 20 fps, 20 at 60 fps)
MAX_JOINT_FRAMES = 4_500_000
MAX_MEMBER_BYTES = 256 * MiB  # one array inside a clip or keys .npz, from its header
MAX_NPZ_BYTES = 512 * MiB  # all the arrays read from one .npz together, inflated
MAX_PREVIEW_FRAMES = 2000  # frames of a GIF preview
MAX_PREVIEW_PIXELS = 64_000_000  # pixels of one preview image (a contact sheet of 8k x 8k)
LONGER_TAKE = "split the take, or import its first part with --max-seconds S"  # the end of a take's limit error
MAX_EXTENT_M = 10_000.0  # a position given in a path or keys file: 10 km from the origin


class LimitError(Pgt2mError, ValueError):
    """An input beyond a stated limit; the message names the input and the limit."""


def shown(path: str | os.PathLike) -> str:
    """A path as error messages show it: on one line (a newline in a name is written ``\\n``)."""
    text = str(path)
    return text if text.isprintable() else text.encode("unicode_escape").decode("ascii")


def _over(size: float, limit: int) -> str:
    """``size``, over ``limit`` bytes, in words that cannot read as equal to it (4.0 MiB vs 4 MiB)."""
    shown_size = f"{size / MiB:,.1f} MiB" if size - limit >= MiB / 10 else f"{size:,.0f} bytes"
    return f"{shown_size}; the limit is {limit / MiB:,.4g} MiB ({limit:,} bytes)"


def regular_file(path: str | os.PathLike, limit: int = MAX_FILE_BYTES, what: str = "file") -> int:
    """The size of ``path``, a regular file (symlinks followed) of at most ``limit`` bytes; else
    one line: no such file, a folder, a FIFO or device (which would block or never end), too big."""
    where = shown(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise Pgt2mError(f"{where}: cannot read (no such file)") from None
    except OSError as exc:
        raise Pgt2mError(f"{where}: cannot read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise Pgt2mError(f"{where}: is a folder; give a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise Pgt2mError(f"{where}: not a regular file (a pipe, device or socket); give a {what}")
    if st.st_size > limit:
        raise LimitError(f"{where}: the {what} is {_over(st.st_size, limit)}")
    return st.st_size


def _read_capped(fh: BinaryIO, limit: int, where: str, what: str) -> bytes:  # or str, from a text stream
    """At most ``limit`` bytes of ``fh`` (a file that grew since it was checked, or a pipe)."""
    data = fh.read(limit + 1)
    if len(data) > limit:
        raise LimitError(f"{where}: the {what} is longer than the limit of {limit / MiB:,.0f} MiB ({limit:,} bytes)")
    return data


def read_bytes(path: str | os.PathLike, limit: int = MAX_FILE_BYTES, what: str = "file") -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (:func:`regular_file`)."""
    regular_file(path, limit, what)
    try:
        with open(path, "rb") as fh:
            return _read_capped(fh, limit, shown(path), what)
    except OSError as exc:
        raise Pgt2mError(f"{shown(path)}: cannot read ({exc.strerror or exc})") from None


def decode_text(data: bytes, where: str) -> str:
    """UTF-8 text, with or without a byte-order mark (Windows tools write one); else one line
    naming the first bad byte."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise Pgt2mError(f"{where}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
                         "save it as UTF-8") from None


def read_text(path: str | os.PathLike, limit: int = MAX_TEXT_BYTES, what: str = "text file") -> str:
    """A UTF-8 text file of at most ``limit`` bytes; ``-`` reads standard input, with the same cap."""
    if str(path) == "-":  # bytes where standard input has them (a text stream where it was replaced)
        data = _read_capped(getattr(sys.stdin, "buffer", sys.stdin), limit, "standard input", what)
        return data if isinstance(data, str) else decode_text(data, "standard input")
    return decode_text(read_bytes(path, limit, what), shown(path))


def json_depth(text: str) -> int:
    """How deep brackets nest outside strings (Python's parser would recurse past its limit first)."""
    depth = deepest = 0
    quoted = escaped = False
    for ch in text:
        if quoted:
            escaped, quoted = (False, True) if escaped else (ch == "\\", ch != '"')
        elif ch == '"':
            quoted = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def read_json(path: str | os.PathLike, what: str) -> Any:
    """A small JSON file: regular, size, encoding and nesting checked; one-line errors name the file.
    ``NaN`` and ``Infinity`` (not JSON, but Python writes them) are refused."""
    where = shown(path)
    text = read_text(path, MAX_JSON_BYTES, what)
    deepest = json_depth(text)
    if deepest > MAX_JSON_DEPTH:
        raise LimitError(f"{where}: JSON nested {deepest} deep; the limit is {MAX_JSON_DEPTH}")
    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise Pgt2mError(f"{where}: not JSON ({exc.msg} at line {exc.lineno})") from None
    except ValueError as exc:  # _no_constant
        raise Pgt2mError(f"{where}: {exc}") from None


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number JSON allows; give a finite number")


def check_frames(frames: int, fps: float, where: str) -> None:
    """A motion's frame count and rate are within the limits (before any array is made)."""
    if not (np.isfinite(fps) and MIN_FPS <= fps <= MAX_FPS):
        raise LimitError(f"{where}: frame rate {fps:g} fps is outside {MIN_FPS:g}..{MAX_FPS:g} fps")
    if frames > MAX_FRAMES:
        raise LimitError(f"{where}: {frames} frames; the limit is {MAX_FRAMES} frames")
    if frames / fps > MAX_SECONDS:
        raise LimitError(f"{where}: {frames / fps:.7g} s of motion; the limit is {MAX_SECONDS:.0f} s")


NpzHeaders = dict[str, tuple[tuple[int, ...], np.dtype]]


def _member_header(fh: BinaryIO) -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype from an npy header; ValueError for a damaged one (numpy parses it as
    Python source, so it can also raise SyntaxError, TokenError, TypeError ...)."""
    try:
        version = np.lib.format.read_magic(fh)
        shape, _, dtype = (np.lib.format.read_array_header_1_0(fh) if version == (1, 0)
                           else np.lib.format.read_array_header_2_0(fh))
    except (SyntaxError, tokenize.TokenError, TypeError, KeyError, IndexError, MemoryError, RecursionError) as exc:
        raise ValueError(f"damaged array header ({exc.__class__.__name__})") from None
    return tuple(shape), dtype


def _array_bytes(shape: tuple[int, ...], dtype: np.dtype) -> float:
    return float(np.prod(shape, dtype=np.float64)) * dtype.itemsize


def npz_members(path: str | os.PathLike, keys: tuple[str, ...], what: str = "file") -> NpzHeaders:
    """Shape and dtype of the ``keys`` present in an ``.npz`` (others are never opened), read from
    the members' headers: before any array is inflated, each member's declared size must be within
    ``MAX_MEMBER_BYTES`` and all of them together within ``MAX_NPZ_BYTES``, the array must fit in
    its member, and its dtype must not need unpickling."""
    where = shown(path)
    regular_file(path, MAX_FILE_BYTES, what)
    out: NpzHeaders = {}
    try:
        with zipfile.ZipFile(path) as zf:
            infos = {k: zf.NameToInfo[f"{k}.npy"] for k in keys if f"{k}.npy" in zf.NameToInfo}
            total = sum(info.file_size for info in infos.values())
            for key, info in infos.items():
                if info.file_size > MAX_MEMBER_BYTES:
                    raise LimitError(f"{where}: '{key}' inflates to {_over(info.file_size, MAX_MEMBER_BYTES)} an array")
            if total > MAX_NPZ_BYTES:
                raise LimitError(f"{where}: its arrays inflate to {_over(total, MAX_NPZ_BYTES)} together")
            for key, info in infos.items():
                with zf.open(info) as fh:
                    shape, dtype = _member_header(fh)
                if dtype.hasobject:
                    raise Pgt2mError(f"{where}: not a readable .npz: '{key}' holds Python objects (pickled), which are refused")
                if _array_bytes(shape, dtype) > info.file_size:  # numpy allocates the header's shape first
                    raise LimitError(f"{where}: '{key}' declares shape {shape} of {dtype}, more than its "
                                     f"{info.file_size} bytes hold")
                out[key] = (shape, dtype)
    # zipfile raises NotImplementedError / RuntimeError for encrypted or unsupported members
    except (zipfile.BadZipFile, ValueError, EOFError, OSError, zlib.error, NotImplementedError, RuntimeError) as exc:
        if isinstance(exc, Pgt2mError):
            raise
        raise Pgt2mError(f"{where}: not a readable .npz ({exc.__class__.__name__}: {exc})") from None
    return out


def npz_arrays(path: str | os.PathLike, headers: NpzHeaders) -> dict[str, np.ndarray]:
    """The members :func:`npz_members` checked, loaded (no pickles); one line if one is damaged."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {k: npz[k] for k in headers}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, zlib.error, NotImplementedError, RuntimeError) as exc:
        raise Pgt2mError(f"{shown(path)}: not a readable .npz ({exc.__class__.__name__}: {exc})") from None


def npy_header(path: str | os.PathLike, what: str = ".npy file") -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype of a ``.npy`` file from its header (nothing loaded): a regular file within
    ``MAX_FILE_BYTES`` that starts with the npy magic, an array its bytes hold, no Python objects."""
    where = shown(path)
    size = regular_file(path, MAX_FILE_BYTES, what)
    try:
        with open(path, "rb") as fh:
            if fh.read(6) != b"\x93NUMPY":
                raise Pgt2mError(f"{where}: not a .npy array (no npy header{'; it is empty' if size == 0 else ''})")
            fh.seek(0)
            shape, dtype = _member_header(fh)
    except (OSError, ValueError, EOFError) as exc:
        raise Pgt2mError(f"{where}: not a readable .npy array ({exc.__class__.__name__}: {exc})") from None
    if dtype.hasobject:
        raise Pgt2mError(f"{where}: holds Python objects (pickled), which are refused")
    if _array_bytes(shape, dtype) > size:
        raise LimitError(f"{where}: declares shape {shape} of {dtype}, more than its {size} bytes hold")
    return shape, dtype


def real_dtype(dtype: np.dtype) -> bool:
    """Whether an array of ``dtype`` holds real numbers (not text, complex, bool or objects)."""
    return dtype.kind in "fiu"
