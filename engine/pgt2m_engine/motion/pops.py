"""Pops eased out of a motion: no joint's velocity may change faster than a captured body's does.

A pop is a joint whose velocity jumps from one frame to the next: a kick whose foot goes from
the floor to hip height in one frame, a guide pose the sampler reached too abruptly. Real
capture at 20 fps changes a joint's velocity by more than 4 m/s in one frame (80 m/s²) on 0.03 %
of its joint-frames (178 of 573,936 in the corpus's test clips), so above that the motion is eased:
the rotations of the joints that carry the popping joint (its ancestors below the pelvis; the
pelvis and the root translation where the pelvis itself pops) are averaged over a few frames
either side, blended in around the pop and out again, with a wider average each round until
no joint is over the limit. Everything else is left exactly as it was.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .clip import MotionClip
from .frames import moving_average, ramp_max
from .kinematics import forward_kinematics, velocity_changes
from .rotations import qcontinuous
from .skeleton import NUM_JOINTS, PARENTS

POP_ACCELERATION = 80.0  # m/s^2: a velocity change of 4 m/s in one frame at 20 fps
HALF_WIDTHS = (2, 3, 4, 6)  # frames either side averaged, one round each


def eased_rotations(q: np.ndarray, weight: np.ndarray, half: int) -> np.ndarray:
    """Quaternions ``q (F, K, 4)`` blended by ``weight (F, K, 1)`` (or broadcastable) towards
    their average over ``half`` frames either side, kept in one hemisphere over time so that
    ``q`` and ``-q`` (one rotation) do not cancel out."""
    q = qcontinuous(q)
    avg = moving_average(q, half)
    mixed = (1 - weight) * q + weight * avg / np.linalg.norm(avg, axis=-1, keepdims=True)
    return mixed / np.linalg.norm(mixed, axis=-1, keepdims=True)


def _carriers() -> np.ndarray:
    """``(J, J)`` bool: ``[j, k]`` when joint ``k``'s rotation moves joint ``j`` and is eased for
    a pop of ``j``: its ancestors, the pelvis only for the pelvis itself."""
    out = np.zeros((NUM_JOINTS, NUM_JOINTS), bool)
    for j in range(NUM_JOINTS):
        k = PARENTS[j]
        while k > 0:
            out[j, k] = True
            k = PARENTS[k]
    out[0, 0] = True
    return out


_CARRIERS = _carriers()


def pops(positions: np.ndarray, fps: float, limit: float = POP_ACCELERATION) -> np.ndarray:
    """``(F, J)`` bool: the frames where a joint of ``positions (F, J, 3)`` changes its velocity
    faster than ``limit`` m/s² (never the first or last frame, which have no change)."""
    over = velocity_changes(positions, fps) * fps > limit
    edge = np.zeros((1, positions.shape[1]), bool)
    return np.concatenate([edge, over, edge])


def ease_pops(clip: MotionClip, limit: float = POP_ACCELERATION) -> MotionClip:
    """The clip with its pops (:func:`pops`) eased out."""
    if clip.num_frames < 3:
        return clip
    rot, root = clip.rotations.copy(), clip.root_translation.copy()
    for half in HALF_WIDTHS:
        bad = pops(forward_kinematics(rot, root, clip.rest_offsets, PARENTS)[0], clip.fps, limit)
        if not bad.any():
            break
        eased = (bad[:, :, None] & _CARRIERS[None]).any(axis=1)  # (F, J): rotations to ease at each frame
        weight = ramp_max(eased.astype(np.float64), half + 1)  # (F, J): ramp_max runs along time, column by column
        joints = np.flatnonzero(weight.any(axis=0))
        rot[:, joints] = eased_rotations(rot[:, joints], weight[:, joints, None], half)
        if weight[:, 0].any():
            w = weight[:, :1]
            root = (1 - w) * root + w * moving_average(root, half)
    return replace(clip, rotations=rot, root_translation=root)
