"""HumanML3D-format data: ``new_joints`` clips (T x 22 x 3, Y up, metres, 20 fps) and the
index and split files, so a user who owns the dataset can build a corpus from it.

Joints come in SMPL order, so no joint map is needed: positions are turned Z up and solved for
rotations by inverse kinematics.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from .errors import Pgt2mError
from .retarget import RetargetResult, measured_rest_offsets, retarget_positions, to_z_up
from .skeleton import NUM_JOINTS

HUMANML3D_FPS = 20.0


class HumanML3DError(Pgt2mError, ValueError):
    """A HumanML3D file that is missing or malformed."""


def load_new_joints(path: str | os.PathLike) -> np.ndarray:
    """A ``new_joints`` file as Z-up positions ``(T, 22, 3)`` in metres."""
    where = str(path)
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise HumanML3DError(f"{where}: not a readable .npy array ({exc})") from None
    if arr.ndim != 3 or arr.shape[1:] != (NUM_JOINTS, 3) or arr.shape[0] < 1:
        raise HumanML3DError(f"{where}: expected new_joints of shape (T, 22, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise HumanML3DError(f"{where}: contains NaN or infinite values")
    return to_z_up(arr.astype(np.float64), "Y")


def import_new_joints(path: str | os.PathLike, *, keep_proportions: bool = False, text: str = "") -> RetargetResult:
    """Turn a ``new_joints`` file into a clip.

    By default onto the canonical skeleton (for a corpus); with ``keep_proportions`` onto a
    skeleton with the clip's own bone lengths, whose forward kinematics reproduce the file.
    """
    pos = load_new_joints(path)
    if keep_proportions:
        return retarget_positions(pos, HUMANML3D_FPS, rest_offsets=measured_rest_offsets(pos), text=text, scale=1.0, map_name="humanml3d")
    return retarget_positions(pos, HUMANML3D_FPS, text=text, map_name="humanml3d")


def read_index(root: str | os.PathLike) -> list[dict[str, str]]:
    """Rows of HumanML3D's ``index.csv`` (source_path, start_frame, end_frame, new_name)."""
    path = Path(root) / "index.csv"
    if not path.is_file():
        raise HumanML3DError(f"{path}: no such file (is this a HumanML3D folder?)")
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def read_split(root: str | os.PathLike, name: str) -> list[str]:
    """Clip ids in a split file (``train``, ``val``, ``test``, ``train_val``, ``all``)."""
    path = Path(root) / f"{name}.txt"
    if not path.is_file():
        raise HumanML3DError(f"{path}: no such split file")
    return [line.strip() for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
