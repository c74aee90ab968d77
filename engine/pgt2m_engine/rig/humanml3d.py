"""HumanML3D-format data: ``new_joints`` clips (T x 22 x 3, Y up, metres, 20 fps) and the
index and split files, so a user who owns the dataset can build a corpus from it.

Joints come in SMPL order, so no joint map is needed: positions are turned Z up and solved for
rotations by inverse kinematics.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from ..motion.clip import GENERATED_FPS  # HumanML3D's rate: the model generates at it
from ..errors import Pgt2mError
from ..limits import LONGER_TAKE, MAX_TEXT_BYTES, LimitError, check_frames, npy_header, read_text, real_dtype, shown
from .to_smpl import RetargetResult, measured_rest_offsets, retarget_positions, to_z_up
from ..motion.skeleton import NUM_JOINTS


class HumanML3DError(Pgt2mError, ValueError):
    """A HumanML3D file that is missing or malformed."""


def load_new_joints(path: str | os.PathLike, max_seconds: float | None = None) -> np.ndarray:
    """A ``new_joints`` file as Z-up positions ``(T, 22, 3)`` in metres (its first ``max_seconds``
    where given); shape, dtype and length are checked from the header before anything is read."""
    where = shown(path)
    try:
        shape, dtype = npy_header(path, "HumanML3D new_joints .npy")
        if len(shape) != 3 or shape[1:] != (NUM_JOINTS, 3) or shape[0] < 1:
            raise HumanML3DError(f"{where}: expected new_joints of shape (T, 22, 3), got {shape}")
        if not real_dtype(dtype):
            raise HumanML3DError(f"{where}: new_joints must hold real numbers, not {dtype}")
        frames = shape[0] if max_seconds is None else max(1, min(shape[0], round(max_seconds * GENERATED_FPS)))
        try:
            check_frames(frames, GENERATED_FPS, where)
        except LimitError as exc:
            raise HumanML3DError(f"{exc}: {LONGER_TAKE}") from None
        arr = np.load(path, mmap_mode="r", allow_pickle=False)[:frames].astype(np.float64)
    except HumanML3DError:
        raise
    except Pgt2mError as exc:
        raise HumanML3DError(str(exc)) from None
    except (OSError, ValueError) as exc:
        raise HumanML3DError(f"{where}: not a readable .npy array ({exc})") from None
    if not np.all(np.isfinite(arr)):
        raise HumanML3DError(f"{where}: contains NaN or infinite values")
    return to_z_up(arr, "Y")


def import_new_joints(path: str | os.PathLike, *, keep_proportions: bool = False, text: str = "",
                      max_seconds: float | None = None) -> RetargetResult:
    """Turn a ``new_joints`` file into a clip.

    By default onto the canonical skeleton (for a corpus); with ``keep_proportions`` onto a
    skeleton with the clip's own bone lengths, whose forward kinematics reproduce the file.
    """
    pos = load_new_joints(path, max_seconds)
    if keep_proportions:
        return retarget_positions(pos, GENERATED_FPS, rest_offsets=measured_rest_offsets(pos), text=text, scale=1.0, map_name="humanml3d")
    return retarget_positions(pos, GENERATED_FPS, text=text, map_name="humanml3d")


def read_index(root: str | os.PathLike) -> list[dict[str, str]]:
    """Rows of HumanML3D's ``index.csv`` (source_path, start_frame, end_frame, new_name)."""
    path = Path(root) / "index.csv"
    if not path.is_file():
        raise HumanML3DError(f"{path}: no such file (is this a HumanML3D folder?)")
    return list(csv.DictReader(io.StringIO(read_text(path, MAX_TEXT_BYTES, "HumanML3D index"), newline="")))


def read_split(root: str | os.PathLike, name: str) -> list[str]:
    """Clip ids in a split file (``train``, ``val``, ``test``, ``train_val``, ``all``)."""
    path = Path(root) / f"{name}.txt"
    if not path.is_file():
        raise HumanML3DError(f"{path}: no such split file")
    return [line.strip() for line in read_text(path, MAX_TEXT_BYTES, "split file").splitlines() if line.strip()]
