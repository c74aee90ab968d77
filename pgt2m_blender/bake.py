"""The SMPL-22 armature and baking a :class:`MotionClip` onto it, or onto another rig through a
bone map (``retarget``), as a new Action.

Plain functions on bpy data (the operators stay thin, Rigify style). Bones point from each joint
to its child, as animators expect to see them; rotations are converted into each bone's rest
frame (``resample.smpl_to_bone_space``), so the joint positions equal the clip's whatever the
bone rolls are.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import bpy
import numpy as np
from mathutils import Vector

from pgt2m_engine.clip import MotionClip
from pgt2m_engine.kinematics import children_of, rest_positions
from pgt2m_engine.rotations import quat_from_matrix
from pgt2m_engine.skeleton import JOINT_INDEX, JOINT_NAMES, PARENTS, REST_OFFSETS

from . import actions, retarget, smpl_model
from .resample import resample, smpl_from_pose_matrices, smpl_to_bone_space

ARMATURE_NAME = "PG-T2M SMPL"
PROP_KEY = "pgt2m"  # custom property group on Actions and armatures
MAX_NAME = 63  # Blender 4.x ID names are at most 63 bytes

# Bones with several children point at the one that continues the chain.
_CHAIN_CHILD = {"pelvis": "spine1", "spine3": "neck"}
# Leaf bones (no child joint to point at): direction and length in metres.
_LEAF_TAIL = {
    "head": ((0.0, 0.0, 1.0), 0.20),  # the head joint is the skull base; this reaches the crown
    "left_foot": ((0.0, -1.0, 0.0), 0.05),
    "right_foot": ((0.0, -1.0, 0.0), 0.05),
    "left_wrist": ((1.0, 0.0, 0.0), 0.10),
    "right_wrist": ((-1.0, 0.0, 0.0), 0.10),
}


class BakeError(ValueError):
    """Input the bake cannot use; the message is one line for an operator report."""


@dataclass
class BakeResult:
    """What a bake made: the action, its first and last scene frame, and notes for the user."""

    action: bpy.types.Action
    frame_start: int
    frame_end: int
    notes: list[str] = field(default_factory=list)


def rest_layout(rest_offsets: np.ndarray = REST_OFFSETS) -> tuple[np.ndarray, np.ndarray]:
    """Bone heads and tails ``(22, 3)`` in armature space for a rest T-pose."""
    heads = rest_positions(np.asarray(rest_offsets, dtype=np.float64), PARENTS)
    kids = children_of(PARENTS)
    tails = np.empty_like(heads)
    for j, name in enumerate(JOINT_NAMES):
        if name in _CHAIN_CHILD:
            tails[j] = heads[JOINT_INDEX[_CHAIN_CHILD[name]]]
        elif len(kids[j]) == 1:
            tails[j] = heads[kids[j][0]]
        else:
            direction, length = _LEAF_TAIL[name]
            tails[j] = heads[j] + length * np.asarray(direction)
    return heads, tails


def create_smpl_armature(
    context: bpy.types.Context, rest_offsets: np.ndarray = REST_OFFSETS, name: str = ARMATURE_NAME, mannequin: bool = True
) -> bpy.types.Object:
    """A new SMPL-22 armature object at the origin, linked to the active collection and made active.

    ``mannequin``: also a simple skinned body mesh (one tapered tube per bone), so the motion
    shows in renders, which never draw bones.
    """
    if context.object is not None and context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    heads, tails = rest_layout(rest_offsets)
    data = bpy.data.armatures.new(name)
    data.display_type = "OCTAHEDRAL"
    obj = bpy.data.objects.new(name, data)
    obj.show_in_front = True
    context.collection.objects.link(obj)
    for other in context.view_layer.objects.selected:
        other.select_set(False)
    context.view_layer.objects.active = obj
    obj.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        bones = []
        for j, bone_name in enumerate(JOINT_NAMES):
            eb = data.edit_bones.new(bone_name)
            eb.head = Vector(heads[j])
            eb.tail = Vector(tails[j])
            direction = tails[j] - heads[j]
            # Vertical bones get their Z axis forward, horizontal ones up: rotating about local X
            # then bends knees, elbows and the spine the way rigs usually do.
            up = (0.0, -1.0, 0.0) if abs(direction[2]) > 0.7 * np.linalg.norm(direction) else (0.0, 0.0, 1.0)
            eb.align_roll(Vector(up))
            bones.append(eb)
        for j, p in enumerate(PARENTS):
            if p >= 0:
                bones[j].parent = bones[p]
                bones[j].use_connect = bool(np.allclose(tails[p], heads[j], atol=1e-6))
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    for pb in obj.pose.bones:
        pb.rotation_mode = "QUATERNION"
    obj[PROP_KEY] = {"rig": "smpl22"}
    if mannequin:
        _add_mannequin(context, obj, heads, tails)
    return obj


def add_body(context: bpy.types.Context, arm: bpy.types.Object, smpl_dir: str = "") -> tuple[str, str]:
    """Skin a body onto the new SMPL armature ``arm``: the user's SMPL mesh when ``smpl_dir`` holds
    a model file, else the mannequin. Returns (report level, one-line note saying which and why).
    """
    heads = np.array([tuple(arm.data.bones[n].head_local) for n in JOINT_NAMES])
    tails = np.array([tuple(arm.data.bones[n].tail_local) for n in JOINT_NAMES])
    if not smpl_dir:
        _add_mannequin(context, arm, heads, tails)
        return "INFO", "mannequin body: no SMPL model folder in the add-on's preferences"
    path = smpl_model.find_model_file(smpl_dir)
    if path is None:
        _add_mannequin(context, arm, heads, tails)
        return "INFO", f"mannequin body: no SMPL_NEUTRAL/MALE/FEMALE .npz or .pkl in {smpl_dir}"
    try:
        model = smpl_model.load_model(path)
    except smpl_model.SmplModelError as exc:
        _add_mannequin(context, arm, heads, tails)
        return "WARNING", f"mannequin body: {exc}"
    _add_smpl_mesh(context, arm, model, smpl_model.fit_vertices(model, heads))
    return "INFO", f"SMPL body from {path.name}"


def _add_smpl_mesh(context: bpy.types.Context, arm: bpy.types.Object, model: "smpl_model.SmplModel",
                   verts: np.ndarray) -> bpy.types.Object:
    """The SMPL mesh at ``verts`` (armature space), linear-blend skinned to the 22 bones."""
    mesh = bpy.data.meshes.new(f"{arm.name} SMPL body")
    mesh.from_pydata(verts.tolist(), [], model.faces.tolist())
    mesh.polygons.foreach_set("use_smooth", np.ones(len(mesh.polygons), dtype=bool))
    mesh.update()
    body = bpy.data.objects.new(mesh.name, mesh)
    context.collection.objects.link(body)
    body.parent = arm
    weights = smpl_model.body_weights(model)
    for j, name in enumerate(JOINT_NAMES):
        vg = body.vertex_groups.new(name=name)
        for i in np.flatnonzero(weights[:, j] > 1e-4):  # SMPL's weights are sparse: ~4 bones a vertex
            vg.add([int(i)], float(weights[i, j]), "REPLACE")
    mod = body.modifiers.new("Armature", "ARMATURE")
    mod.object = arm
    return body


# Tube radius (metres) at the head and tail of each bone, by name without the side prefix.
_RADII = {
    "pelvis": (0.12, 0.11), "hip": (0.075, 0.05), "knee": (0.05, 0.038), "ankle": (0.035, 0.03),
    "foot": (0.03, 0.02), "spine1": (0.11, 0.11), "spine2": (0.11, 0.12), "spine3": (0.12, 0.07),
    "neck": (0.05, 0.05), "head": (0.09, 0.08), "collar": (0.04, 0.045), "shoulder": (0.045, 0.037),
    "elbow": (0.035, 0.028), "wrist": (0.03, 0.02),
}
_TUBE_SIDES = 10


def _add_mannequin(context: bpy.types.Context, arm: bpy.types.Object, heads: np.ndarray, tails: np.ndarray) -> bpy.types.Object:
    """A low-poly body: a capped tube per bone, each rigidly skinned (weight 1) to its bone."""
    verts: list[np.ndarray] = []
    faces: list[tuple[int, ...]] = []
    groups: list[tuple[str, range]] = []
    angle = np.linspace(0.0, 2.0 * np.pi, _TUBE_SIDES, endpoint=False)
    for j, name in enumerate(JOINT_NAMES):
        r0, r1 = _RADII[name.removeprefix("left_").removeprefix("right_")]
        axis = tails[j] - heads[j]
        length = np.linalg.norm(axis)
        a = axis / length
        helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = np.cross(a, helper)
        u /= np.linalg.norm(u)
        v = np.cross(a, u)
        ring = np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * v
        # The tube overlaps its joints a little so neighbouring tubes do not gap when bent.
        base = sum(len(x) for x in verts)
        block = np.concatenate([heads[j] - 0.3 * r0 * a + r0 * ring, tails[j] + 0.3 * r1 * a + r1 * ring,
                                [heads[j] - r0 * a], [tails[j] + r1 * a]])
        verts.append(block)
        n = _TUBE_SIDES
        for i in range(n):
            k = (i + 1) % n
            faces.append((base + i, base + k, base + n + k, base + n + i))
            faces.append((base + 2 * n, base + k, base + i))
            faces.append((base + 2 * n + 1, base + n + i, base + n + k))
        groups.append((name, range(base, base + len(block))))
    mesh = bpy.data.meshes.new(f"{arm.name} body")
    mesh.from_pydata([tuple(p) for p in np.concatenate(verts)], [], faces)
    mesh.update()
    body = bpy.data.objects.new(mesh.name, mesh)
    context.collection.objects.link(body)
    body.parent = arm
    for name, idx in groups:
        vg = body.vertex_groups.new(name=name)
        vg.add(list(idx), 1.0, "REPLACE")
    mod = body.modifiers.new("Armature", "ARMATURE")
    mod.object = arm
    return body


def is_smpl_armature(obj: bpy.types.Object | None) -> bool:
    """True for an armature object that has a bone for every SMPL-22 joint name."""
    return obj is not None and obj.type == "ARMATURE" and all(n in obj.data.bones for n in JOINT_NAMES)


def bone_rest_quats(obj: bpy.types.Object) -> np.ndarray:
    """``(22, 4)`` armature-space rest orientations (w, x, y, z) of the SMPL bones."""
    return np.array([tuple(obj.data.bones[n].matrix_local.to_quaternion()) for n in JOINT_NAMES])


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


def action_name_for(clip: MotionClip) -> str:
    """A readable action name from the prompt (Blender adds .001 etc. on clashes)."""
    text = " ".join(clip.text.split()) or "motion"
    return f"PG-T2M {text}"[:MAX_NAME].rstrip()


def generation_record(clip: MotionClip, settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """The custom properties stored on a baked action, enough to reproduce it.

    List values go in as JSON strings: ID properties hold lists of numbers, not of strings.
    """
    record: dict[str, Any] = {
        "prompt": clip.text,
        "sub_actions": json.dumps(list(clip.sub_actions)),
        "guides": json.dumps(clip.guides),
        "generation": json.dumps(clip.generation),
        "seed": int(clip.seed),
        "model": clip.model,
        "clip_fps": float(clip.fps),
        "clip_frames": int(clip.num_frames),
    }
    for key, value in (settings or {}).items():
        record[key] = json.dumps(value) if isinstance(value, (list, dict)) else value
    return record


def stored_generation(action: bpy.types.Action | None) -> dict[str, Any] | None:
    """What :func:`generation_record` stored on a baked action, parsed back (None when it has no
    record): prompt, seconds, seed, guidance/steps/sampler/durations (None when not recorded),
    sub_actions, picks ``{index: pose id}`` and pick_sources ``{index: source}``.

    Raises :class:`BakeError` for a record that was edited into something unreadable.
    """
    record = action.get(PROP_KEY) if action is not None else None
    if record is None or not hasattr(record, "to_dict") or "prompt" not in record:
        return None
    rec = record.to_dict()
    try:
        subs = json.loads(rec.get("sub_actions", "[]"))
        guides = json.loads(rec.get("guides", "[]"))
        # Picks as generated; a record without them (baked from a clip) has the guides' flags.
        picks = json.loads(rec["picks"]) if "picks" in rec else {
            str(i): g["pose"] for i, g in enumerate(guides) if g.get("picked")}
        picks = {int(k): int(v) for k, v in picks.items()}
        seconds = float(rec["seconds"]) if "seconds" in rec else float(rec["clip_frames"]) / float(rec["clip_fps"])
        out = {"prompt": str(rec["prompt"]), "seconds": seconds, "seed": int(rec.get("seed", 0)),
               "sub_actions": [str(t) for t in subs],
               "pick_sources": {i: str(guides[i].get("source", "")) if i < len(guides) else "" for i in picks}}
    except (TypeError, ValueError, KeyError, AttributeError, ZeroDivisionError) as exc:
        raise BakeError(f"action '{action.name}': its {PROP_KEY} record cannot be read "
                        f"({exc.__class__.__name__}: {exc})") from None
    if any(not 0 <= i < len(out["sub_actions"]) for i in picks):
        raise BakeError(f"action '{action.name}': its picks name sub-actions it does not list")
    out["picks"] = picks
    try:
        generation = json.loads(rec.get("generation", "{}"))
    except ValueError:
        generation = None
    if not isinstance(generation, dict):
        raise BakeError(f"action '{action.name}': its {PROP_KEY} record's generation settings cannot be read")
    for key in ("guidance", "steps", "sampler", "durations"):
        out[key] = generation.get(key, rec.get(key))  # older bakes stored them beside the record
    return out


def rig_bone_map(obj: bpy.types.Object | None) -> dict[str, str] | None:
    """How ``obj`` receives SMPL motion: None for an SMPL-22 armature (bone names match, direct
    conversion), else SMPL joint -> bone name for retargeting.

    The map is the one stored on the armature (``obj["pgt2m"]["bone_map"]``, JSON, editable),
    else a detected preset (Rigify deform bones, Mixamo), which is then stored there so the user
    can adjust it. Raises :class:`BakeError` with a one-line reason when neither fits.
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
        problem = retarget.check_bone_map(bone_map, names) if isinstance(bone_map, dict) else "it is not a JSON object"
        if problem:
            raise BakeError(f"armature '{obj.name}': {problem}")
        return bone_map
    if is_smpl_armature(obj):
        return None
    detected = retarget.detect_bone_map(names)
    if detected is None:
        raise BakeError(f"armature '{obj.name}' has neither SMPL-22 bones nor Rigify (DEF-) or Mixamo bone names; "
                        f"give it a bone map in its custom property {PROP_KEY}.bone_map")
    preset, bone_map = detected
    obj[PROP_KEY] = {"rig": preset, "bone_map": json.dumps(bone_map, indent=1)}
    return bone_map


def _smpl_channels(obj, rot, trans):
    """Bone names, rotation values ``(K, n, 4)`` and root location ``(K, 3)`` for an SMPL rig."""
    return list(JOINT_NAMES), smpl_to_bone_space(rot, bone_rest_quats(obj)), root_locations(obj, trans)


def _retarget_channels(obj, bone_map, rot, trans, rest_offsets):
    """The same for another rig, through its bone map (see ``retarget``)."""
    bones = sorted(obj.data.bones, key=lambda b: len(b.parent_recursive))  # parents first
    index = {b.name: i for i, b in enumerate(bones)}
    parents = np.array([index[b.parent.name] if b.parent else -1 for b in bones])
    rest = np.array([tuple(b.matrix_local.to_quaternion()) for b in bones])
    heads = np.array([tuple(b.head_local) for b in bones])
    basis, loc, keyed = retarget.retarget(rot, trans, rest_offsets, parents, rest, heads,
                                          {j: index[b] for j, b in bone_map.items()})
    keep = np.flatnonzero(keyed)
    root = index[bone_map["pelvis"]]
    order = [root] + [i for i in keep if i != root]  # the root first: it also gets the location curves
    return [bones[i].name for i in order], basis[:, order], loc


def bake_clip(
    obj: bpy.types.Object,
    clip: MotionClip,
    scene: bpy.types.Scene,
    settings: dict[str, Any] | None = None,
    name: str | None = None,
) -> BakeResult:
    """Write ``clip`` onto the armature ``obj`` as a new active Action.

    An SMPL-22 armature takes the rotations directly (converted into each bone's rest frame);
    another rig is retargeted through its bone map (:func:`rig_bone_map`). The clip's world
    frame is the armature object's space: at the origin without transform the bone heads land
    on the clip's joints; a moved or rotated armature carries the motion along, just as moving
    it after the bake would.

    Keys go on every scene frame from ``scene.frame_start``, resampled from the clip's rate to
    the scene's (slerp for rotations, linear for the root), and the scene's frame range is set
    to them. An action the armature already had is kept (muted NLA track and fake user).
    ``settings``: generation settings stored on the action with the clip's provenance.
    """
    bone_map = rig_bone_map(obj)
    rot, trans = resample(clip.rotations, clip.root_translation, clip.fps, scene_fps(scene))
    if bone_map is None:
        names, basis, loc = _smpl_channels(obj, rot, trans)
    else:
        names, basis, loc = _retarget_channels(obj, bone_map, rot, trans, clip.rest_offsets)
    frames = scene.frame_start + np.arange(len(rot), dtype=np.float64)

    notes = []
    kept = actions.keep_existing_action(obj)
    if kept:
        notes.append(kept)
    channels = actions.new_action_for(obj, name or action_name_for(clip))
    for j, bone_name in enumerate(names):
        pb = obj.pose.bones[bone_name]
        pb.rotation_mode = "QUATERNION"
        # Unkeyed channels left over from posing would offset the bake: only rotations (and the
        # root's location) are animated.
        pb.scale = (1.0, 1.0, 1.0)
        if j:
            pb.location = (0.0, 0.0, 0.0)
        path = pb.path_from_id("rotation_quaternion")
        for i in range(4):
            actions.write_keys(channels.fcurve(path, i, bone_name), frames, basis[:, j, i])
    root_path = obj.pose.bones[names[0]].path_from_id("location")
    for i in range(3):
        actions.write_keys(channels.fcurve(root_path, i, names[0]), frames, loc[:, i])

    action = channels.action
    action[PROP_KEY] = generation_record(clip, settings)
    action.use_frame_range = True
    action.frame_start, action.frame_end = frames[0], frames[-1]
    actions.assign_action(obj, channels)
    scene.frame_start, scene.frame_end = int(frames[0]), int(frames[-1])
    if bone_map is not None:
        notes.append(f"retargeted onto '{obj.name}' through its bone map ({PROP_KEY}.bone_map)")
    return BakeResult(action, int(frames[0]), int(frames[-1]), notes)


def read_pose(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph | None = None) -> np.ndarray:
    """The armature's current evaluated pose as SMPL local rotations ``(22, 4)``.

    An SMPL-22 armature is read directly; another rig through its bone map (stored or a
    detected preset, as the bake uses). Raises :class:`BakeError` for a rig that has neither.
    """
    if obj is None or obj.type != "ARMATURE":
        raise BakeError("the active object is not an armature")
    try:
        bone_map = rig_bone_map(obj)
    except BakeError as exc:
        raise BakeError(f"cannot read an SMPL pose: {exc}") from None
    names = list(JOINT_NAMES) if bone_map is None else [bone_map[n] for n in JOINT_NAMES]
    ev = obj.evaluated_get(depsgraph) if depsgraph is not None else obj
    pose = np.array([np.array(ev.pose.bones[n].matrix.to_3x3()) for n in names])
    pose /= np.linalg.norm(pose, axis=1, keepdims=True)  # drop any pose scale, keep the rotation
    rest = np.array([np.array(obj.data.bones[n].matrix_local.to_3x3()) for n in names])
    if bone_map is None:
        return smpl_from_pose_matrices(pose, rest, PARENTS)
    heads = np.array([tuple(obj.data.bones[n].head_local) for n in names])
    return retarget.smpl_from_rig_pose(quat_from_matrix(pose), quat_from_matrix(rest), heads,
                                       {n: j for j, n in enumerate(JOINT_NAMES)}, REST_OFFSETS)


def world_joint_positions(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph) -> np.ndarray:
    """World positions ``(22, 3)`` of the SMPL bones' heads in the evaluated pose."""
    ev = obj.evaluated_get(depsgraph)
    mw = ev.matrix_world
    return np.array([tuple(mw @ ev.pose.bones[n].head) for n in JOINT_NAMES])
