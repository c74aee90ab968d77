"""clip_ops.resample, the one resampler: generated clips to their --fps, BVH imports to 20 fps,
clips to the Blender scene's rate at bake time."""

from __future__ import annotations

import numpy as np
import pytest

from pgt2m_engine.motion.clip_ops import resample, resampled_frame_count
from pgt2m_engine.motion.rotations import qnormalize, quat_from_axis_angle
from pgt2m_engine.motion.skeleton import NUM_JOINTS


@pytest.mark.parametrize("frames,dst,expected", [(61, 20, 61), (61, 24, 73), (61, 30, 91), (120, 30, 179), (1, 60, 1),
                                                 (200, 29.97, 299), (61, 60, 181), (121, 25, 151)])
def test_frame_counts_never_pass_the_clip(frames, dst, expected):
    n = resampled_frame_count(frames, 20.0, dst)
    assert n == expected and (n - 1) / dst <= (frames - 1) / 20.0 + 1e-9
    rot, root = resample(np.tile([1.0, 0, 0, 0], (frames, NUM_JOINTS, 1)), np.zeros((frames, 3)), 20.0, dst)
    assert len(rot) == len(root) == n


@pytest.mark.parametrize("frames,src,dst", [(0, 20, 30), (10, 0, 30), (10, 20, -1), (10, 20, float("nan"))])
def test_impossible_rates_are_one_line_errors(frames, src, dst):
    with pytest.raises(ValueError, match="cannot resample"):
        resampled_frame_count(frames, src, dst)


def _motion(frames: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return qnormalize(quat_from_axis_angle(rng.normal(0, 0.5, (frames, NUM_JOINTS, 3)))), rng.normal(size=(frames, 3))


def test_resample_slerps_rotations_and_interpolates_the_root():
    rot, trans = _motion(3)
    same_rot, same_trans = resample(rot, trans, 20, 20)
    np.testing.assert_array_equal(same_rot, rot)
    np.testing.assert_array_equal(same_trans, trans)
    assert same_rot is not rot  # a copy, never the caller's array
    r, t = resample(rot, trans, 20, 40)  # every other key halfway between clip frames
    assert len(r) == 5
    np.testing.assert_allclose(t[1], (trans[0] + trans[1]) / 2)
    np.testing.assert_allclose(t[-1], trans[-1])  # the last frame is the clip's own, not extrapolated
    np.testing.assert_allclose(np.abs(np.sum(r[2] * rot[1], -1)), 1.0, atol=1e-9)
    # halfway: the same angle to both neighbours
    a = np.abs(np.sum(r[1] * rot[0], -1))
    b = np.abs(np.sum(r[1] * rot[1], -1))
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_a_single_frame_and_sign_flipped_quaternions():
    rot, trans = _motion(1)
    r, t = resample(rot, trans, 20, 60)
    np.testing.assert_array_equal(r, rot)
    rot, trans = _motion(4, seed=2)
    flipped = rot.copy()
    flipped[1::2] *= -1  # the same rotations: the resampled ones must be too
    r, _ = resample(rot, trans, 20, 30)
    f, _ = resample(flipped, trans, 20, 30)
    np.testing.assert_allclose(np.abs(np.sum(r * f, -1)), 1.0, atol=1e-9)


def test_downsampling_picks_source_frames_where_they_fall():
    rot, trans = _motion(61, seed=3)
    r, t = resample(rot, trans, 60, 20)
    assert len(r) == 21
    np.testing.assert_allclose(t, trans[::3], atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(r * rot[::3], -1)), 1.0, atol=1e-9)
