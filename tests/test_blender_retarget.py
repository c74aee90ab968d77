"""Retargeting onto Rigify-like and Mixamo-like armatures built here: bigger than SMPL, arms in an
A-pose, random bone rolls, extra bones between and below the mapped ones."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from blender_helpers import addon, empty_scene, require_bpy, wavy_clip  # noqa: F401 (addon: autouse fixture)

bpy = require_bpy()

from mathutils import Vector  # noqa: E402

from pgt2m_engine.motion.kinematics import rest_positions  # noqa: E402
from pgt2m_engine.motion.skeleton import JOINT_INDEX, JOINT_NAMES, PARENTS, REST_OFFSETS  # noqa: E402

from pgt2m_blender import bake, errors, onto_rig  # noqa: E402

SCALE = 1.15
A_POSE = np.radians(40)
END_JOINTS = ("left_wrist", "right_wrist", "left_ankle", "right_ankle", "left_foot", "right_foot", "head")


def _rig_layout() -> np.ndarray:
    """SMPL rest joints scaled up, arms lowered by A_POSE about the shoulders."""
    pos = rest_positions(REST_OFFSETS, PARENTS) * SCALE
    for side, sign in (("left", 1.0), ("right", -1.0)):
        pivot = pos[JOINT_INDEX[f"{side}_shoulder"]]
        c, s = np.cos(sign * A_POSE), np.sin(sign * A_POSE)
        rot_y = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        for j in (f"{side}_elbow", f"{side}_wrist"):
            pos[JOINT_INDEX[j]] = pivot + rot_y @ (pos[JOINT_INDEX[j]] - pivot)
    return pos


def _build(name: str, bone_map: dict[str, str], split: dict[str, str], extra_root: str | None,
           leaves: dict[str, str]) -> bpy.types.Object:
    """An armature with ``bone_map``'s bones at the rig layout.

    ``split``: joint -> extra bone name that takes the second half of that joint's bone (as
    Rigify's DEF-thigh.L.001); ``extra_root``: an unmapped root bone above the pelvis bone;
    ``leaves``: joint -> an unmapped leaf bone below it (finger, head top).
    """
    pos = _rig_layout()
    rng = np.random.default_rng(1)
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    bpy.context.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    eb = data.edit_bones
    if extra_root:
        root = eb.new(extra_root)
        root.head, root.tail = (0, 0, 0), (0, 0.3, 0)
    last = {}  # joint -> the bone its children attach to
    for j, joint in enumerate(JOINT_NAMES):
        child = onto_rig.CHAIN_CHILD.get(joint)
        head = pos[j]
        tail = pos[JOINT_INDEX[child]] if child else head + np.array([0.0, -0.08, 0.05])
        parent = last.get(JOINT_NAMES[PARENTS[j]]) if PARENTS[j] >= 0 else (eb[extra_root] if extra_root else None)
        b = eb.new(bone_map[joint])
        b.head, b.tail, b.parent = Vector(head), Vector(tail if joint not in split else (head + tail) / 2), parent
        b.roll = float(rng.uniform(-np.pi, np.pi))  # rolls unrelated to SMPL's frames
        last[joint] = b
        if joint in split:
            b2 = eb.new(split[joint])
            b2.head, b2.tail, b2.parent, b2.use_connect = Vector((head + tail) / 2), Vector(tail), b, True
            b2.roll = float(rng.uniform(-np.pi, np.pi))
            last[joint] = b2
    for joint, leaf in leaves.items():
        b = eb.new(leaf)
        h = pos[JOINT_INDEX[joint]]
        b.head, b.tail, b.parent = Vector(h + (0, 0, 0.1)), Vector(h + (0, 0, 0.2)), last[joint]
    bpy.ops.object.mode_set(mode="OBJECT")
    return obj


RIGS = Path(__file__).parent / "data" / "rigs"


def _fixture_names(rig: str) -> dict[str, str]:
    """SMPL joint -> bone name, from a naming fixture's hand-written map (tests/data/rigs)."""
    return json.loads((RIGS / f"{rig}.map.json").read_text())["joints"]


def _mixamo() -> bpy.types.Object:
    names = _fixture_names("mixamo")
    return _build("mixamo", names, {}, None, {"head": "mixamorig:HeadTop_End", "left_wrist": "mixamorig:LeftHandIndex1"})


def _rigify() -> bpy.types.Object:
    names = _fixture_names("rigify_deform")
    return _build("rigify", names, {"neck": "DEF-spine.005", "left_hip": "DEF-thigh.L.001", "right_hip": "DEF-thigh.R.001"},
                  "root", {"left_wrist": "DEF-f_index.01.L"})


def _unreal() -> bpy.types.Object:
    names = _fixture_names("ue5_manny")
    return _build("unreal", names, {"left_shoulder": "upperarm_twist_01_l", "right_shoulder": "upperarm_twist_01_r"},
                  "root", {"left_wrist": "index_metacarpal_l", "head": "head_end"})


@pytest.mark.parametrize("make", [_mixamo, _rigify, _unreal], ids=["mixamo", "rigify", "unreal"])
def test_hands_and_feet_follow_the_clip(make):
    scene = empty_scene(bpy, fps=20)
    clip = wavy_clip(frames=41)
    obj = make()
    result = bake.bake_clip(obj, clip, scene)
    assert any("retargeted" in n for n in result.notes)
    bone_map = json.loads(obj["pgt2m"]["bone_map"])
    assert set(bone_map) == set(JOINT_NAMES)
    # The rig is SMPL scaled by SCALE, so the leg-length scale maps every joint to SCALE x clip.
    expected = clip.positions() * SCALE
    for i in (0, 11, 25, 40):
        scene.frame_set(1 + i)
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        for joint in END_JOINTS:
            got = np.array(ev.matrix_world @ ev.pose.bones[bone_map[joint]].head)
            err = np.linalg.norm(got - expected[i, JOINT_INDEX[joint]])
            assert err < 2e-3, f"frame {i} {joint}: {err * 1000:.1f} mm off"


def test_rest_alignment_keeps_a_pose_rig_in_t_pose_for_identity_motion():
    """An A-pose rig receiving SMPL's rest pose must stand in a T-pose (arms horizontal)."""
    scene = empty_scene(bpy, fps=20)
    clip = wavy_clip(frames=2)
    clip.rotations[:] = (1.0, 0.0, 0.0, 0.0)
    obj = _mixamo()
    bake.bake_clip(obj, clip, scene)
    scene.frame_set(1)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    shoulder = np.array(ev.pose.bones["mixamorig:LeftArm"].head)
    wrist = np.array(ev.pose.bones["mixamorig:LeftHand"].head)
    assert abs(wrist[2] - shoulder[2]) < 1e-4 and wrist[0] > shoulder[0] + 0.4


def test_edited_and_broken_bone_maps():
    scene = empty_scene(bpy, fps=20)
    obj = _mixamo()
    bake.bake_clip(obj, wavy_clip(frames=3), scene)
    record = obj["pgt2m"]
    bone_map = json.loads(record["bone_map"])
    bone_map["left_wrist"] = "mixamorig:Nope"
    record["bone_map"] = json.dumps(bone_map)
    with pytest.raises(errors.BakeError, match="lacks: \\['mixamorig:Nope'\\]"):
        bake.bake_clip(obj, wavy_clip(frames=3), scene)
    record["bone_map"] = "{not json"
    with pytest.raises(errors.BakeError, match="not valid JSON"):
        bake.bake_clip(obj, wavy_clip(frames=3), scene)


@pytest.mark.parametrize("make", [_mixamo, _rigify], ids=["mixamo", "rigify"])
def test_read_pose_through_the_bone_map_inverts_the_bake(make):
    """'Use current pose' on a mapped rig: its pose read back as SMPL rotations is the clip's."""
    scene = empty_scene(bpy, fps=20)
    clip = wavy_clip(frames=9)
    obj = make()
    bake.bake_clip(obj, clip, scene)
    scene.frame_set(6)
    got = bake.read_pose(obj, bpy.context.evaluated_depsgraph_get())
    dots = np.abs(np.sum(got * clip.rotations[5], axis=-1))  # q and -q are the same rotation
    assert dots.min() > 1 - 1e-5, JOINT_NAMES[int(np.argmin(dots))]


def test_read_pose_refuses_a_rig_without_a_map():
    empty_scene(bpy)
    obj = bpy.data.objects.new("rig", bpy.data.armatures.new("rig"))
    bpy.context.collection.objects.link(obj)
    with pytest.raises(errors.BakeError, match="cannot read an SMPL pose: armature 'rig' cannot be mapped onto SMPL-22: "):
        bake.read_pose(obj)


def _capsules(rig: bpy.types.Object, bones=None) -> None:
    """A cylinder on every bone (or on ``bones``), parented to it, so renders show the rig's pose
    (bones never render)."""
    import bmesh
    from mathutils import Matrix

    for bone in rig.data.bones if bones is None else bones:
        mesh = bpy.data.meshes.new(f"{bone.name} shape")
        bm = bmesh.new()
        radius = 0.05 if any(k in bone.name.lower() for k in ("spine", "pelvis", "hips", "neck")) else 0.032
        bmesh.ops.create_cone(bm, segments=10, radius1=radius, radius2=radius * 0.8, depth=bone.length, cap_ends=True)
        # along the bone's Y axis, from its head to its tail
        bmesh.ops.transform(bm, matrix=Matrix.Translation((0, bone.length / 2, 0)) @ Matrix.Rotation(-np.pi / 2, 4, "X"),
                            verts=bm.verts)
        bm.to_mesh(mesh)
        bm.free()
        obj = bpy.data.objects.new(mesh.name, mesh)
        bpy.context.scene.collection.objects.link(obj)
        obj.parent, obj.parent_type, obj.parent_bone = rig, "BONE", bone.name
        tail = rig.matrix_world @ bone.matrix_local @ Matrix.Translation((0, bone.length, 0))
        obj.matrix_parent_inverse = tail.inverted()  # bone parents hold their child at the tail
        obj.matrix_basis = rig.matrix_world @ bone.matrix_local


@pytest.mark.slow
@pytest.mark.parametrize("make", [_mixamo, _rigify, _unreal], ids=["mixamo", "rigify", "unreal"])
def test_bake_picture(make, tmp_path):
    """A generated motion baked onto a Rigify-named and a Mixamo-named rig, rendered (the docs'
    pictures: PGT2M_DOCS=docs .venv-bpy/bin/python -m pytest tests/test_blender_retarget.py -k picture)."""
    import os

    from blender_helpers import render_frame

    from pgt2m_engine.generate import Generator, Settings

    scene = empty_scene(bpy, fps=30)
    clip = Generator().generate("a person walks forward, then waves with the right hand", Settings(seconds=6.0, seed=0)).clip
    obj = make()
    bake.bake_clip(obj, clip, scene)
    _capsules(obj)
    out = Path(os.environ.get("PGT2M_DOCS", tmp_path)) / f"blender-bake-{obj.name}.png"
    render_frame(bpy, scene, obj, 150, out, size=360, pelvis=json.loads(obj["pgt2m"]["bone_map"])["pelvis"])
    img = np.array(bpy.data.images.load(str(out)).pixels[:]).reshape(360, 360, 4)[..., :3]
    assert img.std() > 0.05  # something is drawn


def test_mapping_slots_auto_fill_mirror_and_presets(tmp_path):
    """The Rig Mapping panel's slots read and write the one stored map; Auto-fill, Mirror, Save
    and Load work on it, and a preset for another rig is refused in one line."""
    from pgt2m_blender import mapping

    empty_scene(bpy, fps=20)
    obj = _unreal()
    assert bpy.ops.pgt2m.map_auto_fill() == {"FINISHED"}
    slots = obj.pgt2m_bones
    assert slots.left_wrist == "hand_l" and slots.pelvis == "pelvis"
    assert json.loads(obj["pgt2m"]["bone_map"])["left_wrist"] == "hand_l"  # one source of truth
    slots.right_wrist = ""
    slots.right_elbow = "lowerarm_l"  # a slip the mirror repairs
    assert bpy.ops.pgt2m.map_mirror() == {"FINISHED"}
    assert (slots.right_wrist, slots.right_elbow) == ("hand_r", "lowerarm_r")
    preset = tmp_path / "unreal.json"
    assert bpy.ops.pgt2m.map_save(filepath=str(preset)) == {"FINISHED"}
    saved = json.loads(preset.read_text())["joints"]
    bpy.ops.pgt2m.map_clear()
    assert slots.left_wrist == ""
    assert bpy.ops.pgt2m.map_load(filepath=str(preset)) == {"FINISHED"}
    assert mapping.stored_map(obj) == saved
    bake.bake_clip(obj, wavy_clip(frames=3), bpy.context.scene)  # the loaded preset bakes
    other = _mixamo()
    with pytest.raises(RuntimeError, match="names bones the armature lacks.*this preset is for another rig"):
        bpy.ops.pgt2m.map_load(filepath=str(preset))
    assert "bone_map" not in other.get("pgt2m", {})


def test_in_place_bake_keeps_the_root_over_its_start():
    scene = empty_scene(bpy, fps=20)
    clip = wavy_clip(frames=21)
    clip.root_translation[:, 0] += np.linspace(0, 2, 21)  # it travels 2 m along X
    obj = _mixamo()
    bake.bake_clip(obj, clip, scene, in_place=True)
    heads = []
    for f in (1, 11, 21):
        scene.frame_set(f)
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        heads.append(np.array(ev.matrix_world @ ev.pose.bones["mixamorig:Hips"].head))
    heads = np.array(heads)
    assert np.abs(heads[:, :2] - heads[0, :2]).max() < 1e-4  # no travel on the ground
    np.testing.assert_allclose(heads[:, 2], clip.root_translation[[0, 10, 20], 2] * SCALE, atol=2e-3)  # height kept


def test_a_rig_without_collars_or_toes_bakes_with_its_limbs_following():
    """Sparse rigs: the mapper places the missing collars and toes between bones, the bake sets
    the world rotation of every bone the rig has, so each limb segment points where the clip's does."""
    scene = empty_scene(bpy, fps=20)
    clip = wavy_clip(frames=11)
    obj = _mixamo()
    bpy.ops.object.mode_set(mode="EDIT")
    eb = obj.data.edit_bones
    for side in ("Left", "Right"):
        collar, toe = eb[f"mixamorig:{side}Shoulder"], eb[f"mixamorig:{side}ToeBase"]
        eb[f"mixamorig:{side}Arm"].parent = collar.parent
        eb.remove(collar)
        eb.remove(toe)
    bpy.ops.object.mode_set(mode="OBJECT")
    bake.bake_clip(obj, clip, scene)
    bone_map = json.loads(obj["pgt2m"]["bone_map"])
    assert "between" in bone_map["left_collar"] and "end_site" in bone_map["left_foot"]
    expected = clip.positions()
    for i in (0, 5, 10):
        scene.frame_set(1 + i)
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        for a, b in (("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"), ("right_knee", "right_ankle"),
                     ("spine3", "neck")):
            got = np.array(ev.pose.bones[bone_map[b]].head) - np.array(ev.pose.bones[bone_map[a]].head)
            want = expected[i, JOINT_INDEX[b]] - expected[i, JOINT_INDEX[a]]
            cos = got @ want / np.linalg.norm(got) / np.linalg.norm(want)
            assert cos > 0.9999, f"frame {i} {a}->{b}: cos {cos:.5f}"


def _generated_rigify() -> bpy.types.Object:
    """A real generated Rigify rig (Blender's own rigify add-on, ~700 control, mechanism and
    deform bones) from its human metarig."""
    import addon_utils

    addon_utils.enable("rigify", default_set=True)
    try:
        bpy.ops.object.armature_human_metarig_add()
        bpy.ops.pose.rigify_generate()
    except (AttributeError, RuntimeError) as exc:
        pytest.skip(f"rigify cannot generate here: {exc}")
    return bpy.context.active_object


def test_a_generated_rigify_rig_gets_the_motion_on_its_fk_controls():
    """The mapper finds the rig's DEF bones; the bake keys its FK controls (each in its own
    rotation mode) and its IK/FK switches, so the deform bones then follow the clip's bone
    directions and root path as on a plain rig."""
    from pgt2m_blender import actions

    scene = empty_scene(bpy, fps=20)
    rig = _generated_rigify()
    clip = wavy_clip(frames=11)
    result = bake.bake_clip(rig, clip, scene)
    bone_map = json.loads(rig["pgt2m"]["bone_map"])
    assert bone_map["left_elbow"] == "DEF-forearm.L" and bone_map["pelvis"] == "DEF-spine"
    assert any("keyed on its FK controls" in n for n in result.notes)
    paths = {fc.data_path for fc in actions.action_fcurves(rig)}
    assert {'pose.bones["upper_arm_fk.L"].rotation_quaternion', 'pose.bones["torso"].location',
            'pose.bones["shoulder.L"].rotation_euler', 'pose.bones["thigh_parent.R"]["IK_FK"]'} <= paths
    assert not [p for p in paths if "DEF-" in p or "ORG-" in p]
    assert rig.pose.bones["shoulder.L"].rotation_mode == "YXZ"  # Rigify's choice, kept

    expected = clip.positions()
    points = bake.joint_points(rig, bone_map)
    scale = onto_rig.leg_scale(points, rest_positions(clip.rest_offsets, PARENTS))
    pelvis = []
    for i in (0, 5, 10):
        scene.frame_set(1 + i)
        ev = rig.evaluated_get(bpy.context.evaluated_depsgraph_get())
        assert ev.pose.bones["upper_arm_parent.L"]["IK_FK"] == 1.0
        for a, b in onto_rig.CHAIN_CHILD.items():
            got = np.array(ev.pose.bones[bone_map[b]].head) - np.array(ev.pose.bones[bone_map[a]].head)
            want = expected[i, JOINT_INDEX[b]] - expected[i, JOINT_INDEX[a]]
            cos = got @ want / np.linalg.norm(got) / np.linalg.norm(want)
            assert cos > 0.9999, f"frame {i} {a}->{b}: cos {cos:.5f}"
        pelvis.append(np.array(ev.pose.bones[bone_map["pelvis"]].head))
    moved = clip.root_translation[[5, 10]] - clip.root_translation[0]
    assert np.allclose(np.array(pelvis[1:]) - pelvis[0], scale * moved, atol=1e-3)


@pytest.mark.slow
def test_rigify_control_rig_picture(tmp_path):
    """The docs' picture of a generated motion on a Rigify control rig (PGT2M_DOCS=docs ... -k picture)."""
    import os

    from blender_helpers import render_frame

    from pgt2m_engine.generate import Generator, Settings

    scene = empty_scene(bpy, fps=30)
    rig = _generated_rigify()
    clip = Generator().generate("a person walks forward, then waves with the right hand", Settings(seconds=6.0, seed=0)).clip
    bake.bake_clip(rig, clip, scene)

    def chain(name: str) -> str:  # DEF-upper_arm.L.001 and DEF-spine.005 belong to mapped chains
        return re.sub(r"\.\d{3}$", "", name)

    mapped = {chain(b) for b in json.loads(rig["pgt2m"]["bone_map"]).values() if isinstance(b, str)}
    _capsules(rig, [b for b in rig.data.bones if b.use_deform and chain(b.name) in mapped])  # no face or fingers
    out = Path(os.environ.get("PGT2M_DOCS", tmp_path)) / "blender-bake-rigify-control.png"
    render_frame(bpy, scene, rig, 150, out, size=360, pelvis="DEF-spine")
    img = np.array(bpy.data.images.load(str(out)).pixels[:]).reshape(360, 360, 4)[..., :3]
    assert img.std() > 0.05
