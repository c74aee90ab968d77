"""Bone names of the rigs a motion is exported for (``pgt2m export --rig``): the SMPL-22 joints
under Mixamo's and Unreal's mannequin names, so an exported FBX/glTF drops onto those rigs'
retargeters without a mapping step. The hierarchy stays SMPL-22's."""

from __future__ import annotations

from ..motion.skeleton import JOINT_NAMES

_SIDED = {  # SMPL part -> (Mixamo, Unreal with {s} = l/r)
    "hip": ("UpLeg", "thigh_{s}"), "knee": ("Leg", "calf_{s}"), "ankle": ("Foot", "foot_{s}"), "foot": ("ToeBase", "ball_{s}"),
    "collar": ("Shoulder", "clavicle_{s}"), "shoulder": ("Arm", "upperarm_{s}"), "elbow": ("ForeArm", "lowerarm_{s}"),
    "wrist": ("Hand", "hand_{s}"),
}
_CENTRE = {  # SMPL joint -> (Mixamo, Unreal)
    "pelvis": ("Hips", "pelvis"), "spine1": ("Spine", "spine_01"), "spine2": ("Spine1", "spine_02"),
    "spine3": ("Spine2", "spine_03"), "neck": ("Neck", "neck_01"), "head": ("Head", "head"),
}


def _names(which: int) -> dict[str, str]:
    out = {}
    for joint in JOINT_NAMES:
        if joint in _CENTRE:
            name = _CENTRE[joint][which]
        else:
            side, part = joint.split("_", 1)
            name = _SIDED[part][which]
            name = f"{side.capitalize()}{name}" if which == 0 else name.format(s=side[0])
        out[joint] = f"mixamorig:{name}" if which == 0 else name
    return out


NAMINGS: dict[str, dict[str, str]] = {"smpl": {j: j for j in JOINT_NAMES}, "mixamo": _names(0), "unreal": _names(1)}
ROOT_BONE = {"unreal": "root"}  # rigs whose pelvis hangs from a root bone on the ground (root motion goes there)
