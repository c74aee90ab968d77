"""Baking clips onto the SMPL-22 armature in real bpy (background mode)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from blender_helpers import empty_scene, require_bpy, wavy_clip

bpy = require_bpy()

from pgt2m_engine.motion.kinematics import forward_kinematics  # noqa: E402
from pgt2m_engine.motion.skeleton import JOINT_NAMES, PARENTS  # noqa: E402

from pgt2m_blender import actions, armature, bake, errors, record  # noqa: E402
from pgt2m_engine.motion.clip_ops import resample, resampled_frame_count  # noqa: E402


def _positions_at(obj, scene, frame: int) -> np.ndarray:
    scene.frame_set(frame)
    return bake.world_joint_positions(obj, bpy.context.evaluated_depsgraph_get())


def test_rest_armature_matches_skeleton():
    scene = empty_scene(bpy)
    obj = armature.create_smpl_armature(bpy.context)
    assert armature.is_smpl_armature(obj)
    heads, _ = armature.rest_layout()
    got = _positions_at(obj, scene, scene.frame_start)
    np.testing.assert_allclose(got, heads, atol=1e-6)
    assert sorted(b.name for b in obj.data.bones) == sorted(JOINT_NAMES)
    body = [c for c in obj.children if c.type == "MESH"]
    assert len(body) == 1 and {g.name for g in body[0].vertex_groups} == set(JOINT_NAMES)


@pytest.mark.parametrize("object_transform", [False, True])
def test_baked_heads_follow_clip_within_1mm(object_transform):
    """At 20 fps each scene frame is a clip frame: bone heads must sit on the clip's joints."""
    scene = empty_scene(bpy, fps=20)
    clip = wavy_clip()
    obj = armature.create_smpl_armature(bpy.context)
    expected = clip.positions()
    if object_transform:
        # The clip lives in the armature's space: a moved, turned and scaled armature carries it.
        obj.rotation_euler = (math.radians(90), 0.0, math.radians(30))
        obj.location = (1.0, -2.0, 0.5)
        obj.scale = (0.5, 0.5, 0.5)
        bpy.context.view_layer.update()
        mw = np.array(obj.matrix_world)
        expected = expected @ mw[:3, :3].T + mw[:3, 3]
    result = bake.bake_clip(obj, clip, scene)
    assert (result.frame_start, result.frame_end) == (1, clip.num_frames)
    assert (scene.frame_start, scene.frame_end) == (1, clip.num_frames)
    for i in (0, 7, 30, clip.num_frames - 1):
        got = _positions_at(obj, scene, scene.frame_start + i)
        err = np.abs(got - expected[i]).max()
        assert err < 1e-3, f"frame {i}: joints off by {err * 1000:.2f} mm"


def test_action_names_keep_every_sub_action_within_blenders_limit():
    clip = wavy_clip(text="a person walks forward, then waves with the left hand, then sits down")
    clip.sub_actions = ["a person walks forward", "a person waves with the left hand", "a person sits down",
                        "a person stands up and walks back to where they started"]
    name = record.action_name_for(clip)
    assert len(name.encode()) <= record.MAX_NAME - 4 and name.count(" | ") == 3
    assert [part.split()[0] for part in name.removeprefix("PG-T2M ").split(" | ")] == ["walks", "waves", "sits", "stands"]


def test_new_action_has_provenance_and_bulk_keys():
    scene = empty_scene(bpy)
    clip = wavy_clip(frames=21, text="a person jumps")
    obj = armature.create_smpl_armature(bpy.context)
    result = bake.bake_clip(obj, clip, scene, settings={"steps": 12, "guidance": 2.5, "picks": {"0": 17}})
    action = result.action
    assert action.name == "PG-T2M jumps"
    rec = action[record.PROP_KEY]
    assert rec["prompt"] == "a person jumps" and rec["seed"] == clip.seed and rec["steps"] == 12
    assert json.loads(rec["sub_actions"]) == ["a person jumps"] and json.loads(rec["picks"]) == {"0": 17}
    curves = actions.action_fcurves(obj)
    assert len(curves) == 22 * 4 + 3
    assert all(len(fc.keyframe_points) == clip.num_frames for fc in curves)
    assert {fc.group.name for fc in curves} == set(JOINT_NAMES)


def test_existing_action_survives_in_nla():
    scene = empty_scene(bpy)
    obj = armature.create_smpl_armature(bpy.context)
    first = bake.bake_clip(obj, wavy_clip(frames=11, text="first"), scene).action
    second = bake.bake_clip(obj, wavy_clip(frames=15, seed=1, text="second"), scene)
    assert obj.animation_data.action == second.action
    assert first.name in bpy.data.actions and first.use_fake_user
    tracks = obj.animation_data.nla_tracks
    assert len(tracks) == 1 and tracks[0].mute and tracks[0].strips[0].action == first
    assert any(first.name in note for note in second.notes)


@pytest.mark.parametrize("fps", [24, 30])
def test_resampled_keys_cover_the_clip(fps):
    scene = empty_scene(bpy, fps=fps)
    scene.frame_start = 10
    clip = wavy_clip(frames=61)  # 3.0 s
    obj = armature.create_smpl_armature(bpy.context)
    result = bake.bake_clip(obj, clip, scene)
    n = resampled_frame_count(clip.num_frames, clip.fps, fps)
    assert n == 3 * fps + 1
    assert (result.frame_start, result.frame_end) == (10, 10 + n - 1) == (scene.frame_start, scene.frame_end)
    frames = np.array([k.co[0] for k in actions.action_fcurves(obj)[0].keyframe_points])
    np.testing.assert_array_equal(frames, 10 + np.arange(n))
    # Scene times that fall on clip frames show the clip's own pose.
    expected = clip.positions()
    for seconds in (0.0, 1.0, 2.0, 3.0):
        got = _positions_at(obj, scene, 10 + round(seconds * fps))
        assert np.abs(got - expected[round(seconds * clip.fps)]).max() < 1e-3
    # Keys between clip frames show the slerped pose (forward kinematics of the resampled clip).
    rot, trans = resample(clip.rotations, clip.root_translation, clip.fps, fps)
    between = forward_kinematics(rot, trans, clip.rest_offsets, PARENTS)[0]
    for k in (1, 5, n // 2 + 1, n - 2):
        assert np.abs(_positions_at(obj, scene, 10 + k) - between[k]).max() < 1e-3


def test_read_pose_inverts_bake():
    scene = empty_scene(bpy, fps=20)
    clip = wavy_clip(frames=5)
    obj = armature.create_smpl_armature(bpy.context)
    obj.rotation_euler = (0.3, 0.0, 1.0)
    bpy.context.view_layer.update()
    bake.bake_clip(obj, clip, scene)
    scene.frame_set(3)
    got = bake.read_pose(obj, bpy.context.evaluated_depsgraph_get())
    want = clip.rotations[2]
    dots = np.abs(np.sum(got * want, axis=-1))
    assert dots.min() > 1 - 1e-5


def test_bake_refuses_non_smpl_armature():
    scene = empty_scene(bpy)
    data = bpy.data.armatures.new("other")
    obj = bpy.data.objects.new("other", data)
    scene.collection.objects.link(obj)
    with pytest.raises(errors.BakeError, match="cannot be mapped onto SMPL-22"):
        bake.bake_clip(obj, wavy_clip(frames=3), scene)
    with pytest.raises(errors.BakeError, match="no armature"):
        bake.bake_clip(None, wavy_clip(frames=3), scene)


@pytest.mark.slow
def test_render_of_a_baked_frame_shows_the_body(tmp_path):
    """Renders see the mannequin (bones never render): with the body hidden, the middle of the
    frame changes, the corners do not."""
    from blender_helpers import render_frame

    scene = empty_scene(bpy, fps=20)
    obj = armature.create_smpl_armature(bpy.context)
    bake.bake_clip(obj, wavy_clip(frames=21), scene)
    images = []
    for hidden in (False, True):
        obj.children[0].hide_render = hidden
        path = tmp_path / f"frame{hidden}.png"
        render_frame(bpy, scene, obj, 11, path, size=96)
        images.append(np.array(bpy.data.images.load(str(path)).pixels[:]).reshape(96, 96, 4)[..., :3])
    diff = np.abs(images[0] - images[1]).max(axis=-1)
    assert (diff[16:80, 32:64] > 0.05).mean() > 0.1 and diff[:10, :10].max() < 0.02 and diff[-10:, -10:].max() < 0.02
