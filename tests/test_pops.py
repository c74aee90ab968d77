"""Pop easing: a joint that changes velocity faster than captured bodies do is eased, the rest of
the motion is left exactly as it was."""

from __future__ import annotations

import numpy as np

from pgt2m_engine.motion.clip import MotionClip
from pgt2m_engine.motion.kinematics import velocity_changes
from pgt2m_engine.motion.pops import POP_ACCELERATION, ease_pops, pops
from pgt2m_engine.motion.rotations import quat_from_axis_angle
from pgt2m_engine.motion.skeleton import JOINT_INDEX, REST_OFFSETS

FPS = 20.0


def _clip(hip_angles: np.ndarray) -> MotionClip:
    """A standing body whose right hip flexes by ``hip_angles (F,)`` radians (a kick)."""
    F = len(hip_angles)
    rot = np.zeros((F, 22, 4))
    rot[..., 0] = 1.0
    rot[:, JOINT_INDEX["right_hip"]] = quat_from_axis_angle(np.outer(hip_angles, [1.0, 0.0, 0.0]))
    root = np.tile([0.0, 0.0, 0.95], (F, 1))
    return MotionClip(rotations=rot, root_translation=root, rest_offsets=REST_OFFSETS.copy(), fps=FPS)


def test_a_kick_that_snaps_up_in_one_frame_is_eased_under_the_limit():
    angles = np.zeros(60)
    angles[30:38] = [0.75, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 0.75]  # the leg up to level in two frames, held, down in two
    clip = _clip(angles)
    assert velocity_changes(clip.positions(), FPS).max() * FPS > 3 * POP_ACCELERATION
    eased = ease_pops(clip)
    after = velocity_changes(eased.positions(), FPS) * FPS
    assert after.max() <= POP_ACCELERATION * 1.05
    # the kick is still a kick: the foot still rises most of the way
    foot = JOINT_INDEX["right_foot"]
    assert eased.positions()[:, foot, 2].max() > 0.8 * clip.positions()[:, foot, 2].max()
    # the other leg and the upper body were never touched
    untouched = [j for j in range(22) if j != JOINT_INDEX["right_hip"]]
    assert np.array_equal(eased.rotations[:, untouched], clip.rotations[:, untouched])
    assert np.array_equal(eased.root_translation, clip.root_translation)


def test_smooth_motion_is_left_exactly_as_it_was():
    t = np.arange(80) / FPS
    clip = _clip(0.6 * np.sin(2 * np.pi * 0.8 * t))  # a slow leg swing
    assert not pops(clip.positions(), FPS).any()
    eased = ease_pops(clip)
    assert np.array_equal(eased.rotations, clip.rotations) and np.array_equal(eased.root_translation, clip.root_translation)
