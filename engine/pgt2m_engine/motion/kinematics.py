"""Forward kinematics as pure functions over numpy arrays.

A pose is local joint rotations applied to a rest pose given as per-joint offsets from the
parent. Shapes: ``F`` frames, ``J`` joints.
"""

from __future__ import annotations

import numpy as np

from .rotations import qmul, qrot


def global_rotations(rotations: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Chain local rotations ``(F, J, 4)`` into world rotations ``(F, J, 4)``.

    ``parents[j] < j`` for every joint but the root (``-1``), so one pass in order suffices.
    """
    glob = np.empty_like(np.asarray(rotations, dtype=np.float64))
    for j, p in enumerate(parents):
        glob[:, j] = rotations[:, j] if p < 0 else qmul(glob[:, p], rotations[:, j])
    return glob


def forward_kinematics(
    rotations: np.ndarray,
    root_translation: np.ndarray,
    rest_offsets: np.ndarray,
    parents: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions and rotations of a motion.

    Args:
        rotations: ``(F, J, 4)`` local unit quaternions (w, x, y, z); the root's is global.
        root_translation: ``(F, 3)`` world position of the root joint.
        rest_offsets: ``(J, 3)`` offset of each joint from its parent in the rest pose (the
            root's entry is ignored: ``root_translation`` places it).
        parents: ``(J,)`` parent indices, ``-1`` for the root, each parent before its children.

    Returns:
        ``positions (F, J, 3)`` and ``global_rotations (F, J, 4)``.
    """
    rotations = np.asarray(rotations, dtype=np.float64)
    offsets = np.asarray(rest_offsets, dtype=np.float64)
    glob = global_rotations(rotations, parents)
    pos = np.empty(rotations.shape[:2] + (3,))
    for j, p in enumerate(parents):
        if p < 0:
            pos[:, j] = root_translation
        else:
            pos[:, j] = pos[:, p] + qrot(glob[:, p], np.broadcast_to(offsets[j], pos[:, j].shape))
    return pos, glob


def rest_positions(rest_offsets: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """World joint positions ``(J, 3)`` of the rest pose, root at its rest offset."""
    pos = np.zeros((len(parents), 3))
    for j, p in enumerate(parents):
        pos[j] = rest_offsets[j] if p < 0 else pos[p] + rest_offsets[j]
    return pos


def children_of(parents: np.ndarray) -> list[list[int]]:
    """Child indices of every joint."""
    kids: list[list[int]] = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            kids[p].append(j)
    return kids


def velocity_changes(positions: np.ndarray, fps: float) -> np.ndarray:
    """``(F - 2, J)`` each joint's velocity change (m/s) from one frame to the next at frames
    1..F-2 of ``positions (F, J, 3)``: a pop shows as a spike."""
    return np.linalg.norm(positions[2:] - 2 * positions[1:-1] + positions[:-2], axis=-1) * fps
