"""The guide-pose representation ``d_p``: a body pose that means the same whichever way it faces.

A pose is the 22 local joint rotations as 6D (Zhou et al. 2019: continuous, unlike quaternions
or Euler angles), with the heading (rotation about the vertical) removed from the pelvis, so a
pose of "kicks" taken from a clip facing north equals the same pose facing east.
``POSE_DIM = 22 * 6 = 132``.
"""

from __future__ import annotations

import numpy as np

from ..motion.kinematics import forward_kinematics
from ..motion.rotations import qconj, qmul, qrot, quat_between, quat_from_sixd, sixd_from_quat, yaw_quat
from ..motion.skeleton import ANKLE_SOLE_HEIGHT, FOOT_JOINTS, JOINT_INDEX, NUM_JOINTS, PARENTS, REST_OFFSETS, SOLE_HEIGHT

POSE_DIM = NUM_JOINTS * 6


def heading_of(root_rotation: np.ndarray) -> np.ndarray:
    """Heading angle (rad) of pelvis rotations ``(..., 4)``: the direction the rest pose's
    forward (-Y) is turned to, in the ground plane; ``-pi/2`` faces -Y."""
    fwd = qrot(root_rotation, np.broadcast_to(np.array([0.0, -1.0, 0.0]), root_rotation.shape[:-1] + (3,)))
    return np.arctan2(fwd[..., 1], fwd[..., 0])


def face_forward(rotations: np.ndarray) -> np.ndarray:
    """Local rotations ``(..., 22, 4)`` with the pelvis turned to face -Y."""
    out = np.array(rotations, dtype=np.float64)
    out[..., 0, :] = qmul(yaw_quat(-np.pi / 2 - heading_of(out[..., 0, :])), out[..., 0, :])
    return out


def encode_pose(rotations: np.ndarray) -> np.ndarray:
    """Local rotations ``(..., 22, 4)`` -> poses ``(..., 132)`` (heading removed)."""
    r = face_forward(rotations)
    return sixd_from_quat(r).reshape(r.shape[:-2] + (POSE_DIM,)).astype(np.float32)


def decode_pose(pose: np.ndarray) -> np.ndarray:
    """Poses ``(..., 132)`` -> local rotations ``(..., 22, 4)`` facing -Y."""
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape[-1] != POSE_DIM:
        raise ValueError(f"a pose has {POSE_DIM} values, got shape {pose.shape}")
    return quat_from_sixd(pose.reshape(pose.shape[:-1] + (NUM_JOINTS, 6)))


def pose_positions(pose: np.ndarray) -> np.ndarray:
    """World joint positions ``(22, 3)`` of one pose at the origin, its lowest sole on z = 0."""
    rot = decode_pose(pose)[None]
    pos, _ = forward_kinematics(rot, np.array([[0.0, 0.0, REST_OFFSETS[0, 2]]]), REST_OFFSETS, PARENTS)
    soles = pos[0, FOOT_JOINTS, 2] - SOLE_HEIGHT
    pos[..., 2] -= soles.min()
    return pos[0]



_LEGS = tuple((JOINT_INDEX[f"{s}_hip"], JOINT_INDEX[f"{s}_knee"], JOINT_INDEX[f"{s}_ankle"]) for s in ("left", "right"))


def seated_on(pose: np.ndarray, pelvis_height: float) -> np.ndarray:
    """Seated pose ``(132,)`` with each shin turned at the knee so the ankle reaches the floor
    when the pelvis joint is ``pelvis_height`` (m) up, leaning forward as far as the shin must
    (straight down where it cannot reach); each foot keeps its world orientation. The corpus's
    only sitting is on playground equipment with the legs dangling, which on a chair leaves the
    feet hanging 0.3 m above the floor."""
    rot = decode_pose(pose)
    pos, glob = forward_kinematics(rot[None], np.zeros((1, 3)), REST_OFFSETS, PARENTS)
    pos, glob = pos[0], glob[0]
    for hip, knee, ankle in _LEGS:
        shin = pos[ankle] - pos[knee]
        length = float(np.linalg.norm(shin))
        drop = min(pelvis_height + pos[knee, 2] - pos[0, 2] - ANKLE_SOLE_HEIGHT, length)  # knee height over the ankle on the floor
        ahead = np.array([shin[0], shin[1], 0.0])
        ahead = ahead / np.linalg.norm(ahead) if np.linalg.norm(ahead) > 1e-3 else np.array([0.0, -1.0, 0.0])
        want = ahead * np.sqrt(max(length**2 - max(drop, 0.0) ** 2, 0.0)) - np.array([0.0, 0.0, max(drop, 0.0)])
        knee_world = qmul(quat_between(shin, want), glob[knee])
        rot[knee] = qmul(qconj(glob[hip]), knee_world)
        rot[ankle] = qmul(qconj(knee_world), glob[ankle])  # the foot keeps its world orientation
    return encode_pose(rot)
