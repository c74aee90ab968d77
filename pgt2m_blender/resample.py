"""Clip-rate to scene-rate resampling and SMPL <-> bone-space rotation conversion (numpy, no bpy).

Kept free of ``bpy`` so the math is testable anywhere and the Blender-facing code stays thin.
"""

from __future__ import annotations

import numpy as np

from pgt2m_engine.rotations import qconj, qcontinuous, qmul, qslerp, quat_from_matrix


def resampled_frame_count(num_frames: int, src_fps: float, dst_fps: float) -> int:
    """Keys needed at ``dst_fps`` to cover ``num_frames`` clip frames at ``src_fps``.

    The last key lands on or just before the clip's last frame, never past it, so nothing is
    extrapolated.
    """
    if num_frames < 1 or src_fps <= 0 or dst_fps <= 0:
        raise ValueError(f"cannot resample {num_frames} frames from {src_fps} to {dst_fps} fps")
    # The epsilon keeps e.g. 119 * 30 / 20 = 178.5 (exact) and 60 * 24 / 20 = 72 from flooring one short.
    return int(np.floor((num_frames - 1) * dst_fps / src_fps + 1e-9)) + 1


def resample(rotations: np.ndarray, translation: np.ndarray, src_fps: float, dst_fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Resample ``rotations (F, J, 4)`` with slerp and ``translation (F, 3)`` linearly.

    Returns ``(K, J, 4)`` and ``(K, 3)`` with ``K = resampled_frame_count(F, src_fps, dst_fps)``;
    key ``k`` is at time ``k / dst_fps``. Equal rates return copies of the input.
    """
    rotations = np.asarray(rotations, dtype=np.float64)
    translation = np.asarray(translation, dtype=np.float64)
    f = rotations.shape[0]
    k = resampled_frame_count(f, src_fps, dst_fps)
    if np.isclose(src_fps, dst_fps):
        return rotations.copy(), translation.copy()
    u = np.arange(k) * (src_fps / dst_fps)
    i0 = np.minimum(np.floor(u + 1e-9).astype(np.int64), f - 1)
    i1 = np.minimum(i0 + 1, f - 1)
    a = np.clip(u - i0, 0.0, 1.0)
    # qslerp broadcasts t against the quaternion's leading axes, so give it one t per joint.
    t = np.broadcast_to(a[:, None], (k, rotations.shape[1]))
    rot = qslerp(rotations[i0], rotations[i1], t)
    trans = translation[i0] * (1.0 - a)[:, None] + translation[i1] * a[:, None]
    return rot, trans


def smpl_to_bone_space(local: np.ndarray, bone_world_rest: np.ndarray) -> np.ndarray:
    """SMPL local rotations ``(F, J, 4)`` -> pose-bone ``rotation_quaternion`` values ``(F, J, 4)``.

    SMPL rotations act in joint frames aligned with the clip's world (here: armature space); a
    Blender pose bone's rotation acts in its own rest frame ``W`` (the bone's rest matrix). With
    ``P_j = P_parent R_parent^-1 R_j B_j`` (Blender) and ``G_j = G_parent q_j`` (SMPL), the bone
    follows the joint exactly when ``B_j = W_j^-1 q_j W_j`` for every bone. ``bone_world_rest``:
    ``(J, 4)`` quaternions of ``W``. The result is made sign-continuous over time, so F-curve
    interpolation between keys takes the short way.
    """
    w = np.asarray(bone_world_rest, dtype=np.float64)[None]
    return qcontinuous(qmul(qconj(w), qmul(local, w)), axis=0)


def smpl_from_pose_matrices(pose_rot: np.ndarray, rest_rot: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """SMPL local rotations ``(J, 4)`` of an evaluated armature pose.

    ``pose_rot``/``rest_rot``: ``(J, 3, 3)`` armature-space rotations of the pose bones and of
    their rest bones. The joint frame is ``G_j = P_j R_j^-1`` (the inverse of what
    :func:`smpl_to_bone_space` writes), and the local rotation is ``G_parent^-1 G_j``. Reading
    matrices rather than the rotation channels includes constraints and any rotation mode.
    """
    glob = np.asarray(pose_rot, dtype=np.float64) @ np.swapaxes(rest_rot, -1, -2)
    local = np.array(glob)
    for j, p in enumerate(parents):
        if p >= 0:
            local[j] = glob[p].T @ glob[j]
    return quat_from_matrix(local)
