"""Retargeting SMPL-22 motion onto other rigs through a bone map (found by the engine's
:mod:`~pgt2m_engine.rig.auto_map` or edited by the user), with the rest-pose alignment that lets an
A-pose rig receive T-pose motion. Pure numpy.

Each mapped bone gets the world rotation of its SMPL joint, after a fixed per-bone correction
that turns the rig's rest pose onto the SMPL T-pose: the bone's rest direction (towards the
bone mapped to the joint's chain child) onto the SMPL bone's, and for the pelvis and chest
(three children) also the left-right axis, which fixes the heading. Bones between mapped ones
(twist and extra spine bones) stay at rest; the root's path is scaled by the leg-length ratio.
"""

from __future__ import annotations

import numpy as np

from pgt2m_engine.rig.joint_map import JointMapError, parse_entry
from pgt2m_engine.motion.kinematics import global_rotations, rest_positions
from pgt2m_engine.motion.rotations import qconj, qcontinuous, qmul, qrot, quat_between, quat_from_frames
from pgt2m_engine.motion.skeleton import JOINT_INDEX, JOINT_NAMES, PARENTS

# The joint each SMPL bone points at (the one continuing the chain where there are several).
CHAIN_CHILD = {
    "pelvis": "spine1", "spine1": "spine2", "spine2": "spine3", "spine3": "neck", "neck": "head",
    **{f"{s}_{a}": f"{s}_{b}" for s in ("left", "right") for a, b in
       (("hip", "knee"), ("knee", "ankle"), ("ankle", "foot"), ("collar", "shoulder"), ("shoulder", "elbow"),
        ("elbow", "wrist"))},
}
# Three-child joints: their correction also matches this left-minus-right axis.
ACROSS = {"pelvis": ("left_hip", "right_hip"), "spine3": ("left_collar", "right_collar")}


def check_bone_map(bone_map: dict, bone_names: list[str]) -> str | None:
    """A one-line problem with a (user-edited) map, or None when it is usable. An entry is a bone
    name, or for a joint the rig lacks ``{"between": [A, B], "t": 0..1}`` or ``{"end_site": A}``
    (the engine's joint-map forms: a point on bones A-B, or A's tail)."""
    unknown = sorted(set(bone_map) - set(JOINT_NAMES))
    if unknown:
        return f"bone map names joints that SMPL-22 lacks: {unknown[:3]}"
    missing = [j for j in JOINT_NAMES if j not in bone_map]
    if missing:
        return f"bone map lacks joints {missing[:3]}"
    if not isinstance(bone_map["pelvis"], str):
        return "bone map needs a bone for the pelvis (it carries the root motion)"
    named, owner = [], {}
    for joint, spec in bone_map.items():
        if isinstance(spec, list):
            return f"bone map entry for {joint} is a list of candidates: a bake needs one bone or point (pick one)"
        try:
            entry = parse_entry(spec, "bone map", joint)
        except JointMapError as exc:
            return str(exc)
        if entry.get("requires"):
            return f"bone map entry for {joint} has 'requires': a bake needs one bone or point"
        if entry["kind"] == "joint":
            if entry["joint"] in owner:
                return f"bone map puts both {owner[entry['joint']]} and {joint} on bone {entry['joint']!r}"
            owner[entry["joint"]] = joint
        named += [entry[k] for k in ("joint", "a", "b") if k in entry]
    present = set(bone_names)
    absent = sorted({b for b in named if b not in present})
    if absent:
        return f"bone map names bones the armature lacks: {absent[:3]}"
    return None


def joint_points(bone_map: dict, heads: dict[str, np.ndarray], tails: dict[str, np.ndarray]) -> np.ndarray:
    """Rest positions ``(22, 3)`` of the SMPL joints on the rig: a mapped bone's head, or the
    map's point for a joint the rig lacks (between two heads, or a bone's tail)."""
    out = np.empty((len(JOINT_NAMES), 3))
    for j, name in enumerate(JOINT_NAMES):
        spec = bone_map[name]
        if isinstance(spec, str):
            out[j] = heads[spec]
        elif "end_site" in spec:
            out[j] = tails[spec["end_site"]]
        else:
            a, b = (heads[x] for x in spec["between"])
            out[j] = a + float(spec.get("t", 0.5)) * (b - a)
    return out


def leg_scale(points: np.ndarray, smpl_rest: np.ndarray) -> float:
    """Rig leg length over the clip's (hip-knee-ankle, both legs), from joint positions
    ``(22, 3)`` of each: scales the root's path so the rig's feet cover the clip's stride
    without sliding."""
    def length(pos):
        return sum(np.linalg.norm(pos[JOINT_INDEX[f"{s}_{b}"]] - pos[JOINT_INDEX[f"{s}_{a}"]]) for s in ("left", "right")
                   for a, b in (("hip", "knee"), ("knee", "ankle")))

    return float(length(points) / length(smpl_rest))


def rest_corrections(smpl_rest: np.ndarray, points: np.ndarray) -> dict[str, np.ndarray]:
    """Per SMPL joint, the rotation ``(4,)`` that turns its rig bone's rest direction (and for the
    pelvis and chest the left-right axis) onto the SMPL T-pose's, from rest joint positions
    ``smpl_rest (22, 3)`` and the joints' positions on the rig ``points (22, 3)``."""
    correction = {}
    for j, name in enumerate(JOINT_NAMES):  # parents first, so a leaf can take its parent's
        child = CHAIN_CHILD.get(name)
        if child is None:
            correction[name] = correction[JOINT_NAMES[PARENTS[j]]]
            continue
        d_rig = points[JOINT_INDEX[child]] - points[j]
        d_smpl = smpl_rest[JOINT_INDEX[child]] - smpl_rest[j]
        if name in ACROSS:
            left, right = (JOINT_INDEX[x] for x in ACROSS[name])
            correction[name] = quat_from_frames(d_rig, points[left] - points[right], d_smpl, smpl_rest[left] - smpl_rest[right])
        else:
            correction[name] = quat_between(d_rig, d_smpl)
    return correction


def smpl_from_rig_pose(
    pose_rot: np.ndarray, bone_rest: np.ndarray, points: np.ndarray, joint_bone: dict[str, int], rest_offsets: np.ndarray
) -> np.ndarray:
    """SMPL local rotations ``(22, 4)`` of a mapped rig's pose: the inverse of :func:`retarget`.

    ``pose_rot (n, 4)``: armature-space pose rotations of the rig's bones, ``bone_rest (n, 4)``
    their rest rotations, ``points (22, 3)`` the joints' rest positions on the rig; every joint
    needs a bone. A joint's world rotation is ``P_b R_b^-1 C_j^-1`` (``retarget`` writes
    ``P_b = G_j C_j R_b``); the local one is its parent's inverse times it.
    """
    correction = rest_corrections(rest_positions(rest_offsets, PARENTS), np.asarray(points, dtype=np.float64))
    pose, rest = np.asarray(pose_rot, dtype=np.float64), np.asarray(bone_rest, dtype=np.float64)
    glob = np.array([qmul(qmul(pose[joint_bone[n]], qconj(rest[joint_bone[n]])), qconj(correction[n])) for n in JOINT_NAMES])
    local = glob.copy()
    for j, p in enumerate(PARENTS):
        if p >= 0:
            local[j] = qmul(qconj(glob[p]), glob[j])
    return local


def target_rotations(
    rotations: np.ndarray, rest_offsets: np.ndarray, bone_rest: np.ndarray, points: np.ndarray, joint_bone: dict[str, int]
) -> dict[int, np.ndarray]:
    """Armature-space pose rotations ``(K, 4)`` per mapped rig bone (by index): its joint's world
    rotation after the rest correction, ``G_j C_j R_b``. ``rotations (K, 22, 4)``: SMPL local
    rotations; ``bone_rest (n, 4)``: the rig bones' rest rotations; ``points``: as :func:`retarget`."""
    glob = global_rotations(rotations, PARENTS)
    correction = rest_corrections(rest_positions(rest_offsets, PARENTS), np.asarray(points, dtype=np.float64))
    rest = np.asarray(bone_rest, dtype=np.float64)
    return {b: qmul(glob[:, JOINT_INDEX[name]], qmul(correction[name], rest[b])) for name, b in joint_bone.items()}


def clip_root(offset: np.ndarray, rest_offsets: np.ndarray, points: np.ndarray, scale_root: bool = True) -> np.ndarray:
    """The clip's pelvis position ``(3,)`` for a root bone head displaced by ``offset (3,)`` from
    its rest position: the inverse of :func:`root_offset`."""
    smpl_rest = rest_positions(rest_offsets, PARENTS)
    scale = leg_scale(np.asarray(points, dtype=np.float64), smpl_rest) if scale_root else 1.0
    return smpl_rest[0] + np.asarray(offset, dtype=np.float64) / scale


def root_offset(translation: np.ndarray, rest_offsets: np.ndarray, points: np.ndarray, scale_root: bool = True) -> np.ndarray:
    """The root bone head's displacement from its rest position ``(K, 3)`` (armature space), from
    the clip's pelvis positions ``translation (K, 3)``; scaled by the leg-length ratio unless
    ``scale_root`` is False."""
    smpl_rest = rest_positions(rest_offsets, PARENTS)
    scale = leg_scale(np.asarray(points, dtype=np.float64), smpl_rest) if scale_root else 1.0
    return scale * (np.asarray(translation, dtype=np.float64) - smpl_rest[0])


def retarget(
    rotations: np.ndarray,
    translation: np.ndarray,
    rest_offsets: np.ndarray,
    bone_parents: np.ndarray,
    bone_rest: np.ndarray,
    points: np.ndarray,
    joint_bone: dict[str, int],
    scale_root: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose-bone rotations for a rig from SMPL motion.

    Args:
        rotations: ``(K, 22, 4)`` SMPL local rotations; translation ``(K, 3)`` pelvis positions
            (both already at the scene's rate); rest_offsets: the clip's skeleton.
        bone_parents: ``(n,)`` parent index per rig bone, -1 for roots, parents first.
        bone_rest: ``(n, 4)`` armature-space rest rotations.
        points: ``(22, 3)`` rest positions of the SMPL joints on the rig (:func:`joint_points`).
        joint_bone: SMPL joint name -> rig bone index, for the joints the rig has a bone for
            (the pelvis at least); a joint without one moves nothing itself, its children's
            bones still get their world rotations.
        scale_root: scale the root's path by the rig's leg length over SMPL's (so feet do not
            slide on a bigger or smaller rig); False keeps the clip's metres.

    Returns:
        ``basis (K, n, 4)`` rotation_quaternion values for every bone (identity for unmapped
        ones), ``root_location (K, 3)`` for the pelvis bone, and ``keyed (n,)`` bool: the mapped
        bones and the bones between them, whose rest basis the result relies on.
    """
    k, n = rotations.shape[0], len(bone_parents)
    rest = np.asarray(bone_rest, dtype=np.float64)
    pose = np.empty((k, n, 4))  # armature-space pose rotations
    mapped = np.zeros(n, bool)
    for b, rot in target_rotations(rotations, rest_offsets, rest, points, joint_bone).items():
        pose[:, b] = rot
        mapped[b] = True
    basis = np.empty((k, n, 4))
    for b, p in enumerate(bone_parents):
        if not mapped[b]:  # follows its parent rigidly
            pose[:, b] = rest[b] if p < 0 else qmul(pose[:, p], qmul(qconj(rest[p]), rest[b]))
        parent_frame = np.broadcast_to(rest[b], (k, 4)) if p < 0 else qmul(pose[:, p], qmul(qconj(rest[p]), rest[b]))
        basis[:, b] = qmul(qconj(parent_frame), pose[:, b])
    basis = qcontinuous(basis, axis=0)

    keyed = mapped.copy()
    for b in np.flatnonzero(mapped):
        p = bone_parents[b]
        while p >= 0 and not keyed[p]:
            keyed[p] = True
            p = bone_parents[p]

    root = joint_bone["pelvis"]
    offset = root_offset(translation, rest_offsets, points, scale_root)
    root_location = qrot(np.broadcast_to(qconj(rest[root]), (k, 4)), offset)
    return basis, root_location, keyed
