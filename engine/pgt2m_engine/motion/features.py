"""The motion feature vector the model learns from (per frame), and its normalisation.

Per frame, 140 numbers, facing-invariant so that a motion means the same whichever way the body
starts:

- ``[0]`` root height (m);
- ``[1:3]`` root ground velocity in the body's heading frame (m/frame; x = to the body's left,
  y = forward);
- ``[3]`` heading change (rad/frame);
- ``[4:136]`` 22 local rotations as 6D, the pelvis's with the heading removed;
- ``[136:140]`` foot contacts (left/right ankle, left/right toe) as 0/1.

The root trajectory is recovered by integrating velocities, so it is invariant to where the
clip starts and which way it faces.
"""

from __future__ import annotations

import numpy as np

from .clip import GENERATED_FPS, MotionClip
from .clip_ops import facing_angle
from .rotations import qmul, qrot, quat_from_sixd, sixd_from_quat, yaw_quat
from .skeleton import FOOT_JOINTS, NUM_JOINTS, SOLE_HEIGHT

FEATURE_DIM = 140
GROUND_VELOCITY = slice(1, 3)  # the root ground velocity
HEADING_CHANGE = 3  # the heading change
ROTATION_FEATURES = slice(4, 136)  # the 22 local rotations as 6D
CONTACT_FEATURES = slice(136, 140)  # the foot contacts
HEIGHT_AND_ROTATIONS = np.r_[0, 4:136]  # a pose placed at its height: root height and rotations
# a foot joint is in contact when its sole is this close to the ground and moving this slowly
CONTACT_HEIGHT = 0.05
CONTACT_SPEED = 0.01  # m/frame at 20 fps = 0.2 m/s


def foot_contacts(positions: np.ndarray) -> np.ndarray:
    """Contact flags ``(F, 4)`` of the ankle and toe joints from positions ``(F, 22, 3)``."""
    feet = positions[:, FOOT_JOINTS]
    speed = np.zeros(feet.shape[:2])
    speed[1:] = np.linalg.norm(feet[1:] - feet[:-1], axis=-1)
    speed[0] = speed[1] if len(speed) > 1 else 0.0
    low = feet[..., 2] - SOLE_HEIGHT < CONTACT_HEIGHT
    return (low & (speed < CONTACT_SPEED)).astype(np.float32)


def encode(clip: MotionClip) -> np.ndarray:
    """Feature vectors ``(F, 140)`` of a clip (the last frame repeats the velocities before it)."""
    pos = clip.positions()
    heading = np.unwrap(facing_angle(pos))
    F = clip.num_frames
    # heading frame: turn the world so the body faces -Y (canonical forward)
    to_local = yaw_quat(-np.pi / 2 - heading)
    vel = np.zeros((F, 3))
    vel[:-1] = clip.root_translation[1:] - clip.root_translation[:-1]
    if F > 1:
        vel[-1] = vel[-2]
    local_vel = qrot(to_local, vel)
    # canonical forward is -Y and left is +X: store (left, forward)
    ground_vel = np.stack([local_vel[:, 0], -local_vel[:, 1]], axis=-1)
    dheading = np.zeros(F)
    dheading[:-1] = np.diff(heading)
    if F > 1:
        dheading[-1] = dheading[-2]
    rot = clip.rotations.copy()
    rot[:, 0] = qmul(to_local, rot[:, 0])
    feats = np.concatenate(
        [clip.root_translation[:, 2:3], ground_vel, dheading[:, None], sixd_from_quat(rot).reshape(F, -1), foot_contacts(pos)],
        axis=1,
    )
    return feats.astype(np.float32)


def decode(features: np.ndarray, fps: float = GENERATED_FPS, start_xy: np.ndarray | None = None, start_heading: float = -np.pi / 2) -> MotionClip:
    """A clip from feature vectors ``(F, 140)``: heading and ground path integrated from the
    velocities, starting at ``start_xy`` (default the origin) facing ``start_heading`` (default
    -Y, docs/clip-format.md)."""
    f = np.asarray(features, dtype=np.float64)
    F = f.shape[0]
    heading = start_heading + np.concatenate([[0.0], np.cumsum(f[:-1, 3])])
    to_world = yaw_quat(np.pi / 2 + heading)
    local_vel = np.stack([f[:, 1], -f[:, 2], np.zeros(F)], axis=-1)
    vel = qrot(to_world, local_vel)
    root = np.zeros((F, 3))
    root[1:, :2] = np.cumsum(vel[:-1, :2], axis=0)
    if start_xy is not None:
        root[:, :2] += start_xy
    root[:, 2] = f[:, 0]
    rot = quat_from_sixd(f[:, ROTATION_FEATURES].reshape(F, NUM_JOINTS, 6))
    rot[:, 0] = qmul(to_world, rot[:, 0])
    return MotionClip(rotations=rot, root_translation=root, fps=fps)
