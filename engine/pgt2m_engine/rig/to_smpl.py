"""Retarget a source motion onto the canonical SMPL-22 skeleton.

Source joint positions (through a joint map) are scaled uniformly so the skeleton has the
canonical body's size, turned Z up, and solved for local rotations on the canonical rest pose
(:mod:`ik`). Rotations are then resampled to the target rate with slerp, and the clip is put at
the origin facing -Y with its soles on the ground.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bvh.reader import BvhMotion
from ..motion.clip import GENERATED_FPS, MotionClip
from ..motion.clip_ops import face_and_ground, resample
from ..motion.ik import MULTI_CHILD, solve_rotations
from ..motion.kinematics import children_of
from ..motion.rotations import frame_basis
from .joint_map import JointMap, mapped_positions
from ..motion.kinematics import forward_kinematics
from ..motion.skeleton import JOINT_INDEX, PARENTS, REST_OFFSETS

# (name, metres per unit) tried when reporting a file's unit
_UNITS = (("m", 1.0), ("dm", 0.1), ("cm", 0.01), ("mm", 0.001), ("inch", 0.0254), ("foot", 0.3048))


@dataclass(frozen=True)
class RetargetResult:
    """A retargeted clip and how well it follows its source.

    ``error_mean`` / ``error_max``: joint-position error in metres between the canonical
    skeleton's joints and the uniformly scaled source joints, over all frames and joints (what
    differing body proportions leave). ``bone_error_max``: the same against the source pose
    with canonical bone lengths (what the solver leaves; ~0).
    ``scale``: metres per source unit applied; ``unit``: the standard unit nearest to it
    (assuming an adult of the canonical size).
    """

    clip: MotionClip
    error_mean: float
    error_max: float
    bone_error_max: float
    scale: float
    unit: str
    map_name: str


def to_z_up(points: np.ndarray, up_axis: str) -> np.ndarray:
    """Points ``(..., 3)`` from a Y-up frame (x, y, z) to Z up (x, -z, y); Z-up input unchanged.

    A proper rotation (+90 degrees about X), so handedness and left/right are kept.
    """
    if up_axis == "Z":
        return points
    return np.stack([points[..., 0], -points[..., 2], points[..., 1]], axis=-1)


def bone_lengths(positions: np.ndarray) -> np.ndarray:
    """Median length of each canonical bone over a motion, ``(F, 22, 3)`` -> ``(22,)`` (0 for the root)."""
    lengths = np.zeros(len(PARENTS))
    for j, p in enumerate(PARENTS):
        if p >= 0:
            lengths[j] = np.median(np.linalg.norm(positions[:, j] - positions[:, p], axis=-1))
    return lengths


_LEG = [JOINT_INDEX[n] for n in ("left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle")]


def body_scale(positions: np.ndarray, rest_offsets: np.ndarray = REST_OFFSETS) -> float:
    """Uniform scale taking a skeleton ``(F, 22, 3)`` to the size of ``rest_offsets``.

    Measured on the legs (pelvis to ankles; bone lengths, so pose-independent): the root's
    path is scaled by the same factor, and only a leg-length match keeps the scaled stride
    equal to what the canonical legs can reach, i.e. feet that do not slide.
    """
    src = bone_lengths(positions)[_LEG].sum()
    return float(np.linalg.norm(rest_offsets[_LEG], axis=1).sum() / max(src, 1e-9))


def measured_rest_offsets(positions: np.ndarray) -> np.ndarray:
    """Rest offsets ``(22, 3)`` with a motion's own proportions, ``positions (F, 22, 3)`` in metres.

    One-child bones: canonical direction, measured length. The children of the two-child
    joints (pelvis, spine3) keep the measured layout they have in the frame the IK solver
    matches (across axis, then the up child), placed with the across axis along +X: then the
    solver can reproduce every joint of a rigid source skeleton exactly.
    """
    lengths = bone_lengths(positions)
    out = REST_OFFSETS / np.maximum(np.linalg.norm(REST_OFFSETS, axis=1, keepdims=True), 1e-12) * lengths[:, None]
    out[0] = REST_OFFSETS[0]
    rest_basis = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # columns X, Z, -Y
    kids = children_of(PARENTS)
    for joint, ((a, b), up) in MULTI_CHILD.items():
        j, ia, ib, iu = (JOINT_INDEX[n] for n in (joint, a, b, up))
        basis = frame_basis(positions[:, ia] - positions[:, ib], positions[:, iu] - positions[:, j])
        for c in kids[j]:
            local = np.einsum("fji,fj->fi", basis, positions[:, c] - positions[:, j])
            out[c] = rest_basis @ np.median(local, axis=0)
    return out


def rescale_bones(positions: np.ndarray, rest_offsets: np.ndarray = REST_OFFSETS) -> np.ndarray:
    """The same pose with canonical bone lengths: each bone keeps its direction, ``(F, 22, 3)``."""
    out = positions.copy()
    lengths = np.linalg.norm(rest_offsets, axis=1)
    for j, p in enumerate(PARENTS):
        if p >= 0:
            d = positions[:, j] - positions[:, p]
            out[:, j] = out[:, p] + d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12) * lengths[j]
    return out


def nearest_unit(metres_per_unit: float) -> str:
    """The standard unit within 30 % of ``metres_per_unit``, else e.g. ``"5.67 cm"`` (cgspeed's
    CMU files use such a unit)."""
    name, size = min(_UNITS, key=lambda u: abs(np.log(u[1] / metres_per_unit)))
    return name if abs(np.log(size / metres_per_unit)) < np.log(1.3) else f"{metres_per_unit * 100:.3g} cm"


def retarget_positions(
    positions: np.ndarray,
    fps: float,
    *,
    rest_offsets: np.ndarray = REST_OFFSETS,
    out_fps: float = GENERATED_FPS,
    text: str = "",
    map_name: str = "",
    scale: float | None = None,
) -> RetargetResult:
    """Retarget Z-up world positions ``(F, 22, 3)`` of the canonical joints onto a skeleton.

    ``scale`` (metres per unit) defaults to :func:`body_scale`; pass 1.0 for positions already
    in metres on a skeleton whose ``rest_offsets`` were measured from them.
    """
    scale = body_scale(positions, rest_offsets) if scale is None else scale
    target = positions * scale
    rot = solve_rotations(target, rest_offsets)
    root = target[:, 0]
    fk, _ = forward_kinematics(rot, root, rest_offsets, PARENTS)
    err = np.linalg.norm(fk - target, axis=-1)
    bone_err = np.linalg.norm(fk - rescale_bones(target, rest_offsets), axis=-1)
    rot, root = resample(rot, root, fps, out_fps)
    rot, root = face_and_ground(rot, root, rest_offsets)
    clip = MotionClip(rotations=rot, root_translation=root, fps=out_fps, rest_offsets=rest_offsets, text=text)
    return RetargetResult(
        clip, float(err.mean()), float(err.max()), float(bone_err.max()), scale, nearest_unit(scale), map_name
    )


def retarget_bvh(motion: BvhMotion, joint_map: JointMap, *, out_fps: float = GENERATED_FPS, text: str = "") -> RetargetResult:
    """Retarget a BVH motion through ``joint_map`` onto the canonical skeleton at ``out_fps``."""
    specs = joint_map.resolve(motion)
    positions = to_z_up(mapped_positions(motion, specs), joint_map.up_axis)
    return retarget_positions(positions, motion.fps, out_fps=out_fps, text=text, map_name=joint_map.name)
