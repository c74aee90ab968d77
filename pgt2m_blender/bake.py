"""Baking a :class:`MotionClip` onto the SMPL-22 armature, or onto another rig through a bone map
(``onto_rig``), as a new Action; and reading a rig's pose back.

Plain functions on bpy data (the operators stay thin, Rigify style). Rotations are converted into
each bone's rest frame (``bone_space.smpl_to_bone_space``), so the joint positions equal the clip's
whatever the bone rolls are.
"""

from __future__ import annotations

import contextlib
import json
from dataclasses import dataclass, field
from typing import Any, Iterator

import bpy
import numpy as np
from mathutils import Quaternion

from pgt2m_engine.rig.auto_map import AutoMap, Skeleton, auto_map
from pgt2m_engine.motion.clip import MotionClip
from pgt2m_engine.motion.clip_ops import resample
from pgt2m_engine.rig.joint_map import JointMapError
from pgt2m_engine.motion.rotations import qcontinuous, quat_from_matrix
from pgt2m_engine.motion.skeleton import JOINT_NAMES, PARENTS, REST_OFFSETS

from . import actions, control_rig, onto_rig
from .armature import bone_rest_quats, is_smpl_armature
from .bone_space import smpl_from_pose_matrices, smpl_to_bone_space
from .errors import BakeError
from .record import PROP_KEY, action_name_for, generation_record


@dataclass
class BakeResult:
    """What a bake made: the action, its first and last scene frame, and notes for the user."""

    action: bpy.types.Action
    frame_start: int
    frame_end: int
    notes: list[str] = field(default_factory=list)


def root_locations(obj: bpy.types.Object, translation: np.ndarray) -> np.ndarray:
    """Pelvis pose-bone ``location`` values ``(K, 3)`` that put its head at ``translation (K, 3)``
    in armature space.

    A parentless pose bone's head sits at ``rest_head + R_rest @ location``.
    """
    rest = np.array(obj.data.bones[JOINT_NAMES[0]].matrix_local)
    return (np.asarray(translation) - rest[:3, 3]) @ rest[:3, :3]


def scene_fps(scene: bpy.types.Scene) -> float:
    """The scene's frame rate, including ``fps_base`` (29.97 is 30 / 1.001)."""
    return scene.render.fps / scene.render.fps_base


def armature_skeleton(obj: bpy.types.Object) -> Skeleton:
    """The armature as the engine's mapper sees it: bone heads in armature space (Z up, the
    character facing -Y), tails as end points. Where the rig has control bones (a generated
    Rigify rig: ORG-, MCH- and widgets), only its deform bones, each parented to its nearest
    deform ancestor."""
    bones = sorted(obj.data.bones, key=lambda b: len(b.parent_recursive))  # parents first
    deform = [b for b in bones if b.use_deform]
    if len(deform) >= 10 and len(deform) < len(bones):
        bones = deform
    index = {b.name: i for i, b in enumerate(bones)}

    def parent_of(b) -> int:
        p = b.parent
        while p is not None and p.name not in index:
            p = p.parent
        if p is not None:
            return index[p.name]
        # a generated Rigify rig parents DEF-x under mechanism bones: follow its ORG-x original's
        # parents instead (ORG- mirrors the metarig), or DEF-x's first segment for DEF-x.001
        org = obj.data.bones.get("ORG-" + b.name[4:]) if b.name.startswith("DEF-") else None
        while org is not None and org.parent is not None:
            org = org.parent
            twin = "DEF-" + org.name[4:] if org.name.startswith("ORG-") else None
            if twin in index:
                return index[twin]
        first = b.name.rsplit(".", 1)[0]
        return index[first] if b.name[-4:-3] == "." and b.name[-3:].isdigit() and first in index else -1

    return Skeleton(names=[b.name for b in bones], parents=np.array([parent_of(b) for b in bones]),
                    rest=np.array([tuple(b.head_local) for b in bones]),
                    ends={i: np.array(tuple(b.tail_local)) for i, b in enumerate(bones)},
                    up=np.array([0.0, 0.0, 1.0]), forward=np.array([0.0, -1.0, 0.0]))


def detect_bone_map(obj: bpy.types.Object) -> tuple[AutoMap, dict]:
    """The engine's automatic map of ``obj``, and SMPL joint -> bone (or, for a joint the rig
    lacks, a point between bones) from it; a one-line :class:`BakeError` when the rig cannot be
    mapped."""
    try:
        auto = auto_map(armature_skeleton(obj), name=obj.name)
    except JointMapError as exc:
        raise BakeError(f"armature '{obj.name}' cannot be mapped onto SMPL-22: {exc}; "
                        f"give it a bone map in its custom property {PROP_KEY}.bone_map") from None
    bone_map = dict(auto.joint_map.joints)  # joints the rig lacks: points between its bones
    if not isinstance(bone_map["pelvis"], str):
        raise BakeError(f"armature '{obj.name}' has no hip bone to carry the root motion; "
                        f"map one in its custom property {PROP_KEY}.bone_map")
    return auto, bone_map


def rig_bone_map(obj: bpy.types.Object | None) -> dict | None:
    """How ``obj`` receives SMPL motion: None for an SMPL-22 armature (bone names match, direct
    conversion), else SMPL joint -> bone name for retargeting.

    The map is the one stored on the armature (``obj["pgt2m"]["bone_map"]``, JSON, editable),
    else the engine's automatic map (:func:`detect_bone_map`), which is then stored there so the
    user can adjust it. Raises :class:`BakeError` with a one-line reason when neither fits.
    """
    if obj is None or obj.type != "ARMATURE":
        raise BakeError("cannot bake onto no armature: select an armature or let the bake create one")
    names = [b.name for b in obj.data.bones]
    record = obj.get(PROP_KEY)
    stored = record.get("bone_map") if record is not None else None
    if stored:
        try:
            bone_map = json.loads(stored)
        except (TypeError, json.JSONDecodeError):
            raise BakeError(f"armature '{obj.name}': its {PROP_KEY}.bone_map is not valid JSON") from None
        problem = onto_rig.check_bone_map(bone_map, names) if isinstance(bone_map, dict) else "it is not a JSON object"
        if problem:
            raise BakeError(f"armature '{obj.name}': {problem}")
        return bone_map
    if is_smpl_armature(obj):
        return None
    auto, bone_map = detect_bone_map(obj)
    obj[PROP_KEY] = {"rig": f"auto (confidence {auto.confidence:.2f})", "bone_map": json.dumps(bone_map, indent=1)}
    return bone_map


def _smpl_channels(obj, rot, trans):
    """Bone names, rotation values ``(K, n, 4)`` and root location ``(K, 3)`` for an SMPL rig."""
    return list(JOINT_NAMES), smpl_to_bone_space(rot, bone_rest_quats(obj)), root_locations(obj, trans)


def joint_points(obj, bone_map) -> np.ndarray:
    """The SMPL joints' rest positions ``(22, 3)`` on ``obj`` (armature space) through its map."""
    heads = {b.name: np.array(tuple(b.head_local)) for b in obj.data.bones}
    tails = {b.name: np.array(tuple(b.tail_local)) for b in obj.data.bones}
    return onto_rig.joint_points(bone_map, heads, tails)


def _retarget_channels(obj, bone_map, rot, trans, rest_offsets, scale_root):
    """The same for another rig, through its bone map (see ``onto_rig``)."""
    bones = sorted(obj.data.bones, key=lambda b: len(b.parent_recursive))  # parents first
    index = {b.name: i for i, b in enumerate(bones)}
    parents = np.array([index[b.parent.name] if b.parent else -1 for b in bones])
    rest = np.array([tuple(b.matrix_local.to_quaternion()) for b in bones])
    joint_bone = {j: index[b] for j, b in bone_map.items() if isinstance(b, str)}
    basis, loc, keyed = onto_rig.retarget(rot, trans, rest_offsets, parents, rest, joint_points(obj, bone_map),
                                          joint_bone, scale_root)
    keep = np.flatnonzero(keyed)
    root = index[bone_map["pelvis"]]
    order = [root] + [i for i in keep if i != root]  # the root first: it also gets the location curves
    return [bones[i].name for i in order], basis[:, order], loc


def _control_channels(obj, rig, bone_map, rot, trans, rest_offsets, scale_root):
    """The same for a control rig's FK controls (see ``control_rig``): the deform bones' targets
    come from the retarget, the control values from solving the rig towards them."""
    bones = list(obj.data.bones)
    index = {b.name: i for i, b in enumerate(bones)}
    rest = np.array([tuple(b.matrix_local.to_quaternion()) for b in bones])
    points = joint_points(obj, bone_map)
    joint_bone = {j: index[d] for level in rig.levels for j, _, d in level}
    by_bone = onto_rig.target_rotations(rot, rest_offsets, rest, points, joint_bone)
    targets = {j: by_bone[b] for j, b in joint_bone.items()}
    heads = np.array(tuple(bones[joint_bone["pelvis"]].head_local)) + onto_rig.root_offset(trans, rest_offsets, points,
                                                                                           scale_root)
    names, values, loc = control_rig.solve(obj, rig, targets, heads)
    return names, qcontinuous(values, axis=0), loc


def bake_clip(
    obj: bpy.types.Object,
    clip: MotionClip,
    scene: bpy.types.Scene,
    settings: dict[str, Any] | None = None,
    name: str | None = None,
    in_place: bool = False,
    scale_root: bool = True,
) -> BakeResult:
    """Write ``clip`` onto the armature ``obj`` as a new active Action.

    An SMPL-22 armature takes the rotations directly (converted into each bone's rest frame);
    another rig is retargeted through its bone map (:func:`rig_bone_map`); a generated Rigify
    control rig gets the keys on its FK controls (:mod:`.control_rig`). The clip's world
    frame is the armature object's space: at the origin without transform the bone heads land
    on the clip's joints; a moved or rotated armature carries the motion along, just as moving
    it after the bake would.

    Keys go on every scene frame from ``scene.frame_start``, resampled from the clip's rate to
    the scene's (slerp for rotations, linear for the root), and the scene's frame range is set
    to them. An action the armature already had is kept (muted NLA track and fake user).
    ``settings``: generation settings stored on the action with the clip's provenance.
    ``in_place``: the root stays over its first position on the ground plane (height and
    rotation kept); ``scale_root``: a mapped rig's root path is scaled to its leg length.
    """
    if obj is None or obj.type != "ARMATURE":
        rig_bone_map(obj)  # the one-line BakeError for that
    with _restored_on_error(obj, scene):
        bone_map = rig_bone_map(obj)
        rot, trans = resample(clip.rotations, clip.root_translation, clip.fps, scene_fps(scene))
        if in_place:
            trans = trans.copy()
            trans[:, :2] = trans[:1, :2]  # Z up: the ground plane is X-Y
        kept = actions.keep_existing_action(obj)  # first: a control rig is solved without it
        notes = [kept] if kept else []
        rig = control_rig.find_controls(obj, bone_map) if bone_map is not None else None
        if bone_map is None:
            names, basis, loc = _smpl_channels(obj, rot, trans)
        elif rig is None:
            names, basis, loc = _retarget_channels(obj, bone_map, rot, trans, clip.rest_offsets, scale_root)
        else:
            names, basis, loc = _control_channels(obj, rig, bone_map, rot, trans, clip.rest_offsets, scale_root)
        frames = scene.frame_start + np.arange(len(rot), dtype=np.float64)
        result = _write_action(obj, clip, scene, settings, name, names, basis, loc, frames, rig)
        if bone_map is not None:
            notes.append(f"retargeted onto '{obj.name}' through its bone map ({PROP_KEY}.bone_map)")
        if rig is not None:
            notes.append(f"'{obj.name}' is a control rig: keyed on its FK controls, IK/FK switches set to FK")
        elif bone_map is not None and control_rig.is_control_rig(obj):
            notes.append(f"'{obj.name}' is a generated control rig (ORG-/MCH- bones) without FK controls for every "
                         "mapped bone: its controls override these keys; bake onto its metarig or deform skeleton instead")
        result.notes[:0] = notes
        return result


@contextlib.contextmanager
def _restored_on_error(obj: bpy.types.Object, scene: bpy.types.Scene) -> Iterator[None]:
    """A bake that fails half-way leaves the scene as it was: its new action removed, the
    previous action (and slot) back in place, no new NLA track, the frame range and the rig's
    stored record as before."""
    ad = obj.animation_data
    old_action = ad.action if ad is not None else None
    old_slot = getattr(ad, "action_slot", None) if ad is not None else None
    old_fake = old_action.use_fake_user if old_action is not None else False
    tracks = len(ad.nla_tracks) if ad is not None else 0
    record = _as_plain(obj.get(PROP_KEY))
    existing = set(bpy.data.actions)
    frame_range = (scene.frame_start, scene.frame_end)
    try:
        yield
    except BaseException:
        for action in set(bpy.data.actions) - existing:
            bpy.data.actions.remove(action)
        ad = obj.animation_data
        if ad is not None:
            while len(ad.nla_tracks) > tracks:
                ad.nla_tracks.remove(ad.nla_tracks[-1])
            ad.action = old_action
            if old_slot is not None and hasattr(ad, "action_slot"):
                ad.action_slot = old_slot
        if old_action is not None:
            old_action.use_fake_user = old_fake
        if _as_plain(obj.get(PROP_KEY)) != record:  # only when changed: scripts may hold the group
            if record is None:
                obj.pop(PROP_KEY, None)
            else:
                obj[PROP_KEY] = record
        scene.frame_start, scene.frame_end = frame_range
        raise


def _as_plain(value: Any) -> Any:
    """An ID property group as a plain dict (a copy), other values as they are."""
    return value.to_dict() if hasattr(value, "to_dict") else value


def _write_action(obj, clip, scene, settings, name, names, basis, loc, frames, rig) -> BakeResult:
    channels = actions.new_action_for(obj, name or action_name_for(clip))
    for j, bone_name in enumerate(names):
        pb = obj.pose.bones[bone_name]
        # Unkeyed channels left over from posing would offset the bake: only rotations (and the
        # root's location) are animated.
        pb.scale = (1.0, 1.0, 1.0)
        if j:
            pb.location = (0.0, 0.0, 0.0)
        if pb.rotation_mode in ("QUATERNION", "AXIS_ANGLE"):
            pb.rotation_mode, path, values = "QUATERNION", pb.path_from_id("rotation_quaternion"), basis[:, j]
        else:  # an Euler bone stays Euler (its other actions key Euler angles), without flips
            path, values = pb.path_from_id("rotation_euler"), _eulers(basis[:, j], pb.rotation_mode)
        for i in range(values.shape[1]):
            actions.write_keys(channels.fcurve(path, i, bone_name), frames, values[:, i])
    root_path = obj.pose.bones[names[0]].path_from_id("location")
    for i in range(3):
        actions.write_keys(channels.fcurve(root_path, i, names[0]), frames, loc[:, i])
    for bone_name in rig.switches if rig is not None else []:
        path = obj.pose.bones[bone_name].path_from_id(f'["{control_rig.FK_SWITCH}"]')
        actions.write_keys(channels.fcurve(path, 0, bone_name), frames[:1], np.ones(1))

    if clip.generation.get("loop"):
        _make_cyclic(channels, root_path)
    action = channels.action
    action[PROP_KEY] = generation_record(clip, settings)
    action.use_frame_range = True
    action.frame_start, action.frame_end = frames[0], frames[-1]
    actions.assign_action(obj, channels)
    scene.frame_start, scene.frame_end = int(frames[0]), int(frames[-1])
    return BakeResult(action, int(frames[0]), int(frames[-1]))


def _make_cyclic(channels: actions.ActionChannels, root_path: str) -> None:
    """A loop's F-curves repeat forever (Cycles modifier); the root's location carries on from
    each cycle's end (repeat with offset), so a walk cycle keeps walking. A loop's closing frame
    has its first frame's height, so only the ground travel accumulates."""
    for fc in channels.fcurves:
        mod = fc.modifiers.new("CYCLES")
        if fc.data_path == root_path:
            mod.mode_before = mod.mode_after = "REPEAT_OFFSET"


def _eulers(quats: np.ndarray, mode: str) -> np.ndarray:
    """Quaternions ``(K, 4)`` as Euler angles ``(K, 3)`` in ``mode``, each frame's the closest to
    the previous frame's."""
    out, previous = np.empty((len(quats), 3)), None
    for i, q in enumerate(quats):
        e = Quaternion(q).to_euler(mode) if previous is None else Quaternion(q).to_euler(mode, previous)
        out[i], previous = tuple(e), e
    return out


def read_pose(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph | None = None) -> np.ndarray:
    """The armature's current evaluated pose as SMPL local rotations ``(22, 4)``.

    An SMPL-22 armature is read directly; another rig through its bone map (stored or the
    automatic map, as the bake uses). Raises :class:`BakeError` for a rig that cannot be mapped.
    """
    if obj is None or obj.type != "ARMATURE":
        raise BakeError("the active object is not an armature")
    try:
        bone_map = rig_bone_map(obj)
    except BakeError as exc:
        raise BakeError(f"cannot read an SMPL pose: {exc}") from None
    lacking = [n for n in JOINT_NAMES if bone_map is not None and not isinstance(bone_map[n], str)]
    if lacking:
        raise BakeError(f"cannot read an SMPL pose: armature '{obj.name}' has no bone for {', '.join(lacking)}")
    names = list(JOINT_NAMES) if bone_map is None else [bone_map[n] for n in JOINT_NAMES]
    ev = obj.evaluated_get(depsgraph) if depsgraph is not None else obj
    pose = np.array([np.array(ev.pose.bones[n].matrix.to_3x3()) for n in names])
    pose /= np.linalg.norm(pose, axis=1, keepdims=True)  # drop any pose scale, keep the rotation
    rest = np.array([np.array(obj.data.bones[n].matrix_local.to_3x3()) for n in names])
    if bone_map is None:
        return smpl_from_pose_matrices(pose, rest, PARENTS)
    return onto_rig.smpl_from_rig_pose(quat_from_matrix(pose), quat_from_matrix(rest), joint_points(obj, bone_map),
                                       {n: j for j, n in enumerate(JOINT_NAMES)}, REST_OFFSETS)


def world_joint_positions(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph) -> np.ndarray:
    """World positions ``(22, 3)`` of the SMPL bones' heads in the evaluated pose."""
    ev = obj.evaluated_get(depsgraph)
    mw = ev.matrix_world
    return np.array([tuple(mw @ ev.pose.bones[n].head) for n in JOINT_NAMES])
