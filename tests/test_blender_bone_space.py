"""The add-on's bpy-free math: the SMPL <-> bone-space conversion (runs anywhere)."""

from __future__ import annotations

import numpy as np

from pgt2m_engine.motion.kinematics import global_rotations
from pgt2m_engine.motion.rotations import matrix_from_quat, qmul, qnormalize, quat_from_axis_angle
from pgt2m_engine.motion.skeleton import NUM_JOINTS, PARENTS

from pgt2m_blender.bone_space import smpl_from_pose_matrices, smpl_to_bone_space


def test_bone_space_round_trip_for_any_bone_rest_frames():
    """Blender composes P_j = P_parent R_parent^-1 R_j B_j; what smpl_to_bone_space writes must
    give back the SMPL rotations when read from the pose matrices."""
    rng = np.random.default_rng(1)
    local = qnormalize(quat_from_axis_angle(rng.normal(0, 0.7, (4, NUM_JOINTS, 3))))
    rest = qnormalize(rng.normal(size=(NUM_JOINTS, 4)))  # arbitrary bone rolls and directions
    basis = smpl_to_bone_space(local, rest)
    pose = np.empty_like(basis)
    for j, p in enumerate(PARENTS):
        parent_frame = rest[j] if p < 0 else qmul(pose[:, p], qmul(rest[p] * [1, -1, -1, -1], rest[j]))
        pose[:, j] = qmul(parent_frame, basis[:, j])
    # World joint frames equal SMPL's global rotations...
    glob = global_rotations(local, PARENTS)
    np.testing.assert_allclose(matrix_from_quat(qmul(pose, rest * [1, -1, -1, -1])), matrix_from_quat(glob), atol=1e-9)
    # ...and reading the pose back gives the local rotations.
    for f in range(len(local)):
        back = smpl_from_pose_matrices(matrix_from_quat(pose[f]), matrix_from_quat(rest), PARENTS)
        np.testing.assert_allclose(np.abs(np.sum(back * local[f], -1)), 1.0, atol=1e-9)
