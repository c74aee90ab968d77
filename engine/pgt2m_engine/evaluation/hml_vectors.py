"""HumanML3D's 263-dim motion feature vectors (Guo et al. 2022), from joint positions.

The text-to-motion evaluator of Guo et al. (R-precision, FID, diversity, MM-Dist) reads motion
as the ``new_joint_vecs`` of HumanML3D. This module computes them from joint positions the way
HumanML3D's ``motion_representation.ipynb`` (``process_file``) does, so a user who owns the
dataset and the evaluator weights can score our clips the standard way (normalise with the
evaluator's mean / std as for any HumanML3D motion).

Steps, as in HumanML3D:

1. Uniform skeleton: scale by the ratio of leg lengths (hip-knee-ankle of the right leg, first
   frame) to the target skeleton, solve bone-direction IK, run FK with the target offsets.
2. Put on the floor (lowest joint over the clip at y = 0), move the first frame's root XZ to
   the origin, rotate about Y so the first frame faces +Z.
3. Features per frame ``t < T-1`` (``T-1`` rows of 263), concatenated in this order:

   ========= ==== ========================================================================
   group     size meaning
   ========= ==== ========================================================================
   root      4    angular velocity about Y (arcsin of the relative root quaternion's y, i.e.
                  half the angle), root XZ velocity in the root frame, root height
   ric       63   joints 1..21 relative to the root's XZ, rotated into the root frame
   rot       126  continuous 6D (first two matrix columns) of the 21 non-root IK rotations
   local_vel 66   all 22 joint velocities in the root frame
   contacts  4    left foot (joints 7, 10), right foot (8, 11): squared step < 0.002 m^2
   ========= ==== ========================================================================

HumanML3D's quirks are kept, since the evaluator was trained on them: the root frame comes from
a forward direction smoothed by a Gaussian (sigma 20 frames, 'nearest' edges); the IK sets the
root rotation of frame 0 to identity and takes its hips in swapped order (left minus right hip
plus right minus left shoulder); every chain, the arms' included, starts from the root rotation;
the root velocity is rotated by the *next* frame's root rotation, joint velocities by the
current one's.

Only numpy: the engine's core has no other dependency (a 1-D Gaussian filter matching
``scipy.ndimage.gaussian_filter1d(mode='nearest', truncate=4.0)`` is written here).
"""

from __future__ import annotations

import numpy as np

from ..motion.clip import GENERATED_FPS, MotionClip
from ..motion.clip_ops import resample
from ..errors import Pgt2mError
from ..motion.kinematics import forward_kinematics
from ..rig.to_smpl import to_z_up
from ..motion.rotations import qconj, qmul, qrot, quat_between, sixd_from_quat
from ..motion.skeleton import NUM_JOINTS, PARENTS

HML263_DIM = 263

# Column ranges of the feature groups in a 263-dim vector.
FEATURE_GROUPS: dict[str, slice] = {
    "root": slice(0, 4),
    "ric": slice(4, 4 + 21 * 3),
    "rot": slice(67, 67 + 21 * 6),
    "local_vel": slice(193, 193 + 22 * 3),
    "contacts": slice(259, 263),
}

# t2m raw offsets (HumanML3D paramUtil.py): each joint's rest direction from its parent, Y up,
# facing +Z, left = +X. The IK rotates these onto the bones; the FK scales them by bone length.
RAW_OFFSETS = np.array([
    [0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0], [0, 1, 0], [0, -1, 0],
    [0, -1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [0, 1, 0], [1, 0, 0], [-1, 0, 0], [0, 0, 1],
    [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0],
], dtype=np.float64)

# t2m kinematic chain (paramUtil.py): right leg, left leg, spine to head, right arm, left arm.
# Its parent relation is SMPL's (docs/skeleton.md); the chain order matters for the arms' quirk.
KINEMATIC_CHAIN = ((0, 2, 5, 8, 11), (0, 1, 4, 7, 10), (0, 3, 6, 9, 12, 15), (9, 14, 17, 19, 21), (9, 13, 16, 18, 20))

# Bone lengths (m, joint -> parent; 0 for the root) of HumanML3D's target skeleton, the first
# frame of its clip 000021. That file is not shipped; these were measured on the six sample
# clips in ../shared/data/humanml3d-format/new_joints (already on the target skeleton): the
# mean of each clip's median length, which agree across the six within 1.4e-7 m and within a
# clip within 2e-6 m (float32 rounding).
TARGET_BONE_LENGTHS = np.array([
    0.0000000, 0.1030740, 0.1098834, 0.1315682, 0.3936233, 0.3901882, 0.1431902, 0.4324330,
    0.4256434, 0.0573647, 0.1433818, 0.1494191, 0.2193601, 0.1374868, 0.1433828, 0.1030392,
    0.1316140, 0.1229844, 0.2568399, 0.2630919, 0.2660118, 0.2698765,
])

_LEG = (5, 8)                   # right knee, right ankle: their bones give the scale ratio
_R_HIP, _L_HIP = 2, 1
_R_SHOULDER, _L_SHOULDER = 17, 16
_FEET_LEFT, _FEET_RIGHT = (7, 10), (8, 11)
CONTACT_THRESHOLD = 0.002       # squared per-frame displacement, m^2 (HumanML3D's feet_thre)
FORWARD_SIGMA = 20.0            # frames, Gaussian smoothing of the root's forward direction
_UP = np.array([0.0, 1.0, 0.0])
_FORWARD = np.array([0.0, 0.0, 1.0])

# Our Z-up frame -> HumanML3D's Y-up one: the inverse of the import turn (humanml3d.py uses
# retarget.to_z_up). Rows of this matrix are the images of the axes, so p_z = p_y @ M.
_Y_TO_Z = to_z_up(np.eye(3), "Y")


class HML263Error(Pgt2mError, ValueError):
    """Joint positions that cannot be turned into HumanML3D feature vectors."""


def to_humanml3d_frame(positions: np.ndarray) -> np.ndarray:
    """Points ``(..., 3)`` from our Z-up world frame to HumanML3D's Y-up one (x, y, z) -> (x, z, -y).

    Facing -Y in ours is facing +Z in HumanML3D; left stays +X.
    """
    return np.asarray(positions, dtype=np.float64) @ _Y_TO_Z.T


def gaussian_filter_nearest(x: np.ndarray, sigma: float, truncate: float = 4.0) -> np.ndarray:
    """1-D Gaussian smoothing along axis 0 with edge values repeated, ``(T, ...)`` -> ``(T, ...)``.

    Same kernel (radius ``int(truncate * sigma + 0.5)``, normalised) and edges as
    ``scipy.ndimage.gaussian_filter1d(x, sigma, axis=0, mode='nearest', truncate=truncate)``.
    """
    x = np.asarray(x, dtype=np.float64)
    radius = int(truncate * float(sigma) + 0.5)
    t = np.arange(-radius, radius + 1, dtype=np.float64)
    kernel = np.exp(-0.5 * (t / sigma) ** 2)
    kernel /= kernel.sum()
    padded = np.pad(x, [(radius, radius)] + [(0, 0)] * (x.ndim - 1), mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * radius + 1, axis=0)  # (T, ..., K)
    return windows @ kernel


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _forward_from_across(across: np.ndarray, smooth: bool = False) -> np.ndarray:
    """Unit forward directions ``(T, 3)`` in the ground plane from across-body vectors ``(T, 3)``.

    HumanML3D normalises ``across``, takes ``up x across`` and (optionally) smooths that before
    normalising it, so frames where the body leans keep less weight in the smoothing.
    """
    forward = np.cross(_UP, _unit(across))
    if smooth:
        forward = gaussian_filter_nearest(forward, FORWARD_SIGMA)
    return _unit(forward)


def _inverse_kinematics(joints: np.ndarray, smooth_forward: bool) -> np.ndarray:
    """HumanML3D's bone-direction IK: local quaternions ``(T, 22, 4)`` of joints ``(T, 22, 3)``.

    Joint ``j``'s rotation takes its raw offset onto its bone (parent -> j), relative to the
    rotation before it in its chain; the root's turns the body's forward onto +Z.
    """
    # the IK unpacks HumanML3D's face-joint list in another order than process_file: the hip
    # vector points left while the shoulder vector points right (kept: the data was made so)
    across = (joints[:, _L_HIP] - joints[:, _R_HIP]) + (joints[:, _R_SHOULDER] - joints[:, _L_SHOULDER])
    root = quat_between(_forward_from_across(across, smooth_forward), np.broadcast_to(_FORWARD, across.shape))
    root[0] = (1.0, 0.0, 0.0, 0.0)  # HumanML3D's IK fixes frame 0's root rotation to identity
    quats = np.zeros(joints.shape[:2] + (4,))
    quats[:, 0] = root
    for chain in KINEMATIC_CHAIN:
        parent_world = root  # every chain, the arms' too, starts from the root rotation
        for parent, child in zip(chain[:-1], chain[1:]):
            world = quat_between(np.broadcast_to(RAW_OFFSETS[child], joints[:, child].shape),
                                 joints[:, child] - joints[:, parent])
            quats[:, child] = qmul(qconj(parent_world), world)
            parent_world = world
    return quats


def _forward_kinematics(quats: np.ndarray, root: np.ndarray, bone_lengths: np.ndarray) -> np.ndarray:
    """HumanML3D's FK (the inverse of :func:`_inverse_kinematics`): ``(T, 22, 4)``, root ``(T, 3)``
    -> joints ``(T, 22, 3)``; joint ``j`` sits at its parent plus its chain rotation applied to
    ``RAW_OFFSETS[j] * bone_lengths[j]``."""
    joints = np.zeros(quats.shape[:2] + (3,))
    joints[:, 0] = root
    for chain in KINEMATIC_CHAIN:
        rot = quats[:, 0]
        for parent, child in zip(chain[:-1], chain[1:]):
            rot = qmul(rot, quats[:, child])
            offset = np.broadcast_to(RAW_OFFSETS[child] * bone_lengths[child], joints[:, child].shape)
            joints[:, child] = joints[:, parent] + qrot(rot, offset)
    return joints


def _check_joints(joints: np.ndarray, min_frames: int) -> np.ndarray:
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (NUM_JOINTS, 3):
        raise HML263Error(f"expected joint positions of shape (T, {NUM_JOINTS}, 3), got {joints.shape}")
    if joints.shape[0] < min_frames:
        raise HML263Error(f"need at least {min_frames} frames, got {joints.shape[0]}")
    if not np.all(np.isfinite(joints)):
        raise HML263Error("joint positions contain NaN or infinite values")
    return joints


def uniform_skeleton(joints: np.ndarray) -> np.ndarray:
    """Joints ``(T, 22, 3)`` (Y up) moved onto HumanML3D's target skeleton, ``(T, 22, 3)``.

    The root path is scaled by the ratio of leg lengths (right hip-knee plus knee-ankle, first
    frame); bone directions are kept and bone lengths become :data:`TARGET_BONE_LENGTHS`.
    """
    joints = _check_joints(joints, 1)
    src = [np.linalg.norm(joints[0, j] - joints[0, PARENTS[j]]) for j in _LEG]
    scale = TARGET_BONE_LENGTHS[list(_LEG)].sum() / max(sum(src), 1e-9)
    return _forward_kinematics(_inverse_kinematics(joints, smooth_forward=False), joints[:, 0] * scale,
                               TARGET_BONE_LENGTHS)


def preprocess_joints(joints: np.ndarray) -> np.ndarray:
    """HumanML3D's normalisation of a motion: joints ``(T, 22, 3)`` (Y up, metres) ->
    ``(T, 22, 3)`` on the target skeleton, lowest joint at y = 0, frame 0's root at x = z = 0,
    frame 0 facing +Z (hips and shoulders, not smoothed)."""
    pos = uniform_skeleton(joints)
    pos[..., 1] -= pos[..., 1].min()
    pos -= pos[0, 0] * np.array([1.0, 0.0, 1.0])
    first = pos[0]
    across = (first[_R_HIP] - first[_L_HIP]) + (first[_R_SHOULDER] - first[_L_SHOULDER])
    turn = quat_between(_forward_from_across(across[None])[0], _FORWARD)
    return qrot(np.broadcast_to(turn, pos.shape[:2] + (4,)), pos)


def hml263_from_joints(joints: np.ndarray) -> np.ndarray:
    """HumanML3D feature vectors ``(T-1, 263)`` (float32) of joints ``(T, 22, 3)``.

    ``joints``: SMPL-22 positions in HumanML3D's frame (Y up, metres, 20 fps, any heading and
    position; any body size: the skeleton is made uniform first). Columns: see
    :data:`FEATURE_GROUPS` and the module docstring.

    Re-processing HumanML3D's own ``new_joints/<id>.npy`` (``T`` frames) gives the first ``T-1``
    rows of ``new_joint_vecs/<id>.npy`` to float32 precision except within the smoothing radius
    (80 frames) of the end: the file lacks the source's last frame, which the forward smoothing
    saw when the vectors were made.
    """
    pos = preprocess_joints(_check_joints(joints, 2))
    n = pos.shape[0] - 1
    quats = _inverse_kinematics(pos, smooth_forward=True)
    r_rot = quats[:, 0]

    # root: yaw rate (arcsin of the half-angle sine, as HumanML3D), XZ velocity, height
    yaw_rate = np.arcsin(np.clip(qmul(r_rot[1:], qconj(r_rot[:-1]))[:, 2], -1.0, 1.0))
    root_vel = qrot(r_rot[1:], pos[1:, 0] - pos[:-1, 0])
    root = np.concatenate([yaw_rate[:, None], root_vel[:, [0, 2]], pos[:-1, 0, 1:2]], axis=-1)

    # rotation-invariant positions: subtract the root's XZ (not its height), turn to face +Z
    local = pos.copy()
    local[..., [0, 2]] -= pos[:, :1, [0, 2]]
    ric = qrot(r_rot[:, None], local)[:-1, 1:].reshape(n, -1)

    rot = sixd_from_quat(quats[:-1, 1:]).reshape(n, -1)
    local_vel = qrot(r_rot[:-1, None], pos[1:] - pos[:-1]).reshape(n, -1)

    step2 = np.sum((pos[1:] - pos[:-1]) ** 2, axis=-1)  # (T-1, 22) squared displacement
    contacts = (step2[:, list(_FEET_LEFT + _FEET_RIGHT)] < CONTACT_THRESHOLD).astype(np.float64)

    return np.concatenate([root, ric, rot, local_vel, contacts], axis=-1).astype(np.float32)


def hml263_from_clip(clip: MotionClip) -> np.ndarray:
    """HumanML3D feature vectors ``(T-1, 263)`` of a clip, ``T`` its frame count at 20 fps.

    The clip is resampled to 20 fps if needed, run through forward kinematics and turned into
    HumanML3D's Y-up frame (our -Y facing becomes +Z).
    """
    rotations, root = clip.rotations, clip.root_translation
    if abs(clip.fps - GENERATED_FPS) > 1e-9:
        rotations, root = resample(rotations, root, clip.fps, GENERATED_FPS)
    positions = forward_kinematics(rotations, root, clip.rest_offsets, PARENTS)[0]
    return hml263_from_joints(to_humanml3d_frame(positions))
