"""BVH reader for real-world files.

Accepts any rotation channel order, 3 or 6 (or any subset of position + rotation) channels per
joint, a root with or without position channels, tabs or spaces anywhere, End Sites, zero
offsets and any frame rate. Units are whatever the file uses; :func:`skeleton_height` lets the
caller work them out.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np

from ...errors import Pgt2mError
from ...motion.kinematics import global_rotations
from ...limits import LONGER_TAKE, MAX_CHANNELS, MAX_JOINT_FRAMES, MAX_JOINTS, LimitError, check_frames, regular_file, shown
from ...motion.rotations import qrot, quat_from_euler

_POSITION = {"Xposition": 0, "Yposition": 1, "Zposition": 2}
_ROTATION = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
_BLOCK = 1 << 20  # bytes of motion text parsed at a time
_LINE = 1 << 16  # longest line read for the Frames / Frame Time header, longest value
_HEADER_LINES = 64  # blank lines allowed between MOTION and Frames
MAX_HEADER_BYTES = 16 << 20  # the hierarchy: 1,024 joints take ~150 KB


class BvhError(Pgt2mError, ValueError):
    """A BVH file that cannot be read; the message names the file and the problem."""


@dataclass
class BvhMotion:
    """A BVH file's skeleton and motion.

    Attributes:
        names: ``J`` joint names in file order.
        parents: ``(J,)`` parent index, ``-1`` for the root.
        offsets: ``(J, 3)`` OFFSET of each joint from its parent, file units.
        end_sites: joint index -> End Site offset ``(3,)`` for joints that have one.
        channels: per joint, its channel names in file order.
        frame_time: seconds per frame.
        rotations: ``(F, J, 4)`` local quaternions from the rotation channels (identity if none).
        translations: ``(F, J, 3)`` local translation of each joint: its position channels
            where present, else its OFFSET.
    """

    names: list[str]
    parents: np.ndarray
    offsets: np.ndarray
    end_sites: dict[int, np.ndarray]
    channels: list[list[str]]
    frame_time: float
    rotations: np.ndarray
    translations: np.ndarray

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def num_frames(self) -> int:
        return int(self.rotations.shape[0])

    def index(self, name: str) -> int:
        return self.names.index(name)

    def world_positions(self) -> np.ndarray:
        """World joint positions ``(F, J, 3)`` in file units and axes."""
        pos, _ = self.world_transforms()
        return pos

    def world_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """World joint positions ``(F, J, 3)`` and rotations ``(F, J, 4)``."""
        # translations vary per frame where joints have position channels, so FK adds them directly
        F, J = self.rotations.shape[:2]
        glob = global_rotations(self.rotations, self.parents)
        pos = np.empty((F, J, 3))
        for j, p in enumerate(self.parents):
            pos[:, j] = self.translations[:, j] if p < 0 else pos[:, p] + qrot(glob[:, p], self.translations[:, j])
        return pos, glob


def _fail(path: str, msg: str) -> BvhError:
    return BvhError(f"{path}: {msg}")


def read_bvh(path: str | os.PathLike, max_seconds: float | None = None) -> BvhMotion:
    """Parse a BVH file; raise :class:`BvhError` (one line, naming the file) if it is malformed.

    The motion is read in blocks into arrays sized from the header, after the header's joints x
    frames are checked against ``MAX_JOINT_FRAMES``; ``max_seconds`` reads only the take's first
    seconds (a take longer than the limit can be imported in parts).
    """
    where = shown(path)
    try:
        regular_file(path, what="BVH file")
        with open(path, "rb") as fh:
            head = _read_header(fh, where)
            return _parse(head, fh, where, max_seconds)
    except BvhError:
        raise
    except Pgt2mError as exc:
        raise BvhError(str(exc)) from None
    except OSError as exc:
        raise _fail(where, f"cannot read ({exc.strerror or exc})") from None


def _read_header(fh: BinaryIO, where: str) -> str:
    """The text before ``MOTION`` (the stream is left just after it); a UTF-8 byte-order mark and
    bytes that are not UTF-8 (joint names from other code pages) are let through."""
    data = b""
    while (at := data.find(b"MOTION")) < 0:
        block = fh.read(_BLOCK)
        if not block or len(data) > MAX_HEADER_BYTES:
            raise _fail(where, "no MOTION section (truncated or not a BVH file)")
        data += block
    fh.seek(at + len(b"MOTION"))
    return data[:at].decode("utf-8", errors="replace").lstrip("\ufeff")


def _parse(head: str, fh: BinaryIO, where: str, max_seconds: float | None) -> BvhMotion:
    tokens = head.split()
    if not tokens or tokens[0] != "HIERARCHY":
        raise _fail(where, "does not start with HIERARCHY")

    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    end_sites: dict[int, np.ndarray] = {}
    stack: list[int] = []
    i = 1
    pending_end = False

    def number(k: int) -> float:
        try:
            value = float(tokens[k])
        except (IndexError, ValueError):
            value = float("nan")
        if not np.isfinite(value):
            raise _fail(where, f"expected a finite number in the hierarchy near {' '.join(tokens[max(0, k - 3):k + 1])!r}")
        return value

    try:
        while i < len(tokens):
            tok = tokens[i]
            if tok in ("ROOT", "JOINT"):
                if tok == "ROOT" and names:
                    raise _fail(where, "more than one ROOT (only single-skeleton files are supported)")
                if len(names) >= MAX_JOINTS:
                    raise _fail(where, f"more than {MAX_JOINTS} joints (the limit)")
                names.append(tokens[i + 1])
                parents.append(stack[-1] if stack else -1)
                offsets.append([0.0, 0.0, 0.0])
                channels.append([])
                i += 2
            elif tok == "End":
                pending_end = True
                i += 2  # "End Site"
            elif tok == "{":
                stack.append(-2 if pending_end else len(names) - 1)
                i += 1
            elif tok == "}":
                if not stack:
                    raise _fail(where, "unbalanced braces in the hierarchy")
                stack.pop()
                pending_end = False
                i += 1
            elif tok == "OFFSET":
                off = [number(i + 1), number(i + 2), number(i + 3)]
                if pending_end:
                    end_sites[len(names) - 1] = np.array(off)
                else:
                    offsets[-1] = off
                i += 4
            elif tok == "CHANNELS":
                count = tokens[i + 1]
                if not (count.isascii() and count.isdigit()) or not 0 <= int(count) <= MAX_CHANNELS:  # "²".isdigit()
                    raise _fail(where, f"CHANNELS of joint {names[-1]!r} must be a count 0..{MAX_CHANNELS}, got {tokens[i + 1][:20]!r}")
                n = int(count)
                chans = tokens[i + 2 : i + 2 + n]
                bad = [c for c in chans if c not in _POSITION and c not in _ROTATION]
                if len(chans) != n or bad:
                    raise _fail(where, f"bad CHANNELS line for joint {names[-1]!r}: {chans}")
                channels[-1] = chans
                i += 2 + n
            else:
                raise _fail(where, f"unexpected token {tok!r} in the hierarchy")
    except IndexError:
        raise _fail(where, "hierarchy ends in the middle of a joint (truncated)") from None
    if stack:
        raise _fail(where, "unbalanced braces in the hierarchy (truncated)")
    if not names:
        raise _fail(where, "no joints in the hierarchy")
    # stack entries for joints are their index; End Site blocks push -2 and never parent a joint
    if any(p == -2 for p in parents):
        raise _fail(where, "a joint is declared inside an End Site")

    J = len(names)
    frames, frame_time = _motion_header(fh, where)
    frames = _frames_to_read(frames, frame_time, J, where, max_seconds)
    n_chan = sum(len(c) for c in channels)
    data = _motion_values(fh, frames, n_chan, where)

    offs = np.array(offsets, dtype=np.float64)
    rotations = np.zeros((frames, J, 4))
    rotations[..., 0] = 1.0
    translations = np.broadcast_to(offs, (frames, J, 3)).copy()
    col = 0
    for j, chans in enumerate(channels):
        rot_cols = [col + k for k, c in enumerate(chans) if c in _ROTATION]
        order = "".join(_ROTATION[c] for c in chans if c in _ROTATION)
        for k, c in enumerate(chans):
            if c in _POSITION:
                translations[:, j, _POSITION[c]] = data[:, col + k]
        if rot_cols:
            # fewer than three rotation channels: the missing axes rotate by zero
            angles = np.zeros((frames, 3))
            angles[:, : len(rot_cols)] = data[:, rot_cols]
            order += "".join(a for a in "XYZ" if a not in order)
            rotations[:, j] = quat_from_euler(angles, order[:3])
        col += len(chans)
    return BvhMotion(
        names=names,
        parents=np.array(parents, dtype=np.int32),
        offsets=offs,
        end_sites=end_sites,
        channels=channels,
        frame_time=frame_time,
        rotations=rotations,
        translations=translations,
    )


def _motion_header(fh: BinaryIO, where: str) -> tuple[int, float]:
    """``Frames: N`` and ``Frame Time: T``, the first two lines with text after MOTION."""
    lines: list[str] = []
    for _ in range(_HEADER_LINES):
        line = fh.readline(_LINE).decode("utf-8", "replace")
        if line.strip():
            lines.append(line)
        if not line or len(lines) == 2:
            break
    if len(lines) < 2:
        raise _fail(where, "MOTION section lacks 'Frames:' and 'Frame Time:' lines (truncated)")
    frames_line, time_line = lines[0].split(), lines[1].split()
    if len(frames_line) < 2 or frames_line[0] != "Frames:":
        raise _fail(where, f"expected 'Frames: N' after MOTION, found {lines[0].strip()[:40]!r}")
    if len(time_line) < 3 or time_line[:2] != ["Frame", "Time:"]:
        raise _fail(where, f"expected 'Frame Time: T' after Frames, found {lines[1].strip()[:40]!r}")
    try:
        frames = int(frames_line[1])
        frame_time = float(time_line[2])
    except ValueError:
        raise _fail(where, "Frames or Frame Time is not a number") from None
    if frames < 1:
        raise _fail(where, f"no frames (Frames: {frames})")
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise _fail(where, f"Frame Time must be a positive number of seconds, got {time_line[2][:20]}")
    return frames, frame_time


def _frames_to_read(frames: int, frame_time: float, joints: int, where: str, max_seconds: float | None) -> int:
    """The frames to read: all, or those of the first ``max_seconds``; checked against the limits
    before anything is allocated for them, the joint-frame cap naming what to do about a longer take."""
    if max_seconds is not None:
        frames = max(1, min(frames, round(max_seconds / frame_time)))
    try:
        check_frames(frames, 1.0 / frame_time, where)
    except LimitError as exc:
        raise LimitError(f"{exc}: {LONGER_TAKE}") from None
    if frames * joints > MAX_JOINT_FRAMES:
        fit = MAX_JOINT_FRAMES // joints
        raise LimitError(f"{where}: {frames} frames of {joints} joints is {frames * joints:,} joint-frames; the limit is "
                         f"{MAX_JOINT_FRAMES:,} ({fit} frames, {fit * frame_time:.0f} s of this take): {LONGER_TAKE}")
    return frames


def _motion_values(fh: BinaryIO, frames: int, n_chan: int, where: str) -> np.ndarray:
    """``(frames, n_chan)`` finite numbers, parsed a block at a time (the whole text split into
    Python strings at once costs ~20 bytes a byte of file); values past them are ignored."""
    need = frames * n_chan
    flat = np.empty(need)
    got, carry = 0, b""
    while got < need:
        block = fh.read(_BLOCK)
        text, carry = _whole_tokens(carry + block, where) if block else (carry, b"")
        try:
            values = np.array(text.split(), dtype=np.float64)
        except ValueError:
            raise _fail(where, "motion data contains something that is not a number") from None
        take = min(values.size, need - got)
        flat[got:got + take] = values[:take]
        got += take
        if not block:
            break
    if got < need:
        raise _fail(where, f"truncated: header says {frames} frames of {n_chan} channels, "
                           f"found {got // n_chan if n_chan else 0} whole frames")
    if not np.all(np.isfinite(flat)):
        raise _fail(where, "motion data contains NaN or infinite values")
    return flat.reshape(frames, n_chan)


def _whole_tokens(data: bytes, where: str) -> tuple[bytes, bytes]:
    """``data`` cut after its last whitespace: the whole tokens, and the start of the next one."""
    cut = max(data.rfind(c) for c in (b" ", b"\n", b"\t", b"\r"))
    if cut < 0 and len(data) > _LINE:
        raise _fail(where, f"motion data holds a value over {_LINE} characters long")
    return data[:cut + 1], data[cut + 1:]
