"""The canonical SMPL-22 skeleton (docs/skeleton.md): names, parents, rest T-pose.

World frame: metres, Z up, the body faces -Y, its left side is +X.

Rest offsets: SMPL's joint topology (which joint sits where relative to its parent) made into a
clean T-pose (legs straight down, arms horizontal along X, left/right mirror images), with each
bone's length set to the mean over the two real skeletons in the training data (Bandai-Namco and
CMU iClone), measured with ``scripts/measure_bone_lengths.py`` and frozen here so every clip, model and
rig agrees. See docs/skeleton.md.
"""

from __future__ import annotations

import numpy as np

JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
    "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist",
)
PARENTS = np.array([-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19], dtype=np.int32)
NUM_JOINTS = len(JOINT_NAMES)
JOINT_INDEX = {n: i for i, n in enumerate(JOINT_NAMES)}

# Pairs swapped by a left/right mirror.
MIRROR_INDEX = np.array(
    [JOINT_INDEX[n.replace("left_", "#").replace("right_", "left_").replace("#", "right_")] for n in JOINT_NAMES]
)

# Offsets of the left side and the midline (metres, Z up); the right side mirrors x.
# Values: bone direction from SMPL's neutral T-pose, length from the data (see module doc).
_LEFT_AND_MID_OFFSETS = {
    "left_hip": (0.0633, 0.0000, -0.0540),
    "left_knee": (0.0000, 0.0000, -0.4353),
    "left_ankle": (0.0000, 0.0000, -0.4557),
    "left_foot": (0.0000, -0.1189, -0.0435),
    "spine1": (0.0000, 0.0000, 0.1020),
    "spine2": (0.0000, 0.0000, 0.1263),
    "spine3": (0.0000, 0.0000, 0.0524),
    "neck": (0.0000, 0.0000, 0.1993),
    "head": (0.0000, -0.0284, 0.0662),
    "left_collar": (0.0611, 0.0000, 0.0937),
    "left_shoulder": (0.1276, 0.0000, 0.0304),
    "left_elbow": (0.2511, 0.0000, 0.0000),
    "left_wrist": (0.2417, 0.0000, 0.0000),
}


# Height of the ankle and toe joints above the sole in the rest pose: a clip's ground is placed
# where the soles touch it, not at the joint centres.
ANKLE_SOLE_HEIGHT = 0.080
TOE_SOLE_HEIGHT = 0.035
FOOT_JOINTS = np.array([JOINT_INDEX[n] for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")])
SOLE_HEIGHT = np.array([ANKLE_SOLE_HEIGHT, ANKLE_SOLE_HEIGHT, TOE_SOLE_HEIGHT, TOE_SOLE_HEIGHT])


def _build_rest_offsets() -> np.ndarray:
    off = np.zeros((NUM_JOINTS, 3))
    for name, i in JOINT_INDEX.items():
        if name == "pelvis":
            continue
        key = name.replace("right_", "left_")
        off[i] = _LEFT_AND_MID_OFFSETS[key]
        if name.startswith("right_"):
            off[i, 0] = -off[i, 0]
    # The pelvis stands so that the ankle joints are their sole height above z = 0.
    leg = off[JOINT_INDEX["left_hip"]] + off[JOINT_INDEX["left_knee"]] + off[JOINT_INDEX["left_ankle"]]
    off[0] = (0.0, 0.0, ANKLE_SOLE_HEIGHT - leg[2])
    return off


REST_OFFSETS = _build_rest_offsets()

