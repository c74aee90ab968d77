"""Turn a motion file (BVH or HumanML3D ``new_joints``) into a canonical clip."""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

from .auto_map import AutoMap, auto_map_bvh
from .bvh.reader import BvhMotion, read_bvh
from ..motion.clip_ops import on_ground
from ..errors import Pgt2mError
from .humanml3d import import_new_joints
from .joint_map import JointMap, JointMapError, load_map, shipped_maps
from ..limits import shown
from .to_smpl import RetargetResult, retarget_bvh
from ..motion.support import grounded_start


@dataclass(frozen=True)
class ImportedMotion:
    """``retarget``: the clip and its errors; ``joint_map``: the map used (None for HumanML3D
    files); ``auto``: the inference behind it when no given or shipped map fitted."""

    retarget: RetargetResult
    joint_map: JointMap | None
    auto: AutoMap | None = None


def choose_map(motion: BvhMotion, where: str, map_path: str | os.PathLike | None = None) -> tuple[JointMap, AutoMap | None]:
    """The user's map, else the shipped map that fits, else one inferred from the skeleton."""
    if map_path:
        return load_map(map_path), None
    for shipped in shipped_maps():
        if shipped.matches(motion):
            return shipped, None
    try:
        auto = auto_map_bvh(motion, name=Path(where).stem)
    except JointMapError as exc:
        raise JointMapError(f"{where}: cannot map this skeleton automatically: {exc}; "
                            "pass a joint map with --map MAP.json (docs/joint-maps.md)") from None
    return auto.joint_map, auto


def import_motion(path: str | os.PathLike, map_path: str | os.PathLike | None = None, text: str = "",
                  max_seconds: float | None = None) -> ImportedMotion:
    """Import ``path`` (its first ``max_seconds`` where given) onto the canonical skeleton at 20 fps.

    ``.bvh`` files go through a joint map (:func:`choose_map`); ``.npy`` files are HumanML3D
    ``new_joints``.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        motion = read_bvh(path, max_seconds)
        joint_map, auto = choose_map(motion, str(path), map_path)
        try:
            result = retarget_bvh(motion, joint_map, text=text)
        except JointMapError as exc:  # a map that does not fit this skeleton: name the user's file
            raise JointMapError(f"{shown(map_path)}: {exc}" if map_path else str(exc)) from None
        return ImportedMotion(_on_floor(result), joint_map, auto)
    if suffix == ".npy":
        return ImportedMotion(_on_floor(import_new_joints(path, text=text, max_seconds=max_seconds)), None)
    raise Pgt2mError(f"{path}: unsupported file type {suffix or '(none)'!r}; expected .bvh or HumanML3D new_joints .npy")


def _on_floor(result: RetargetResult) -> RetargetResult:
    """The clip with its first frame on the floor: a take is grounded by its soles over all its
    frames, which can leave the first one floating (a skeleton without toes, a take that starts
    on a step); then moved as a whole so the soles' floor over the take stays at z = 0."""
    return replace(result, clip=on_ground(grounded_start(result.clip)))
