"""Operations on motions as arrays: resample, face -Y and stand on the ground, mirror, blend,
carry a continued motion's momentum.

Pure functions over ``rotations (F, 22, 4)`` and ``root_translation (F, 3)``; the clip
dataclass wraps them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .clip import MotionClip
from .kinematics import forward_kinematics
from .rotations import axis_angle_from_quat, qconj, qcontinuous, qmul, qrot, qslerp, quat_from_axis_angle, yaw_quat
from .skeleton import FOOT_JOINTS, JOINT_INDEX, MIRROR_INDEX, PARENTS, SOLE_HEIGHT

# Ground = this percentile of the per-frame lowest sole: robust to a few frames of foot noise.
GROUND_PERCENTILE = 2.0


def resampled_frame_count(num_frames: int, src_fps: float, dst_fps: float) -> int:
    """Frames at ``dst_fps`` covering ``num_frames`` frames at ``src_fps``: the last lands on or
    just before the source's last frame, never past it, so nothing is extrapolated."""
    if num_frames < 1 or not src_fps > 0 or not dst_fps > 0:
        raise ValueError(f"cannot resample {num_frames} frames from {src_fps} to {dst_fps} fps")
    # the epsilon keeps e.g. 119 * 30 / 20 = 178.5 and 60 * 24 / 20 = 72 from flooring one short;
    # rates are ratios of small integers, so a count short of a whole number is short by far more
    return int(np.floor((num_frames - 1) * dst_fps / src_fps + 1e-6)) + 1


def resample(rotations: np.ndarray, root: np.ndarray, src_fps: float, dst_fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Resample to ``dst_fps``: slerp for rotations, linear for the root. Keeps the duration.

    ``rotations (F, J, 4)``, ``root (F, 3)`` -> ``(G, J, 4)``, ``(G, 3)`` with
    ``G = resampled_frame_count(F, src_fps, dst_fps)``; frame ``g`` is at time ``g / dst_fps``.
    Equal rates (and a single frame) return copies.
    """
    F = rotations.shape[0]
    n = resampled_frame_count(F, src_fps, dst_fps)
    if F == 1 or abs(src_fps - dst_fps) < 1e-9:
        return rotations.copy(), root.copy()
    t = np.arange(n) * (src_fps / dst_fps)
    i0 = np.minimum(np.floor(t).astype(int), F - 2)
    w = t - i0
    rot = qcontinuous(rotations, axis=0)
    out_rot = qslerp(rot[i0], rot[i0 + 1], np.broadcast_to(w[:, None], (n, rotations.shape[1])))
    out_root = root[i0] + w[:, None] * (root[i0 + 1] - root[i0])
    return out_rot, out_root


def at_fps(clip: MotionClip, fps: float) -> MotionClip:
    """The clip resampled to ``fps``: slerp for rotations, linear for the root, as the bake does."""
    if abs(clip.fps - fps) < 1e-9:
        return clip
    rot, root = resample(clip.rotations, clip.root_translation, clip.fps, fps)
    return replace(clip, rotations=rot, root_translation=root, fps=fps)


def in_place(clip: MotionClip) -> MotionClip:
    """The clip with its ground-plane root motion removed (the pelvis stays above where it starts)
    and kept as ``root_motion (F, 2)``, metres from the start, for engines that apply root motion
    themselves."""
    root = clip.root_translation.copy()
    motion = root[:, :2] - root[:1, :2]
    root[:, :2] = root[:1, :2]
    return replace(clip, root_translation=root, root_motion=motion)


def close_cycle(clip: MotionClip, offset: np.ndarray) -> MotionClip:
    """A loop's clip with its first frame appended again, moved by the cycle's ground ``offset (2,)``
    (or ``(3,)``; its height is ignored): the last frame then runs into the next cycle's first, and
    the F-curve Cycles modifier (with offset on the root location) repeats it without a seam."""
    root = clip.root_translation[:1].copy()
    root[0, :2] += np.asarray(offset)[:2]
    return replace(clip, rotations=np.concatenate([clip.rotations, clip.rotations[:1]]),
                   root_translation=np.concatenate([clip.root_translation, root]))


def blend_towards(clip: MotionClip, other: MotionClip, weights: np.ndarray) -> MotionClip:
    """``clip`` moved towards ``other`` (same frames) by ``weights (F,)`` in 0..1 per frame:
    slerp for rotations, lerp for the root."""
    w = np.asarray(weights, np.float64)
    b = np.where(np.sum(clip.rotations * other.rotations, axis=-1, keepdims=True) < 0, -other.rotations, other.rotations)
    rot = qslerp(clip.rotations, b, np.broadcast_to(w[:, None], clip.rotations.shape[:2]))
    root = clip.root_translation * (1 - w[:, None]) + other.root_translation * w[:, None]
    return replace(clip, rotations=rot, root_translation=root)


def carry_momentum(clip: MotionClip, rotations_before: np.ndarray, root_before: np.ndarray, frames: int) -> MotionClip:
    """``clip``, which starts at the last pose of a motion it continues, leaving that pose at the
    velocity the motion arrived with: ``rotations_before (22, 4)`` and ``root_before (3,)`` are
    the pose one frame before the clip's first. Each joint's rotation and the root get an offset
    ``d * t * (1 - t / frames)^2`` at frame ``t`` (scaled to ``d`` at ``t = 1``), where ``d`` is
    the difference of the arriving and the clip's own velocity: zero at the first frame (the
    start pose stays exact), the arriving step to the second, and back to the clip with zero
    slope at ``frames``. Games call this inertialization; keying only the start pose keeps the
    position but not the velocity, and the body's fastest joint then jumps by up to 3.5 m/s in
    one frame."""
    t = np.arange(min(frames, clip.num_frames), dtype=np.float64)
    if len(t) < 2:
        return clip
    rot, root = clip.rotations.copy(), clip.root_translation.copy()
    # the rotation that turns the clip's second frame into the first moved on by the arriving step
    d = axis_angle_from_quat(qmul(qmul(rot[0], qconj(rotations_before)), qmul(rot[0], qconj(rot[1]))))
    shape = t * (1.0 - t / frames) ** 2 / (1.0 - 1.0 / frames) ** 2  # 1 at the second frame
    rot[: len(t)] = qmul(quat_from_axis_angle(d[None] * shape[:, None, None]), rot[: len(t)])
    root[: len(t)] += ((root[0] - root_before) - (root[1] - root[0]))[None] * shape[:, None]
    return replace(clip, rotations=rot, root_translation=root)


def facing_angle(positions: np.ndarray) -> np.ndarray:
    """Heading of the body in radians, ``(F, 22, 3)`` -> ``(F,)``: the angle of the forward
    direction in the ground plane (``-pi/2`` means facing -Y)."""
    left = (
        positions[:, JOINT_INDEX["left_hip"]] - positions[:, JOINT_INDEX["right_hip"]]
        + positions[:, JOINT_INDEX["left_shoulder"]] - positions[:, JOINT_INDEX["right_shoulder"]]
    )
    # forward = left x up, in the ground plane
    return np.arctan2(-left[:, 0], left[:, 1])


def ground_height(positions: np.ndarray) -> float:
    """Height of the ground under the soles of a motion ``(F, 22, 3)``."""
    soles = positions[:, FOOT_JOINTS, 2] - SOLE_HEIGHT
    return float(np.percentile(soles.min(axis=1), GROUND_PERCENTILE))


def face_and_ground(
    rotations: np.ndarray, root: np.ndarray, rest_offsets: np.ndarray, frame: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Turn and move a motion so that at ``frame`` the body stands at x = y = 0 facing -Y, with
    the soles on z = 0."""
    pos, _ = forward_kinematics(rotations[frame : frame + 1], root[frame : frame + 1], rest_offsets, PARENTS)
    yaw = yaw_quat(-np.pi / 2 - facing_angle(pos)[0])
    rot = rotations.copy()
    rot[:, 0] = qmul(yaw, rot[:, 0])
    new_root = qrot(yaw, root)
    new_root[:, :2] -= new_root[frame, :2]
    pos_all, _ = forward_kinematics(rot, new_root, rest_offsets, PARENTS)
    new_root[:, 2] -= ground_height(pos_all)
    return rot, new_root


def on_ground(clip: MotionClip) -> MotionClip:
    """The clip moved up or down so its soles stand on z = 0 (as every corpus clip does)."""
    root = clip.root_translation.copy()
    root[:, 2] -= ground_height(clip.positions())
    return replace(clip, root_translation=root)


def mirror(clip: MotionClip) -> MotionClip:
    """Left/right mirror image (x -> -x, left and right joints swapped).

    Reflecting a rotation through the x = 0 plane keeps ``w, x`` and negates ``y, z``; the
    canonical rest pose is symmetric, so swapped joints keep their offsets' mirror images.
    """
    rot = clip.rotations[:, MIRROR_INDEX] * np.array([1.0, 1.0, -1.0, -1.0])
    root = clip.root_translation * np.array([-1.0, 1.0, 1.0])
    rest = clip.rest_offsets[MIRROR_INDEX] * np.array([-1.0, 1.0, 1.0])
    return replace(clip, rotations=rot, root_translation=root, rest_offsets=rest)


def chain(clips: list[MotionClip], blend_frames: int) -> tuple[MotionClip, list[tuple[int, int]]]:
    """Play clips one after another with a blended transition.

    Each next clip is turned and moved so it starts where and how the previous one ends (same
    heading, same ground position); over ``blend_frames`` the end of one and the start of the
    next are cross-faded (slerp / lerp with a smoothstep weight). Returns the chained clip and
    each part's ``[start, stop)`` frame span in it (spans meet at the middle of each blend).
    """
    rot = clips[0].rotations
    root = clips[0].root_translation
    spans = [(0, clips[0].num_frames)]
    rest = clips[0].rest_offsets
    for nxt in clips[1:]:
        b = int(min(blend_frames, rot.shape[0] - 1, nxt.num_frames - 1))
        # align the next clip's first frame with the previous clip's frame where the blend starts
        anchor = rot.shape[0] - max(b, 1)
        pos_prev, _ = forward_kinematics(rot[anchor : anchor + 1], root[anchor : anchor + 1], rest, PARENTS)
        pos_next, _ = forward_kinematics(nxt.rotations[:1], nxt.root_translation[:1], rest, PARENTS)
        yaw = yaw_quat(facing_angle(pos_prev)[0] - facing_angle(pos_next)[0])
        n_rot = nxt.rotations.copy()
        n_rot[:, 0] = qmul(yaw, n_rot[:, 0])
        n_root = qrot(yaw, nxt.root_translation)
        n_root[:, :2] += root[anchor, :2] - n_root[0, :2]
        if b > 0:
            w = np.linspace(0.0, 1.0, b + 2)[1:-1]
            w = w * w * (3 - 2 * w)
            a_rot, n_head = rot[-b:], n_rot[:b]
            # keep the blended section continuous in quaternion sign
            n_head = np.where(np.sum(a_rot * n_head, axis=-1, keepdims=True) < 0, -n_head, n_head)
            mid_rot = qslerp(a_rot, n_head, np.broadcast_to(w[:, None], a_rot.shape[:2]))
            mid_root = root[-b:] * (1 - w[:, None]) + n_root[:b] * w[:, None]
            start = rot.shape[0] - b
            rot = np.concatenate([rot[:-b], mid_rot, n_rot[b:]])
            root = np.concatenate([root[:-b], mid_root, n_root[b:]])
        else:
            start = rot.shape[0]
            rot = np.concatenate([rot, n_rot])
            root = np.concatenate([root, n_root])
        prev_start, _ = spans[-1]
        cut = start + b // 2
        spans[-1] = (prev_start, cut)
        spans.append((cut, rot.shape[0]))
    out = replace(clips[0], rotations=qcontinuous(rot, axis=0), root_translation=root)
    return out, spans

