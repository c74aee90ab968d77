"""Keyed poses a generated motion must pass through: the start pose of a continued clip (with
the pose just before it, for its velocity), an animator's keys (in-betweening), the frames kept
when one sub-action is regenerated.

A key fixes, at one frame, the body pose (local rotations) and/or the root position; with both,
also the heading. ``--keys FILE.npz`` holds ``rotations (K, 22, 4)`` and/or ``root_translation
(K, 3)`` as in a clip file (``docs/clip-format.md``) and either ``times (K,)`` in seconds or ``frames
(K,)`` with ``fps``. Keys land on the nearest frame of the 20 fps generation grid.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

import numpy as np

from ..motion.clip import GENERATED_FPS, MotionClip, load_clip
from ..motion.clip_ops import facing_angle
from .trajectory import ConstraintError, RootKey
from ..motion.features import encode
from ..motion.kinematics import forward_kinematics
from ..errors import Pgt2mError
from ..limits import MAX_EXTENT_M, MAX_SECONDS, npz_arrays, npz_members, real_dtype, shown
from ..motion.rotations import qnormalize, qslerp
from ..motion.skeleton import NUM_JOINTS, PARENTS, REST_OFFSETS

MAX_KEYS = 10_000
# Beyond these a pair of keys asks for the impossible (a sprint is ~10 m/s; a fast punch's
# joints ~10 m/s): it is still generated, with a warning naming the frames.
MAX_ROOT_SPEED = 8.0  # m/s
MAX_JOINT_SPEED = 12.0  # m/s, mean over the joints, relative to the root


@dataclass(frozen=True)
class Key:
    """At ``frame`` (20 fps): ``rotations (22, 4)`` (the pelvis's global) and/or the pelvis's
    world position ``root (3,)``; None leaves that part free."""

    frame: int
    rotations: np.ndarray | None = None
    root: np.ndarray | None = None


def _as_clip(keys: list[Key]) -> MotionClip:
    """The keys' poses as the frames of one clip (free parts: rest rotations, rest pelvis)."""
    rot = np.array([k.rotations if k.rotations is not None else np.tile([1.0, 0, 0, 0], (NUM_JOINTS, 1)) for k in keys])
    root = np.array([k.root if k.root is not None else REST_OFFSETS[0] for k in keys], np.float64)
    return MotionClip(rotations=rot, root_translation=root, fps=GENERATED_FPS)


def key_features(keys: list[Key]) -> np.ndarray:
    """Feature vectors ``(K, 140)`` of the keys' poses as the model sees them (root height,
    rotations with the heading removed; their velocity columns mean nothing)."""
    return encode(_as_clip(keys)) if keys else np.zeros((0, 140), np.float32)


def root_keys(keys: list[Key]) -> list[RootKey]:
    """The keys that fix the root: position, and heading where the pose is keyed too."""
    placed = [k for k in keys if k.root is not None]
    if not placed:
        return []
    heading = facing_angle(_as_clip(placed).positions())
    return [RootKey(k.frame, np.asarray(k.root[:2], np.float64), float(h) if k.rotations is not None else None)
            for k, h in zip(placed, heading)]


def key_from_clip(clip: MotionClip, frame: int, at: int = 0) -> Key:
    """The pose and position of ``clip`` at ``frame`` as a key at frame ``at``."""
    if not -clip.num_frames <= frame < clip.num_frames:
        raise ConstraintError(f"frame {frame} is outside the clip's {clip.num_frames} frames")
    return Key(at, clip.rotations[frame].astype(np.float64), clip.root_translation[frame].astype(np.float64))


def keys_outside(clip: MotionClip, span: tuple[int, int]) -> list[Key]:
    """Every frame of a 20 fps ``clip`` outside ``span = [start, stop)`` as a key: regenerating
    that span keeps the rest of the motion as it is."""
    a, b = span
    return [key_from_clip(clip, f, f) for f in range(clip.num_frames) if not a <= f < b]


def start_from(clip: MotionClip, frame: int = -1) -> tuple[Key, Key | None]:
    """The start key of a new clip that continues ``clip`` from ``frame``, and ``clip``'s pose
    one generated frame (1/20 s) earlier, whose step to the start the new clip goes on at (None
    where ``clip`` has nothing that early)."""
    start = key_from_clip(clip, frame)
    t = frame % clip.num_frames - clip.fps / GENERATED_FPS  # in the clip's own frames
    if t < 0:
        return start, None
    i = int(np.floor(t))
    j, w = min(i + 1, clip.num_frames - 1), t - i
    rot = qslerp(clip.rotations[i], clip.rotations[j], w)
    root = clip.root_translation[i] * (1 - w) + clip.root_translation[j] * w
    return start, Key(-1, rot, root.astype(np.float64))


def start_pose(spec: str) -> tuple[Key, Key | None]:
    """``CLIP.npz[:FRAME]`` (default the last frame): :func:`start_from` that clip."""
    path, frame = spec, -1
    head, sep, tail = spec.rpartition(":")
    if sep and re.fullmatch(r"-?\d+", tail):
        path, frame = head, int(tail)
    try:
        return start_from(load_clip(path), frame)
    except ConstraintError as exc:
        raise ConstraintError(f"--start-pose {spec}: {exc}") from None


KEY_ARRAYS = ("rotations", "root_translation", "times", "frames", "fps")


def load_keys(path: str | os.PathLike) -> list[Key]:
    """Keys from an ``.npz`` (module docstring); one-line errors name the file, the array and the value."""
    where = shown(path)
    try:
        headers = npz_members(path, KEY_ARRAYS, "keys file")
        for name, (_, dtype) in headers.items():
            if not real_dtype(dtype):
                raise ConstraintError(f"{where}: '{name}' must hold real numbers, not {dtype}")
        arrays = {k: v.astype(np.float64) for k, v in npz_arrays(path, headers).items()}
    except ConstraintError:
        raise
    except Pgt2mError as exc:
        raise ConstraintError(str(exc)) from None
    rot, root = arrays.get("rotations"), arrays.get("root_translation")
    if rot is None and root is None:
        raise ConstraintError(f"{where}: a keys file needs 'rotations' (K, 22, 4) and/or 'root_translation' (K, 3)")
    times = _key_times(arrays, where)
    k = len(times)
    for name, arr, shape in (("rotations", rot, (k, NUM_JOINTS, 4)), ("root_translation", root, (k, 3))):
        if arr is not None and (arr.shape != shape or not np.all(np.isfinite(arr))):
            raise ConstraintError(f"{where}: '{name}' must be finite numbers of shape {shape}, got {arr.shape}")
    if root is not None and np.max(np.abs(root)) > MAX_EXTENT_M:
        raise ConstraintError(f"{where}: 'root_translation' reaches {np.max(np.abs(root)):g} m; keys lie within "
                              f"{MAX_EXTENT_M:g} m of the origin")
    if rot is not None:
        if np.any(np.linalg.norm(rot, axis=-1) < 1e-6):
            raise ConstraintError(f"{where}: 'rotations' holds a zero quaternion")
        rot = qnormalize(rot)
    frames = np.round(times * GENERATED_FPS).astype(int)
    if len(set(frames.tolist())) < k:
        raise ConstraintError(f"{where}: two keys fall on the same frame (keys are placed on a 0.05 s grid)")
    return [Key(int(f), None if rot is None else rot[i], None if root is None else root[i])
            for i, f in enumerate(frames)]


def _key_times(arrays: dict[str, np.ndarray], where: str) -> np.ndarray:
    """Seconds ``(K,)`` of the keys: ``times``, or ``frames`` over ``fps`` (one number)."""
    if "times" in arrays:
        times, name = arrays["times"], "times"
    elif "frames" in arrays:
        fps = arrays.get("fps", np.array(GENERATED_FPS))
        if fps.size != 1 or not (np.isfinite(fps.item()) and fps.item() > 0):
            raise ConstraintError(f"{where}: 'fps' must be one positive number, got {np.array2string(fps.ravel()[:3])} "
                                  f"of shape {fps.shape}")
        times, name = arrays["frames"] / fps.item(), "frames"
    else:
        raise ConstraintError(f"{where}: a keys file needs 'times' (K,) in seconds or 'frames' (K,) with 'fps'")
    k = times.shape[0] if times.ndim == 1 else -1
    if k < 1 or k > MAX_KEYS or not np.all(np.isfinite(times)):
        raise ConstraintError(f"{where}: 'times'/'frames' must be 1..{MAX_KEYS} finite numbers, got shape {times.shape}")
    far = np.abs(times) > MAX_SECONDS
    if np.any(far):
        raise ConstraintError(f"{where}: '{name}' puts a key at {times[far][0]:g} s; keys lie within 0..{MAX_SECONDS:g} s")
    return times


def check_keys(keys: list[Key], n_frames: int) -> None:
    """Every key inside the clip's ``n_frames``: else one line naming the key."""
    for key in keys:
        if not 0 <= key.frame < n_frames:
            raise ConstraintError(f"a key at {key.frame / GENERATED_FPS:g} s is outside the clip "
                                  f"(0..{(n_frames - 1) / GENERATED_FPS:g} s)")


def key_warnings(keys: list[Key]) -> list[str]:
    """One line per pair of consecutive keys too far apart for the time between them."""
    out = []
    ordered = sorted(keys, key=lambda k: k.frame)
    posed = [k for k in ordered if k.rotations is not None]
    # every keyed pose's joints at the origin, in one forward-kinematics pass
    local = dict(zip(map(id, posed), forward_kinematics(np.array([k.rotations for k in posed]), np.zeros((len(posed), 3)),
                                                        REST_OFFSETS, PARENTS)[0])) if posed else {}
    for a, b in zip(ordered, ordered[1:]):
        dt = (b.frame - a.frame) / GENERATED_FPS
        if a.root is not None and b.root is not None:
            dist = float(np.linalg.norm(np.asarray(b.root[:2]) - np.asarray(a.root[:2])))
            if dist / dt > MAX_ROOT_SPEED:
                out.append(f"keys at frames {a.frame} and {b.frame} are {dist:.2f} m apart in {dt:.2f} s "
                           f"({dist / dt:.0f} m/s): generated as well as possible")
                continue
        if a.rotations is not None and b.rotations is not None:
            move = float(np.linalg.norm(local[id(b)] - local[id(a)], axis=-1).mean())
            if move / dt > MAX_JOINT_SPEED:
                out.append(f"the poses keyed at frames {a.frame} and {b.frame} differ by {move:.2f} m per joint in "
                           f"{dt:.2f} s: generated as well as possible")
    return out

