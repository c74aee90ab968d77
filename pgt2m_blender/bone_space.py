"""SMPL <-> bone-space rotation conversion (numpy, no bpy); clips reach the scene's rate
through the engine's :func:`pgt2m_engine.motion.clip_ops.resample`.

Kept free of ``bpy`` so the math is testable anywhere and the Blender-facing code stays thin.
"""

from __future__ import annotations

import numpy as np

from pgt2m_engine.motion.rotations import qconj, qcontinuous, qmul, quat_from_matrix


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
