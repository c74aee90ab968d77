"""The scripting contract: scene settings and operators, driven with bpy.ops in background mode.

Uses the shipped model (a few denoising steps keep it fast). Operator error reports reach a
script as RuntimeError("Error: <report>"): the tests check the one-line report, and that no
Python traceback (an exception escaping an operator) is in it.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from blender_helpers import addon, prompt_scene, prefs, require_bpy, wavy_clip  # noqa: F401 (addon: autouse fixture)

bpy = require_bpy()

from pgt2m_blender import armature, bake, jobs, operators, state  # noqa: E402
from pgt2m_engine.motion.clip import load_clip, save_clip  # noqa: E402
from pgt2m_engine.generate import Settings  # noqa: E402

PROMPT = "a person walks forward, then waves with the right hand"


@pytest.fixture(autouse=True)
def scene(tmp_path, monkeypatch):
    return prompt_scene(bpy, monkeypatch, tmp_path / "user_poses.npz", prompt=PROMPT, seconds=2.0, seed=3, steps=3,
                        guidance=2.5)


def _report_of(call) -> str:
    """Run an operator expected to fail; return its error report."""
    with pytest.raises(RuntimeError) as info:
        call()
    msg = str(info.value)
    assert "Traceback" not in msg, msg
    return msg


def test_split_lists_sub_actions_with_candidates(scene):
    assert bpy.ops.pgt2m.split() == {"FINISHED"}
    subs = scene.pgt2m.sub_actions
    assert [s.text for s in subs] == ["a person walks forward", "a person waves with the right hand"]
    assert all(len(s.candidates) == state.CANDIDATES_PER_CLUSTER for s in subs)
    first = [c.pose_id for c in subs[0].candidates]
    assert bpy.ops.pgt2m.another_pose(sub_action=0) == {"FINISHED"}
    assert [c.pose_id for c in subs[0].candidates] != first
    assert bpy.ops.pgt2m.other_clusters(sub_action=1) == {"FINISHED"}
    assert subs[1].cluster == 1


def test_split_shows_the_turn_the_training_data_gives_a_sub_action(scene):
    scene.pgt2m.prompt = "a person waves, then turns left"
    assert bpy.ops.pgt2m.split() == {"FINISHED"}
    waves, turns = scene.pgt2m.sub_actions
    assert waves.turn_note == ""  # waving keeps the heading: nothing worth a line
    words = turns.turn_note.split()
    assert words[0] == "Turns" and words[2:4] == ["degrees", "left,"] and 60 <= int(words[1]) <= 120
    assert operators.turn_note(-93.4) == "Turns 93 degrees right, as in the training data" and operators.turn_note(None) == ""
    scene.pgt2m.prompt = "a person walks forward, then turns around"
    assert bpy.ops.pgt2m.split() == {"FINISHED"}
    assert scene.pgt2m.sub_actions[1].turn_note == "Turns 180 degrees either way, as the prompt says"


def test_pose_turn_strength_and_seat_height_reach_the_generation_and_come_back_from_a_bake(scene):
    scene.pgt2m.pose_strength, scene.pgt2m.turn_strength, scene.pgt2m.seat_height = 0.5, 0.0, 0.75
    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    generation = state.SESSION.last.clip.generation
    assert (generation["pose_strength"], generation["turn_strength"]) == (0.5, 0.0)
    assert generation["seat_height"] == pytest.approx(0.75)
    assert bpy.ops.pgt2m.bake() == {"FINISHED"}
    scene.pgt2m.pose_strength, scene.pgt2m.turn_strength, scene.pgt2m.seat_height = 1.0, 1.0, 0.0
    assert bpy.ops.pgt2m.load_from_action() == {"FINISHED"}
    assert (scene.pgt2m.pose_strength, scene.pgt2m.turn_strength) == (0.5, 0.0)
    assert scene.pgt2m.seat_height == pytest.approx(0.75)


def test_pick_generate_bake_save(scene, tmp_path):
    bpy.ops.pgt2m.split()
    sub = scene.pgt2m.sub_actions[1]
    assert bpy.ops.pgt2m.pick_pose(sub_action=1, candidate=2) == {"FINISHED"}
    picked = sub.candidates[2].pose_id
    assert sub.pick == picked

    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    clip = state.SESSION.last.clip
    assert clip.num_frames == 40 and clip.text == PROMPT
    assert clip.guides[1]["pose"] == picked and clip.guides[1]["picked"]
    # Same settings, same seed: the same motion (what the stored settings promise).
    again = state.SESSION.generator().generate(PROMPT, Settings(seconds=2.0, seed=3, steps=3, guidance=2.5, picks={1: picked}))
    np.testing.assert_allclose(again.clip.rotations, clip.rotations, atol=1e-6)

    assert bpy.ops.pgt2m.bake() == {"FINISHED"}
    arm = bpy.context.active_object
    assert armature.is_smpl_armature(arm)
    action = arm.animation_data.action
    assert json.loads(action["pgt2m"]["generation"])["steps"] == 3 and '"1": %d' % picked in action["pgt2m"]["picks"]
    expected = clip.positions()
    for i in (0, 20, 39):
        scene.frame_set(1 + i)
        got = bake.world_joint_positions(arm, bpy.context.evaluated_depsgraph_get())
        assert np.abs(got - expected[i]).max() < 1e-3

    out = tmp_path / "clip.npz"
    assert bpy.ops.pgt2m.save_clip(filepath=str(out)) == {"FINISHED"}
    assert load_clip(out).num_frames == clip.num_frames
    # Baking a clip file onto the same (selected) armature keeps the first action.
    assert bpy.ops.pgt2m.bake(filepath=str(out)) == {"FINISHED"}
    assert action.name in bpy.data.actions and arm.animation_data.action != action
    assert arm.animation_data.nla_tracks[0].strips[0].action == action


def test_use_current_pose_saves_a_user_pose(scene, tmp_path):
    bpy.ops.pgt2m.split()
    arm = armature.create_smpl_armature(bpy.context)
    bake.bake_clip(arm, wavy_clip(frames=5), scene)
    scene.frame_set(3)
    n_mem = len(state.SESSION.generator().retriever.memory.poses)
    assert bpy.ops.pgt2m.use_current_pose(sub_action=0) == {"FINISHED"}
    sub = scene.pgt2m.sub_actions[0]
    assert sub.pick == n_mem and sub.pick_source == "user"
    assert (tmp_path / "user_poses.npz").is_file()
    guide = state.SESSION.guide(sub.pick)
    assert guide.source == "user" and guide.text == sub.text
    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    assert state.SESSION.last.clip.guides[0]["source"] == "user"


def test_bad_input_is_reported(scene):
    s = scene.pgt2m
    s.prompt = "   "
    assert "prompt is empty" in _report_of(bpy.ops.pgt2m.split)
    assert "prompt is empty" in _report_of(bpy.ops.pgt2m.generate)
    s.prompt = PROMPT
    s.seconds = 0.0
    assert "out of range" in _report_of(bpy.ops.pgt2m.generate)
    s.seconds = 2.0
    assert "Generate first" in _report_of(bpy.ops.pgt2m.bake)
    assert "Generate first" in _report_of(lambda: bpy.ops.pgt2m.save_clip(filepath="/tmp/x.npz"))
    assert "press Split" in _report_of(lambda: bpy.ops.pgt2m.pick_pose(sub_action=0, candidate=0))
    bpy.ops.pgt2m.split()
    assert "candidate poses" in _report_of(lambda: bpy.ops.pgt2m.pick_pose(sub_action=0, candidate=99))
    # greyed out, with the reason on the button (and in a script's error)
    assert "select an armature" in _report_of(lambda: bpy.ops.pgt2m.use_current_pose(sub_action=0))
    bpy.ops.mesh.primitive_cube_add()
    # a mesh without an armature is refused by poll(), as the greyed-out button shows
    assert "or its body" in _report_of(lambda: bpy.ops.pgt2m.use_current_pose(sub_action=0))
    rig = bpy.data.objects.new("bare", bpy.data.armatures.new("bare"))
    scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    assert "cannot be mapped onto SMPL-22" in _report_of(lambda: bpy.ops.pgt2m.use_current_pose(sub_action=0))
    assert "PG-T2M baked action" in _report_of(bpy.ops.pgt2m.load_from_action)
    assert "no action named" in _report_of(lambda: bpy.ops.pgt2m.load_from_action(action="nope"))
    plain = bpy.data.actions.new("plain")
    assert "not baked by PG-T2M" in _report_of(lambda: bpy.ops.pgt2m.load_from_action(action="plain"))
    plain["pgt2m"] = {"prompt": "x", "sub_actions": "[not json"}
    assert "record cannot be read" in _report_of(lambda: bpy.ops.pgt2m.load_from_action(action="plain"))
    bpy.context.view_layer.objects.active = bpy.data.objects["Cube"]
    bpy.ops.pgt2m.generate()
    # A selected mesh (Blender's default Cube) is not a rig: the bake makes a new armature and says so.
    assert bpy.ops.pgt2m.bake() == {"FINISHED"} and armature.is_smpl_armature(bpy.context.active_object)
    other = bpy.data.objects.new("rig", bpy.data.armatures.new("rig"))
    scene.collection.objects.link(other)
    bpy.context.view_layer.objects.active = other
    other.select_set(True)
    assert "cannot be mapped onto SMPL-22" in _report_of(bpy.ops.pgt2m.bake)
    assert "cannot be mapped" not in _report_of(lambda: bpy.ops.pgt2m.bake(filepath="/nonexistent.npz"))


def test_background_job_reports_progress_and_cancels(scene):
    """The UI path: a worker thread, polled by the timer function on the main thread."""
    gen_settings = Settings(seconds=10.0, steps=400)
    job = state.GenerationJob(state.SESSION, PROMPT, gen_settings, scene.name)
    state.current_job = job
    job.start()
    deadline = time.monotonic() + 60
    while job.steps_done < 2 and time.monotonic() < deadline:
        time.sleep(0.005)
    assert 0 < job.progress < 1
    bpy.ops.pgt2m.cancel()
    while not job.done and time.monotonic() < deadline:
        time.sleep(0.01)
    assert job.outcome.cancelled
    assert jobs.poll(operators.finish_job) == ("WARNING", "generation cancelled") and state.current_job is None
    assert scene.pgt2m.status == "generation cancelled" and state.SESSION.last is None

    job = state.GenerationJob(state.SESSION, PROMPT, Settings(seconds=1.0, steps=2), scene.name)
    state.current_job = job
    job.start()
    while jobs.poll(operators.finish_job) is None:
        time.sleep(0.01)
    assert state.SESSION.last is job.outcome.result and "press Bake" in scene.pgt2m.status


def test_undo_removes_the_bake(tmp_path):
    path = save_clip(wavy_clip(), tmp_path / "clip.npz")
    bpy.ops.ed.undo_push(message="before bake")
    # The second positional argument asks bpy.ops to push an undo step, as a button press does.
    assert bpy.ops.pgt2m.bake("EXEC_DEFAULT", True, filepath=str(path)) == {"FINISHED"}
    assert len(bpy.data.actions) == 1 and len(bpy.data.armatures) == 1
    bpy.ops.ed.undo()
    assert len(bpy.data.actions) == 0 and len(bpy.data.armatures) == 0 and len(bpy.data.objects) == 0


def test_baked_armature_exports_bvh_with_blenders_exporter(tmp_path):
    """The panel's BVH button is Blender's exporter: it must take the baked armature as it is."""
    path = save_clip(wavy_clip(frames=21), tmp_path / "clip.npz")
    bpy.ops.pgt2m.bake(filepath=str(path))
    out = tmp_path / "out.bvh"
    assert bpy.ops.export_anim.bvh(filepath=str(out)) == {"FINISHED"}
    text = out.read_text()
    assert text.count("JOINT") + text.count("ROOT") == 22 and "Frames: 21" in text


def test_load_from_action_then_generate_repeats_the_bake(scene):
    bpy.ops.pgt2m.split()
    assert bpy.ops.pgt2m.pick_pose(sub_action=1, candidate=4) == {"FINISHED"}
    picked = scene.pgt2m.sub_actions[1].pick
    bpy.ops.pgt2m.generate()
    bpy.ops.pgt2m.bake()
    first = bpy.context.active_object
    frames = (1, 17, 40)
    expected = []
    for f in frames:
        scene.frame_set(f)
        expected.append(bake.world_joint_positions(first, bpy.context.evaluated_depsgraph_get()))
    # Everything changes, then comes back from the action.
    s = scene.pgt2m
    s.prompt, s.seconds, s.seed, s.steps, s.guidance = "a person jumps", 4.0, 99, 7, 1.0
    bpy.ops.pgt2m.split()
    state.SESSION.forget()
    assert bpy.ops.pgt2m.load_from_action() == {"FINISHED"}
    assert (s.prompt, s.seconds, s.seed, s.steps, s.guidance) == (PROMPT, 2.0, 3, 3, 2.5)
    assert [x.text for x in s.sub_actions] == ["a person walks forward", "a person waves with the right hand"]
    assert [x.pick for x in s.sub_actions] == [-1, picked] and s.sub_actions[1].pick_source == "memory"
    assert all(len(x.candidates) == state.CANDIDATES_PER_CLUSTER for x in s.sub_actions)
    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    first.select_set(False)
    bpy.context.view_layer.objects.active = None
    assert bpy.ops.pgt2m.bake() == {"FINISHED"}
    second = bpy.context.active_object
    assert second != first
    for f, want in zip(frames, expected):
        scene.frame_set(f)
        got = bake.world_joint_positions(second, bpy.context.evaluated_depsgraph_get())
        np.testing.assert_allclose(got, want, atol=1e-5)


def test_default_duration_preference(prefs, scene):
    fresh = bpy.data.scenes.new("fresh")
    assert fresh.pgt2m.seconds == 6.0  # the preference's default
    prefs.default_seconds = 4.5
    assert fresh.pgt2m.seconds == 4.5 and scene.pgt2m.seconds == 2.0  # set in the fixture: kept
    fresh.pgt2m.seconds = 3.0
    prefs.default_seconds = 8.0
    assert fresh.pgt2m.seconds == 3.0


def test_load_from_an_action_baked_from_a_clip_file(scene, tmp_path):
    path = save_clip(wavy_clip(frames=41), tmp_path / "clip.npz")
    bpy.ops.pgt2m.bake(filepath=str(path))
    s = scene.pgt2m
    s.steps = 9
    assert bpy.ops.pgt2m.load_from_action() == {"FINISHED"}  # a warning: no steps or guidance stored
    assert s.prompt == "a person waves both arms" and abs(s.seconds - 2.05) < 1e-6 and s.steps == 9


def test_a_damaged_asset_is_one_line_and_the_panel_keeps_working(prefs, scene, tmp_path):
    import shutil

    from pgt2m_engine.assets import assets_dir

    copy = tmp_path / "assets"
    shutil.copytree(assets_dir(), copy, ignore=shutil.ignore_patterns("evaluator"))
    memory = copy / "pose_memory" / "memory.npz"
    memory.write_bytes(memory.read_bytes()[:1000])  # truncated
    prefs.assets_dir = str(copy)
    try:
        report = _report_of(bpy.ops.pgt2m.split)
        assert str(memory) in report and "does not match its sha256" in report and "Traceback" not in report
        assert bpy.ops.pgt2m.random_seed() == {"FINISHED"}  # the add-on is still enabled and usable
    finally:
        prefs.assets_dir = ""
    assert bpy.ops.pgt2m.split() == {"FINISHED"}  # the bundled assets again
