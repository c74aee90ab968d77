"""The add-on's bpy-free math: resampling and the SMPL <-> bone-space conversion (runs anywhere)."""

from __future__ import annotations

import numpy as np
import pytest

from pgt2m_engine.kinematics import global_rotations
from pgt2m_engine.rotations import matrix_from_quat, qmul, qnormalize, quat_from_axis_angle
from pgt2m_engine.skeleton import NUM_JOINTS, PARENTS

from pgt2m_blender.resample import resample, resampled_frame_count, smpl_from_pose_matrices, smpl_to_bone_space


@pytest.mark.parametrize("frames,dst,expected", [(61, 20, 61), (61, 24, 73), (61, 30, 91), (120, 30, 179), (1, 60, 1),
                                                 (200, 29.97, 299)])
def test_frame_counts_never_pass_the_clip(frames, dst, expected):
    n = resampled_frame_count(frames, 20.0, dst)
    assert n == expected and (n - 1) / dst <= (frames - 1) / 20.0 + 1e-9


def test_resample_slerps_rotations_and_interpolates_the_root():
    rng = np.random.default_rng(0)
    rot = qnormalize(quat_from_axis_angle(rng.normal(0, 0.5, (3, NUM_JOINTS, 3))))
    trans = rng.normal(size=(3, 3))
    same_rot, same_trans = resample(rot, trans, 20, 20)
    np.testing.assert_array_equal(same_rot, rot)
    r, t = resample(rot, trans, 20, 40)  # every other key halfway between clip frames
    assert len(r) == 5
    np.testing.assert_allclose(t[1], (trans[0] + trans[1]) / 2)
    np.testing.assert_allclose(np.abs(np.sum(r[2] * rot[1], -1)), 1.0, atol=1e-9)
    # Halfway: the same angle to both neighbours.
    a = np.abs(np.sum(r[1] * rot[0], -1))
    b = np.abs(np.sum(r[1] * rot[1], -1))
    np.testing.assert_allclose(a, b, atol=1e-9)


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
