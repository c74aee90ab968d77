"""The SMPL-22 armature and its body (the user's SMPL mesh, or a mannequin) in a scene.

Bones point from each joint to its child, as animators expect to see them; the rest pose is the
canonical T-pose (docs/skeleton.md), so a local rotation means the same on any SMPL-topology rig.
"""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Vector

from pgt2m_engine.motion.kinematics import children_of, rest_positions
from pgt2m_engine.motion.skeleton import JOINT_INDEX, JOINT_NAMES, PARENTS, REST_OFFSETS

from . import smpl_model
from .record import PROP_KEY

ARMATURE_NAME = "PG-T2M SMPL"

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


