"""Turn a motion file (BVH or HumanML3D ``new_joints``) into a canonical clip."""

from __future__ import annotations

import os
from pathlib import Path

from .bvh.reader import read_bvh
from .errors import Pgt2mError
from .humanml3d import import_new_joints
from .joint_map import find_map, load_map
from .retarget import RetargetResult, retarget_bvh


def import_motion(path: str | os.PathLike, map_path: str | os.PathLike | None = None, text: str = "") -> RetargetResult:
    """Import ``path`` onto the canonical skeleton at 20 fps.

    ``.bvh`` files go through a joint map (``map_path``, else the shipped map that fits);
    ``.npy`` files are HumanML3D ``new_joints``.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        motion = read_bvh(path)
        joint_map = load_map(map_path) if map_path else find_map(motion, str(path))
        return retarget_bvh(motion, joint_map, text=text)
    if suffix == ".npy":
        return import_new_joints(path, text=text)
    raise Pgt2mError(f"{path}: unsupported file type {suffix or '(none)'!r}; expected .bvh or HumanML3D new_joints .npy")
