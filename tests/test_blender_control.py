"""Controlled generation in Blender: loops that cycle, a clip that continues the rig's pose, the
animator's keys kept (in-betweening), a curve to walk along, one part regenerated, FBX/glTF out."""

from __future__ import annotations

import numpy as np
import pytest

from blender_helpers import addon, prompt_scene, require_bpy, wavy_clip  # noqa: F401 (addon: autouse fixture)

bpy = require_bpy()

from pgt2m_blender import actions, armature, bake, export_file, state  # noqa: E402
from pgt2m_engine.rig.export_names import NAMINGS  # noqa: E402
from pgt2m_engine.motion.skeleton import JOINT_NAMES  # noqa: E402


@pytest.fixture(autouse=True)
def scene(tmp_path, monkeypatch):
    return prompt_scene(bpy, monkeypatch, tmp_path / "user_poses.npz", fps=24, prompt="a person walks forward",
                        seconds=3.0, seed=1, steps=3)


def _joints(obj, frame, names=JOINT_NAMES):
    bpy.context.scene.frame_set(frame)
    return np.array([tuple(obj.matrix_world @ obj.pose.bones[n].head) for n in names])


def _new_rig(names=None):
    obj = armature.create_smpl_armature(bpy.context, mannequin=False)
    for joint, name in (names or {}).items():
        obj.pose.bones[joint].name = name
    return obj


def test_a_loop_bakes_as_a_seamless_cycle(scene):
    scene.pgt2m.loop, scene.pgt2m.seconds = True, 3.1
    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    obj = _new_rig()
    assert bpy.ops.pgt2m.bake() == {"FINISHED"}
    start, end = scene.frame_start, scene.frame_end
    assert end - start == 78  # 3.1 s rounded up to 3.25 s, a whole number of 24 fps frames; the last is the next cycle's first
    curves = actions.action_fcurves(obj)
    assert curves and all(any(m.type == "CYCLES" for m in fc.modifiers) for fc in curves)
    a, b, c = _joints(obj, start), _joints(obj, end), _joints(obj, 2 * end - start)
    travel = b[0] - a[0]
    assert np.linalg.norm(travel[:2]) > 0.5 and abs(travel[2]) < 1e-4  # it walks on, at the same height
    np.testing.assert_allclose(b - a, np.tile(travel, (22, 1)), atol=1e-3)  # the same pose one cycle on
    np.testing.assert_allclose(c - b, b - a, atol=1e-3)


def test_continue_from_the_current_pose_starts_where_the_last_clip_ends(scene):
    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    obj = _new_rig()
    bpy.ops.pgt2m.bake()
    end = scene.frame_end
    first = np.array([_joints(obj, f) for f in (end - 2, end - 1, end)])
    s = scene.pgt2m
    s.prompt, s.continue_from_pose = "a person waves with the right hand", True
    scene.frame_start = end
    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    bpy.ops.pgt2m.bake()
    assert scene.frame_start == end and obj.animation_data.nla_tracks  # the first clip kept in the NLA
    np.testing.assert_allclose(_joints(obj, end), first[-1], atol=2e-3)
    # and goes on at the velocity the rig arrived with: no pop where the clips meet
    assert state.SESSION.last.clip.generation["carries_velocity"]
    p = np.concatenate([first[:-1], [_joints(obj, f) for f in (end, end + 1, end + 2)]])
    jumps = np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1).max(axis=1) * bake.scene_fps(scene)
    print(f"largest joint velocity jump where the clips meet: {jumps.max():.2f} m/s")
    assert jumps.max() < 1.5  # 0.92 m/s; 2.58 with the pose alone (the corpus's 99th percentile: 3.19)
    # again, now that the new clip's action starts there: its first key held backwards is no motion
    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    assert "carries_velocity" not in state.SESSION.last.clip.generation


def _keep_keys(obj, frames):
    """Leave only the keys at ``frames`` on every F-curve (as if the animator keyed just those)."""
    for fc in actions.action_fcurves(obj):
        values = [fc.evaluate(f) for f in frames]
        while len(fc.keyframe_points):
            fc.keyframe_points.remove(fc.keyframe_points[-1], fast=True)
        actions.write_keys(fc, np.array(frames, float), np.array(values))


def test_use_my_keys_fills_in_between_the_animators_poses_on_a_mapped_rig(scene):
    obj = _new_rig(NAMINGS["mixamo"])  # a Mixamo-named rig: through the automatic bone map
    bake.bake_clip(obj, wavy_clip(frames=61), scene)
    _keep_keys(obj, [1, 61])  # two keyed poses 2.5 s and 2 m apart
    keyed = obj.animation_data.action
    names = [NAMINGS["mixamo"][j] for j in JOINT_NAMES]
    wanted = [_joints(obj, 1, names), _joints(obj, 61, names)]
    s = scene.pgt2m
    s.use_keys, s.seconds = True, 3.0
    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    assert bpy.ops.pgt2m.bake() == {"FINISHED"}
    kept = [st.action for t in obj.animation_data.nla_tracks for st in t.strips]
    assert obj.animation_data.action != keyed and keyed in kept  # the animator's action is kept
    for frame, want in zip((1, 61), wanted):
        error = np.linalg.norm(_joints(obj, frame, names) - want, axis=1).mean()
        print(f"frame {frame}: mean joint distance to the animator's keyed pose {error * 100:.2f} cm")
        assert error < 0.02
    print(f"active action {obj.animation_data.action.name!r}; kept in NLA: {[a.name for a in kept]}")


def test_a_curve_is_walked_along(scene):
    curve = bpy.data.curves.new("S", "CURVE")
    spline = curve.splines.new("POLY")
    xy = np.stack([np.linspace(0, 4, 30), np.sin(np.linspace(0, 2 * np.pi, 30))], axis=1)
    spline.points.add(len(xy) - 1)
    for p, (x, y) in zip(spline.points, xy):
        p.co = (x, y, 0.0, 1.0)
    path = bpy.data.objects.new("S", curve)
    scene.collection.objects.link(path)
    path.location = (0.5, 0.0, 0.0)
    scene.pgt2m.path_object = path
    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    obj = _new_rig()
    bpy.ops.pgt2m.bake()
    pelvis = np.array([_joints(obj, f)[0, :2] for f in range(scene.frame_start, scene.frame_end + 1)])
    dense = np.stack([np.interp(np.linspace(0, 29, 3000), np.arange(30), xy[:, k]) for k in range(2)], axis=1) + [0.5, 0]
    assert np.linalg.norm(pelvis[:, None] - dense[None], axis=-1).min(axis=1).mean() < 0.10


def test_use_these_times_generates_the_rows_as_a_timeline(scene):
    s = scene.pgt2m
    s.prompt, s.seconds = "a person walks forward, then waves with the right hand", 6.0
    bpy.ops.pgt2m.split()
    first, second = s.sub_actions
    assert first.start == 0 and abs(second.start - first.seconds) < 1e-6 and abs(first.seconds + second.seconds - 6.0) < 1e-6
    s.use_times = True
    first.seconds, second.start, second.seconds = 8.0, 8.0, 4.0  # a 12 s clip, past one window
    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    last = state.SESSION.last
    assert last.spans == [(0, 160), (160, 240)] and last.clip.text == s.prompt
    second.start = 9.0  # a gap: one line, nothing generated
    with pytest.raises(RuntimeError, match="nothing happens from 8 s to 9 s"):
        bpy.ops.pgt2m.generate()
    assert state.SESSION.last is last


def test_regenerate_one_part_keeps_the_rest(scene):
    s = scene.pgt2m
    s.prompt, s.seconds = "a person walks forward, then bows, then waves with the right hand", 6.0
    bpy.ops.pgt2m.split()
    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    first = state.SESSION.last
    assert bpy.ops.pgt2m.regenerate_sub_action(sub_action=1) == {"FINISHED"}
    again = state.SESSION.last
    a, b = first.spans[1]
    moved = np.linalg.norm(again.clip.positions() - first.clip.positions(), axis=-1).max(axis=1)
    assert moved[:a].max() < 1e-4 and moved[b:].max() < 1e-4 and moved[a:b].max() > 0.01


@pytest.mark.parametrize("suffix, rig", [(".fbx", "unreal"), (".glb", "mixamo")])
def test_export_writes_a_file_blender_reads_back_with_the_rigs_names(tmp_path, suffix, rig):
    clip = wavy_clip(frames=41)
    info = export_file.export_clip(clip, tmp_path / f"m{suffix}", rig)
    bpy.ops.wm.read_homefile(use_empty=True)
    if suffix == ".fbx":
        bpy.ops.import_scene.fbx(filepath=info["written"])
    else:
        bpy.ops.import_scene.gltf(filepath=info["written"])
    (arm,) = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    names = {b.name for b in arm.data.bones}
    assert set(NAMINGS[rig].values()) <= names and (rig != "unreal" or "root" in names)
    assert arm.animation_data is not None and arm.animation_data.action is not None
