"""Baking onto a generated Rigify control rig: the keys go on its FK controls, not on the deform
bones that the controls override.

A control drives its deform bone through mechanism bones and constraints (``DEF-upper_arm.L``
follows ``ORG-upper_arm.L``, which copies ``upper_arm_fk.L`` in FK mode; the arm's FK parent
may isolate rotation from the torso), so the controls are solved on the evaluated rig, one level
of their dependency order at a time: each control moves rigidly by what its deform bone still
lacks (``C' = T D^-1 C``: target, deform and control matrices, armature space), then the rig is
evaluated once for the next level. The limbs' IK/FK switches are set to FK and keyed, so the
keys show.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np
from mathutils import Matrix, Quaternion, Vector

from pgt2m_engine.motion.skeleton import JOINT_NAMES

FK_SWITCH = "IK_FK"  # Rigify limbs' custom property: 1.0 shows the FK chain
ROOT_CONTROL = "torso"  # Rigify's body master: carries the root motion and the pelvis turn
# Controls named after their body part, not after their deform bone (DEF-spine.004 -> "neck").
PART_CONTROLS = {"neck": "neck", "head": "head"}


@dataclass
class ControlRig:
    """Where a mapped motion lands on a control rig.

    ``levels``: (SMPL joint, control bone, deform bone it drives), grouped so that no control
    depends (through parents or constraints) on one of its own level or a later one; the pelvis
    has the root control and, where the rig has one, its deform bone's FK control too (Rigify's
    hips hang from the spine's pivot, so rotating the spine above them moves them).
    ``switches``: pose bones carrying an IK/FK switch.
    """

    levels: list[list[tuple[str, str, str]]]
    switches: list[str]

    @property
    def controls(self) -> list[str]:
        """The keyed controls, the root control first."""
        return [c for level in self.levels for _, c, _ in level]


def is_control_rig(obj: bpy.types.Object) -> bool:
    """A generated Rigify-style rig: mechanism (MCH-) and original (ORG-) bones beside the deform ones."""
    names = [b.name for b in obj.data.bones]
    return any(n.startswith("MCH-") for n in names) and any(n.startswith("ORG-") for n in names)


def _fk_control(names: set[str], deform: str) -> str | None:
    """``upper_arm_fk.L`` for ``DEF-upper_arm.L``, ``spine_fk.001`` for ``DEF-spine.001``, else the
    bone's own control (``shoulder.L`` for ``DEF-shoulder.L``)."""
    if not deform.startswith("DEF-"):
        return None
    base = deform[4:]
    stem, dot, suffix = base.partition(".")
    return next((c for c in (f"{stem}_fk{dot}{suffix}", base) if c in names), None)


def _control_for(names: set[str], joint: str, deform: str) -> str | None:
    """The control that carries ``joint``: the root control for the pelvis, else the deform
    bone's FK control, else the part's control (``neck`` for ``DEF-spine.004``)."""
    if joint == "pelvis":
        return ROOT_CONTROL if ROOT_CONTROL in names else None
    part = PART_CONTROLS.get(joint)
    return _fk_control(names, deform) or (part if part in names else None)


def find_controls(obj: bpy.types.Object, bone_map: dict) -> ControlRig | None:
    """The controls that receive ``bone_map``'s joints (SMPL joint -> deform bone) on ``obj``, or
    None where ``obj`` is not a control rig whose every mapped joint has a control."""
    if not is_control_rig(obj):
        return None
    names = set(obj.pose.bones.keys())
    entries = []
    for joint in JOINT_NAMES:
        deform = bone_map.get(joint)
        if not isinstance(deform, str):
            continue  # a point between bones: nothing of its own to key
        control = _control_for(names, joint, deform)
        if control is None:
            return None
        entries.append((joint, control, deform))
        if joint == "pelvis" and (fk := _fk_control(names, deform)) is not None:
            entries.append((joint, fk, deform))
    switches = [pb.name for pb in obj.pose.bones if FK_SWITCH in pb.keys()]
    return ControlRig(_levels(obj, entries), switches)


def _levels(obj: bpy.types.Object, entries: list[tuple[str, str, str]]) -> list[list[tuple[str, str, str]]]:
    """``entries`` by rank: one more than the highest-ranked solved control among everything a
    control depends on (parents and constraint targets, recursively)."""
    pose = obj.pose.bones
    memo: dict[str, frozenset[str]] = {}

    def depends_on(name: str) -> frozenset[str]:
        if name not in memo:
            memo[name] = frozenset()  # a constraint cycle ends here
            pb = pose[name]
            direct = {pb.parent.name} if pb.parent is not None else set()
            direct |= {c.subtarget for c in pb.constraints
                       if getattr(c, "target", None) == obj and getattr(c, "subtarget", "") in pose}
            memo[name] = frozenset(direct).union(*(depends_on(d) for d in direct))
        return memo[name]

    solved = {e[1] for e in entries}
    rank: dict[str, int] = {}

    def rank_of(control: str) -> int:
        if control not in rank:
            rank[control] = 0  # a cycle through constraints ends here
            rank[control] = 1 + max((rank_of(c) for c in depends_on(control) if c in solved and c != control),
                                    default=-1)
        return rank[control]

    ranks = [rank_of(e[1]) for e in entries]
    return [[e for e, r in zip(entries, ranks) if r == k] for k in sorted(set(ranks))]


def _rigid(m: Matrix) -> Matrix:
    """``m`` without its scale (stretchy deform bones scale along their length)."""
    return Matrix.LocRotScale(m.translation, m.to_3x3().normalized().to_quaternion(), None)


def solve(
    obj: bpy.types.Object, rig: ControlRig, rotations: dict[str, np.ndarray], root_heads: np.ndarray
) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The control values that put the deform bones at their targets, frame by frame.

    ``rotations``: SMPL joint -> ``(K, 4)`` armature-space target rotation of its deform bone;
    ``root_heads (K, 3)``: the pelvis deform bone's target head. The rig starts from its rest
    pose with the switches at FK (the pose left behind is the last frame's). Returns the control
    names (the root control first), their rotations ``(K, n, 4)`` as quaternions in each
    control's own space, and the root control's location ``(K, 3)``.
    """
    bones = obj.pose.bones
    pose = [pb.matrix_basis.copy() for pb in bones]
    switches = [bones[name][FK_SWITCH] for name in rig.switches]
    try:
        return _solve(obj, rig, rotations, root_heads)
    except BaseException:  # a failed bake leaves the user's pose as it was
        for pb, m in zip(bones, pose):
            pb.matrix_basis = m
        for name, value in zip(rig.switches, switches):
            bones[name][FK_SWITCH] = value
        raise


def _solve(obj, rig, rotations, root_heads):
    bones = obj.pose.bones
    for pb in bones:
        pb.matrix_basis = Matrix.Identity(4)
    for name in rig.switches:
        bones[name][FK_SWITCH] = 1.0
    names = rig.controls
    root, pelvis = bones[ROOT_CONTROL], bones[rig.levels[0][0][2]]
    levels = [[(joint, bones[control], bones[deform]) for joint, control, deform in level] for level in rig.levels]
    keyed = [bones[name] for name in names]
    k = len(root_heads)
    values, location = np.empty((k, len(names), 4)), np.empty((k, 3))
    layer = bpy.context.view_layer
    layer.update()
    for f in range(k):
        head = Vector(root_heads[f])
        for level in levels:  # one evaluation per level: a level's controls see their parents placed
            for joint, pb, deform in level:
                current, driven = _rigid(pb.matrix), _rigid(deform.matrix)
                target = Matrix.LocRotScale(head if pb == root else driven.translation,
                                            Quaternion(rotations[joint][f]), None)
                moved = target @ driven.inverted() @ current
                if pb == root:
                    pb.matrix = moved
                else:  # the other controls only turn: their heads stay on their parents
                    pb.matrix = Matrix.LocRotScale(current.translation, moved.to_quaternion(), None)
                    pb.location = (0.0, 0.0, 0.0)
            layer.update()
        # later levels may have swung the pelvis about a pivot: the root control carries it back
        root.matrix = Matrix.Translation(head - pelvis.matrix.translation) @ root.matrix
        for i, pb in enumerate(keyed):
            values[f, i] = pb.matrix_basis.to_quaternion()
        location[f] = root.location
    return names, values, location
