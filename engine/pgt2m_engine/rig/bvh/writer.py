"""BVH writer for the canonical SMPL-22 skeleton (Y up, as BVH tools expect)."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ...atomic import write_text
from ...motion.clip import MotionClip
from ...motion.kinematics import children_of
from ...motion.rotations import euler_from_quat
from ...motion.skeleton import JOINT_NAMES, PARENTS

ROTATION_ORDER = "ZXY"
UNIT_SCALE = {"m": 1.0, "cm": 100.0}
# Blender's BVH importer takes file units as Blender units (metres): in metres a body imports at its size
DEFAULT_UNIT = "m"
# End Site offsets of the leaf joints (metres, Z up), so importers draw a visible last bone.
_END_SITES = {
    "head": (0.0, 0.0, 0.18),
    "left_foot": (0.0, -0.05, 0.0),
    "right_foot": (0.0, -0.05, 0.0),
    "left_wrist": (0.09, 0.0, 0.0),
    "right_wrist": (-0.09, 0.0, 0.0),
}


def _to_y_up(v: np.ndarray) -> np.ndarray:
    """Z-up vectors ``(..., 3)`` to Y up: (x, y, z) -> (x, z, -y), the inverse of the import turn."""
    return np.stack([v[..., 0], v[..., 2], -v[..., 1]], axis=-1)


def bvh_text(clip: MotionClip, unit: str = DEFAULT_UNIT) -> str:
    """The BVH file for ``clip`` as a string; ``unit`` is ``"cm"`` or ``"m"``."""
    s = UNIT_SCALE[unit]
    kids = children_of(PARENTS)
    out = io.StringIO()
    out.write("HIERARCHY\n")
    axes = " ".join(f"{a}rotation" for a in ROTATION_ORDER)

    def joint(j: int, depth: int) -> None:
        pad = "  " * depth
        off = _to_y_up(clip.rest_offsets[j]) * s if PARENTS[j] >= 0 else np.zeros(3)
        out.write(f"{pad}{'ROOT' if PARENTS[j] < 0 else 'JOINT'} {JOINT_NAMES[j]}\n{pad}{{\n")
        out.write(f"{pad}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}\n")
        chans = f"6 Xposition Yposition Zposition {axes}" if PARENTS[j] < 0 else f"3 {axes}"
        out.write(f"{pad}  CHANNELS {chans}\n")
        for c in kids[j]:
            joint(c, depth + 1)
        if not kids[j]:
            e = _to_y_up(np.array(_END_SITES[JOINT_NAMES[j]])) * s
            out.write(f"{pad}  End Site\n{pad}  {{\n{pad}    OFFSET {e[0]:.6f} {e[1]:.6f} {e[2]:.6f}\n{pad}  }}\n")
        out.write(f"{pad}}}\n")

    joint(0, 0)
    # rotations to Y up: conjugating by the axis turn maps the quaternion's vector part like a vector
    q = clip.rotations
    q_y = np.concatenate([q[..., :1], _to_y_up(q[..., 1:])], axis=-1)
    # file order is depth-first, which for SMPL-22 differs from joint index order
    order = []

    def visit(j: int) -> None:
        order.append(j)
        for c in kids[j]:
            visit(c)

    visit(0)
    angles = euler_from_quat(q_y[:, order], ROTATION_ORDER)
    # unwrap so keyframe interpolation in other tools does not spin through +-180 degrees
    angles = np.degrees(np.unwrap(np.radians(angles), axis=0))
    root = _to_y_up(clip.root_translation) * s
    rows = np.concatenate([root, angles.reshape(clip.num_frames, -1)], axis=1)
    out.write(f"MOTION\nFrames: {clip.num_frames}\nFrame Time: {1.0 / clip.fps:.6f}\n")
    np.savetxt(out, rows, fmt="%.5f")
    return out.getvalue()


def write_bvh(clip: MotionClip, path: str | os.PathLike, unit: str = DEFAULT_UNIT) -> Path:
    """Write ``clip`` as BVH to ``path`` atomically."""
    write_text(path, bvh_text(clip, unit))
    return Path(path)
