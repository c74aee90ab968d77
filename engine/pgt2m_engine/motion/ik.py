"""Inverse kinematics: world joint positions -> local rotations on the canonical skeleton.

Every joint with children is rotated so its bones point where the target positions say:
joints with several children (pelvis, spine3) by matching two directions at once; joints with
one child by the shortest swing from where the parent carries the bone. Hips and shoulders also
take their twist from the bend plane of the knee and elbow, so those bend as hinges (what a
rig expects) rather than by an arbitrary twist. Leaf joints (head, wrists, toes) get identity:
positions say nothing about them.
"""

from __future__ import annotations

import numpy as np

from .kinematics import children_of
from .rotations import qconj, qcontinuous, qidentity, qmul, qrot, qslerp, quat_between, quat_from_frames
from .skeleton import JOINT_INDEX, PARENTS, REST_OFFSETS

# joint -> (child, grandchild, bend normal in the rest pose) for hinge-aware twist.
# Knees bend the shin backwards (+Y): thigh (-Z) x shin (+Y) = +X for both legs.
# Elbows bend the forearm forwards (-Y): left (+X) x (-Y) = -Z, right (-X) x (-Y) = +Z.
_HINGES = {
    "left_hip": ("left_knee", "left_ankle", (1.0, 0.0, 0.0)),
    "right_hip": ("right_knee", "right_ankle", (1.0, 0.0, 0.0)),
    "left_shoulder": ("left_elbow", "left_wrist", (0.0, 0.0, -1.0)),
    "right_shoulder": ("right_elbow", "right_wrist", (0.0, 0.0, 1.0)),
}
# joints with several children: (primary child pair defining an across axis, secondary child)
MULTI_CHILD = {
    "pelvis": (("left_hip", "right_hip"), "spine1"),
    "spine3": (("left_collar", "right_collar"), "neck"),
}
# below this bend (sine of the angle) the hinge plane is unreliable and the swing is used
_HINGE_FULL = np.sin(np.radians(25.0))


def solve_rotations(
    positions: np.ndarray,
    rest_offsets: np.ndarray = REST_OFFSETS,
    parents: np.ndarray = PARENTS,
) -> np.ndarray:
    """Local rotations that make the skeleton's bones point along ``positions``.

    Args:
        positions: ``(F, 22, 3)`` target world joint positions (Z up).
        rest_offsets: ``(22, 3)`` rest offsets of the skeleton to pose.
        parents: ``(22,)`` hierarchy.

    Returns:
        ``(F, 22, 4)`` local unit quaternions, continuous in time. Forward kinematics of these with
        ``root_translation = positions[:, 0]`` reproduces ``positions`` exactly when the bone
        lengths agree, and the bone directions otherwise.
    """
    positions = np.asarray(positions, dtype=np.float64)
    F, J = positions.shape[:2]
    kids = children_of(parents)
    name = {i: n for n, i in JOINT_INDEX.items()}
    glob = np.empty((F, J, 4))
    local = qidentity((F, J))
    for j in range(J):
        p = parents[j]
        carried = qidentity((F,)) if p < 0 else glob[:, p]
        if not kids[j]:
            glob[:, j] = carried
            continue
        n = name[j]
        if n in MULTI_CHILD:
            (a, b), c = MULTI_CHILD[n]
            ia, ib, ic = JOINT_INDEX[a], JOINT_INDEX[b], JOINT_INDEX[c]
            rest_across = rest_offsets[ia] - rest_offsets[ib]
            rest_up = rest_offsets[ic]
            tgt_across = positions[:, ia] - positions[:, ib]
            tgt_up = positions[:, ic] - positions[:, j]
            delta = quat_from_frames(qrot(carried, rest_across), qrot(carried, rest_up), tgt_across, tgt_up)
            g = qmul(delta, carried)
        else:
            c = kids[j][0]
            rest_dir = qrot(carried, np.broadcast_to(rest_offsets[c], (F, 3)))
            tgt_dir = positions[:, c] - positions[:, j]
            swing = qmul(_safe_between(rest_dir, tgt_dir), carried)
            g = swing
            if n in _HINGES:
                g = _hinge(n, j, carried, swing, positions, rest_offsets)
        glob[:, j] = g
        local[:, j] = g if p < 0 else qmul(qconj(carried), g)
    return qcontinuous(local, axis=0)


def _safe_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Shortest arc from ``u`` to ``v``; identity where either is (near) zero length."""
    ok = (np.linalg.norm(u, axis=-1) > 1e-8) & (np.linalg.norm(v, axis=-1) > 1e-8)
    q = quat_between(np.where(ok[..., None], u, 1.0), np.where(ok[..., None], v, 1.0))
    return np.where(ok[..., None], q, qidentity(u.shape[:-1]))


def _hinge(
    n: str, j: int, carried: np.ndarray, swing: np.ndarray, positions: np.ndarray, rest_offsets: np.ndarray
) -> np.ndarray:
    """Global rotation of a hip or shoulder whose twist puts the knee/elbow bend in its rest plane."""
    child, grand, normal = _HINGES[n]
    c, g = JOINT_INDEX[child], JOINT_INDEX[grand]
    upper = positions[:, c] - positions[:, j]
    lower = positions[:, g] - positions[:, c]
    bend = np.cross(upper, lower)
    sin_bend = np.linalg.norm(bend, axis=-1) / np.maximum(
        np.linalg.norm(upper, axis=-1) * np.linalg.norm(lower, axis=-1), 1e-12
    )
    rest_dir = qrot(carried, np.broadcast_to(rest_offsets[c], upper.shape))
    rest_normal = qrot(carried, np.broadcast_to(np.array(normal), upper.shape))
    hinge = qmul(quat_from_frames(rest_dir, rest_normal, upper, bend), carried)
    w = np.clip(sin_bend / _HINGE_FULL, 0.0, 1.0)
    return qslerp(swing, hinge, w)
