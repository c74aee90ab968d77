"""The motion clip: one in-memory dataclass and its ``.npz`` file (format ``pgt2m-motion/1``).

Every part of the product speaks this format (docs/clip-format.md). Files are read with
``allow_pickle=False`` and checked key by key, since users open files made by others.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import Pgt2mError
from .kinematics import forward_kinematics
from ..limits import MAX_FRAMES, LimitError, check_frames, npz_arrays, npz_members, real_dtype, shown
from .rotations import qnormalize
from .skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS, REST_OFFSETS

FORMAT_ID = "pgt2m-motion/1"
GENERATED_FPS = 20.0  # the model's frame rate, HumanML3D's: every rate in the engine that means "generated" is this
FK_TOLERANCE = 1e-4


class ClipError(Pgt2mError, ValueError):
    """A clip file or clip value that breaks the format; the message names the problem."""


@dataclass
class MotionClip:
    """A motion on the canonical skeleton.

    Attributes:
        rotations: ``(F, 22, 4)`` local unit quaternions (w, x, y, z); the pelvis's is global.
        root_translation: ``(F, 3)`` world pelvis position, metres, Z up.
        fps: frames per second.
        rest_offsets: ``(22, 3)`` rest T-pose offsets (defaults to the canonical skeleton).
        text, sub_actions, guides, seed, model: provenance (see docs/clip-format.md).
        generation: how a generated clip was sampled (sampler, steps, guidance, pose strength,
            durations), stored as the JSON key ``generation``; empty for imported data.
        root_motion: ``(F, 2)`` the ground-plane root motion an in-place clip had removed
            (metres from its first frame), for engines that apply root motion; optional key
            ``root_motion`` of the file.
        extra: further arrays written to the file (names must not clash); the loader reads only
            the format's own keys, so they are not read back.
    """

    rotations: np.ndarray
    root_translation: np.ndarray
    fps: float
    rest_offsets: np.ndarray = field(default_factory=lambda: REST_OFFSETS.copy())
    text: str = ""
    sub_actions: list[str] = field(default_factory=list)
    guides: list[dict] = field(default_factory=list)
    seed: int = -1
    model: str = ""
    generation: dict = field(default_factory=dict)
    root_motion: np.ndarray | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.rotations = qnormalize(np.asarray(self.rotations, dtype=np.float64))
        self.root_translation = np.asarray(self.root_translation, dtype=np.float64)
        self.rest_offsets = np.asarray(self.rest_offsets, dtype=np.float64)
        self.fps = float(self.fps)
        _check_shapes(self.rotations, self.root_translation, self.rest_offsets, "clip")

    @property
    def num_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def seconds(self) -> float:
        return self.num_frames / self.fps

    def positions(self) -> np.ndarray:
        """World joint positions ``(F, 22, 3)`` by forward kinematics."""
        return forward_kinematics(self.rotations, self.root_translation, self.rest_offsets, PARENTS)[0]

    def slice(self, start: int, stop: int) -> "MotionClip":
        """Frames ``[start, stop)`` as a new clip with the same provenance."""
        motion = None if self.root_motion is None else self.root_motion[start:stop]
        return replace(self, rotations=self.rotations[start:stop], root_translation=self.root_translation[start:stop],
                       root_motion=motion)


def _check_shapes(rot: np.ndarray, trans: np.ndarray, rest: np.ndarray, where: str) -> None:
    if rot.ndim != 3 or rot.shape[1:] != (NUM_JOINTS, 4):
        raise ClipError(f"{where}: 'rotations' must have shape (F, {NUM_JOINTS}, 4), got {rot.shape}")
    if rot.shape[0] < 1:
        raise ClipError(f"{where}: the clip has no frames")
    if trans.shape != (rot.shape[0], 3):
        raise ClipError(f"{where}: 'root_translation' must have shape ({rot.shape[0]}, 3), got {trans.shape}")
    if rest.shape != (NUM_JOINTS, 3):
        raise ClipError(f"{where}: 'rest_offsets' must have shape ({NUM_JOINTS}, 3), got {rest.shape}")
    for name, arr in (("rotations", rot), ("root_translation", trans), ("rest_offsets", rest)):
        if not np.all(np.isfinite(arr)):
            raise ClipError(f"{where}: '{name}' contains NaN or infinite values")


_REQUIRED = ("format", "fps", "joint_names", "parents", "rest_offsets", "rotations", "root_translation", "positions")
_STANDARD = _REQUIRED + ("text", "sub_actions", "guides", "seed", "model", "generation", "root_motion")


def save_clip(clip: MotionClip, path: str | os.PathLike) -> Path:
    """Write ``clip`` to ``path`` (``.npz``) atomically and return the path."""
    path = Path(path)
    clash = set(clip.extra) & set(_STANDARD)
    if clash:
        raise ClipError(f"extra arrays clash with standard keys: {sorted(clash)}")
    arrays = {
        "format": np.array(FORMAT_ID),
        "fps": np.array(clip.fps, dtype=np.float64),
        "joint_names": np.array(JOINT_NAMES),
        "parents": PARENTS.astype(np.int32),
        "rest_offsets": clip.rest_offsets.astype(np.float32),
        "rotations": clip.rotations.astype(np.float32),
        "root_translation": clip.root_translation.astype(np.float32),
        "positions": clip.positions().astype(np.float32),
        "text": np.array(clip.text),
        "sub_actions": np.array(list(clip.sub_actions), dtype=str).reshape(-1),
        "guides": np.array(json.dumps(clip.guides)),
        "seed": np.array(int(clip.seed), dtype=np.int64),
        "model": np.array(clip.model),
        "generation": np.array(json.dumps(clip.generation)),
        **{k: np.asarray(v) for k, v in clip.extra.items()},
    }
    if clip.root_motion is not None:
        arrays["root_motion"] = np.asarray(clip.root_motion, np.float32)
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
    return path


def load_clip(path: str | os.PathLike) -> MotionClip:
    """Read and validate a clip file; raise :class:`ClipError` naming the file and the problem."""
    path = Path(path)
    where = shown(path)
    try:
        headers = npz_members(path, _STANDARD, "clip file")  # sizes from the headers, before loading anything
    except Pgt2mError as exc:
        raise ClipError(str(exc)) from None
    missing = [k for k in _REQUIRED if k not in headers]
    if missing:
        raise ClipError(f"{where}: missing keys {missing}")
    _check_headers(headers, where)
    try:
        data = npz_arrays(path, headers)  # only the keys the format defines
    except Pgt2mError as exc:
        raise ClipError(str(exc)) from None
    try:
        return _clip_from_arrays(data, where)
    except (TypeError, ValueError, OverflowError) as exc:
        if isinstance(exc, ClipError):
            raise
        raise ClipError(f"{where}: a key has the wrong type ({exc.__class__.__name__}: {exc})") from None


_NUMERIC = ("fps", "parents", "rest_offsets", "rotations", "root_translation", "positions", "seed", "root_motion")


def _check_headers(headers: dict[str, tuple[tuple[int, ...], np.dtype]], where: str) -> None:
    """Real numbers where the format has numbers, and a frame count within the limits, known from
    the array headers alone."""
    for key in _NUMERIC:
        if key in headers and not real_dtype(headers[key][1]):
            raise ClipError(f"{where}: '{key}' must hold real numbers, not {headers[key][1]}")
    frames = headers["rotations"][0][0] if len(headers["rotations"][0]) == 3 else 0
    if frames > MAX_FRAMES:
        raise ClipError(f"{where}: {frames} frames; the limit is {MAX_FRAMES} frames")


def _clip_from_arrays(data: dict[str, np.ndarray], where: str) -> MotionClip:
    if str(data["format"]) != FORMAT_ID:
        raise ClipError(f"{where}: format is {str(data['format'])!r}, expected {FORMAT_ID!r}")
    if tuple(str(n) for n in data["joint_names"]) != JOINT_NAMES:
        raise ClipError(f"{where}: 'joint_names' are not the SMPL-22 names of docs/skeleton.md")
    if not np.array_equal(data["parents"], PARENTS):
        raise ClipError(f"{where}: 'parents' are not the SMPL-22 hierarchy")
    try:
        fps = float(data["fps"])
    except (TypeError, ValueError):
        raise ClipError(f"{where}: 'fps' is not a number") from None
    try:
        check_frames(len(data["rotations"]), fps, where)
    except LimitError as exc:
        raise ClipError(str(exc)) from None
    rot = data["rotations"].astype(np.float64)
    trans = data["root_translation"].astype(np.float64)
    rest = data["rest_offsets"].astype(np.float64)
    _check_shapes(rot, trans, rest, where)
    norms = np.linalg.norm(rot, axis=-1)
    if np.max(np.abs(norms - 1.0)) > 1e-3:
        raise ClipError(f"{where}: 'rotations' are not unit quaternions (norm off by {np.max(np.abs(norms - 1)):.3g})")
    pos = data["positions"]
    if pos.shape != rot.shape[:2] + (3,):
        raise ClipError(f"{where}: 'positions' must have shape {rot.shape[:2] + (3,)}, got {pos.shape}")
    if not np.all(np.isfinite(pos)):
        raise ClipError(f"{where}: 'positions' contains NaN or infinite values")
    guides = _json_key(data, "guides", list, where)
    generation = _json_key(data, "generation", dict, where)
    motion = data.get("root_motion")
    if motion is not None and (motion.shape != (len(rot), 2) or not np.all(np.isfinite(motion))):
        raise ClipError(f"{where}: 'root_motion' must be finite numbers of shape {(len(rot), 2)}, got {motion.shape}")
    clip = MotionClip(
        rotations=rot,
        root_translation=trans,
        fps=fps,
        rest_offsets=rest,
        text=str(data.get("text", "")),
        sub_actions=[str(s) for s in np.atleast_1d(data.get("sub_actions", np.array([], dtype=str)))],
        guides=guides,
        generation=generation,
        seed=int(data.get("seed", -1)),
        model=str(data.get("model", "")),
        root_motion=None if motion is None else motion.astype(np.float64),
    )
    err = np.max(np.abs(clip.positions() - pos)) if clip.num_frames else 0.0
    if err > FK_TOLERANCE * 10:  # stored float32 positions: allow rounding
        raise ClipError(f"{where}: 'positions' disagree with forward kinematics by {err:.4f} m")
    return clip


def _json_key(data: dict[str, np.ndarray], key: str, kind: type, where: str):
    """A JSON-valued key of a clip file (empty when absent or not of the expected kind)."""
    try:
        value = json.loads(str(data.get(key, "null")))
    except json.JSONDecodeError:
        raise ClipError(f"{where}: '{key}' is not valid JSON") from None
    return value if isinstance(value, kind) else kind()
