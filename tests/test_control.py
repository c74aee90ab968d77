"""Long and controlled generation: windows, timelines, keys, paths, loops, in place, frame rates."""

import json
from dataclasses import replace

import numpy as np
import pytest

from pgt2m_engine.assets import assets_dir
from pgt2m_engine.cli import main
from pgt2m_engine.motion.clip import MotionClip, load_clip, save_clip
from pgt2m_engine.motion.clip_ops import carry_momentum
from pgt2m_engine.control.trajectory import ConstraintError, GroundPath, RootKey, fit_root, follow_path, trajectory
from pgt2m_engine.control.constraints import Constraints
from pgt2m_engine.evaluation.control import key_errors, loop_positions, path_distance, velocity_jumps
from pgt2m_engine.motion.features import FEATURE_DIM, decode
from pgt2m_engine.control.keys import Key, key_from_clip, load_keys, start_from, start_pose
from pgt2m_engine.motion.rotations import qconj, qmul, quat_from_axis_angle
from pgt2m_engine.sampling.windows import blend, plan_windows
from pgt2m_engine.control.timeline import Timeline, TimelineEntry, TimelineError, load_timeline, to_json

HAS_MODEL = (assets_dir() / "model" / "denoiser.onnx").is_file()
needs_model = pytest.mark.skipif(not HAS_MODEL, reason="no shipped model in assets/model (run pgt2m export-model)")
FAST = dict(steps=3)


@pytest.mark.parametrize("n, loop", [(120, False), (200, False), (201, False), (1200, False), (80, True), (700, True)])
def test_windows_cover_every_frame_and_blend_back_what_they_agree_on(n, loop):
    windows = plan_windows(n, 200, overlap=50, loop=loop)
    seen = np.zeros(n)
    for w in windows:
        assert len(w.frames) == min(n, 200) and np.all(w.weights > 0)
        np.add.at(seen, w.frames, 1)
    assert seen.min() >= (2 if loop and n <= 200 else 1)
    if n > 200 and not loop:
        assert all(int(a.frames[-1]) - int(b.frames[0]) + 1 >= 50 for a, b in zip(windows, windows[1:]))
    if loop:  # some window sees the last frame followed by the first
        assert any(np.any((w.frames[:-1] == n - 1) & (w.frames[1:] == 0)) for w in windows)
    truth = np.random.default_rng(0).standard_normal((n, 3)).astype(np.float32)
    np.testing.assert_allclose(blend(np.stack([truth[w.frames] for w in windows]), windows, n), truth, atol=1e-5)


def _walk_features(n=100, speed=0.06, turn=0.01):
    f = np.zeros((n, FEATURE_DIM), np.float32)
    f[:, 0], f[:, 2], f[:, 3] = 0.9, speed, turn
    f[:, 4:136] = np.tile([1.0, 0, 0, 0, 1, 0], 22)  # identity rotations as 6D
    return f


def test_fit_root_meets_every_key_exactly_and_moves_the_start_rigidly():
    f = _walk_features()
    keys = [RootKey(20, np.array([1.0, -2.0]), 0.3), RootKey(60, np.array([3.0, -2.5]), None), RootKey(90, None, 2.0)]
    fitted, start = fit_root(f, keys)
    pos, h = trajectory(fitted, start)
    np.testing.assert_allclose(pos[20], [1.0, -2.0], atol=1e-5)
    np.testing.assert_allclose(pos[60], [3.0, -2.5], atol=1e-5)
    assert abs(h[20] - 0.3) < 1e-5 and abs((h[90] - 2.0 + np.pi) % (2 * np.pi) - np.pi) < 1e-5  # float32 features
    clip = decode(fitted, 20.0, start.xy, start.heading)  # decoding from the placement lands there too
    np.testing.assert_allclose(clip.root_translation[60, :2], [3.0, -2.5], atol=1e-6)
    orig_pos, _ = trajectory(f)  # before the first key only a rigid move: the same step lengths
    np.testing.assert_allclose(np.linalg.norm(np.diff(pos[:21], axis=0), axis=1),
                               np.linalg.norm(np.diff(orig_pos[:21], axis=0), axis=1), atol=1e-9)


def test_follow_path_puts_the_root_on_the_path_and_keeps_facing_relative_to_travel():
    path = GroundPath(np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0]]))
    for speed, facing in ((0.06, 0.0), (-0.06, np.pi)):  # forwards, and backwards (the body faces away from travel)
        f, start, over = follow_path(_walk_features(speed=speed, turn=0.0), path, 20.0)
        pos, h = trajectory(f, start)
        assert over == 0.0 and path_distance(MotionClip(np.tile([1.0, 0, 0, 0], (100, 22, 1)),
                                                        np.c_[pos, np.zeros(100)], 20.0), path) < 1e-6
        travel = np.arctan2(*(pos[11] - pos[9])[::-1])
        assert abs((h[10] - travel - facing + np.pi) % (2 * np.pi) - np.pi) < 0.05


def test_a_too_short_path_reports_how_far_the_motion_runs_past_it():
    _, _, over = follow_path(_walk_features(speed=0.06, turn=0.0), GroundPath(np.array([[0.0, 0.0], [2.0, 0.0]])), 20.0)
    assert abs(over - (0.06 * 99 - 2.0)) < 1e-6


@pytest.mark.parametrize("points, times, problem", [
    ([[0, 0]], None, "at least two"), ([[0, 0], [0, 0]], None, "at least two"),
    ([[0, 0], [1, 0]], [1.0, 0.5], "increasing"), ([[0, 0, 0], [1, 0, 0]], None, "[x, y]"),
])
def test_bad_paths_are_refused_with_one_line(points, times, problem):
    with pytest.raises(ConstraintError, match=problem.replace("[", r"\[").replace("]", r"\]")):
        GroundPath(np.array(points, float), None if times is None else np.array(times))


@pytest.mark.parametrize("doc, problem", [
    ({"sub_actions": []}, "empty"),
    ({"sub_actions": [{"text": "a person walks", "start": 0, "end": 4}, {"text": "a person waves", "start": 5, "end": 8}]},
     "nothing happens from 4 s to 5 s"),
    ({"sub_actions": [{"text": "a person walks", "start": 0, "end": 4}, {"text": "a person waves", "start": 3, "end": 8}]},
     "simultaneous"),
    ({"sub_actions": [{"text": "a person walks", "start": 2, "end": 1}]}, "start < end"),
    ({"sub_actions": [{"text": "a person walks", "start": 0, "end": 4, "speed": 2}]}, "unknown keys"),
    ({"sub_actions": [{"text": "   ", "start": 0, "end": 4}]}, "empty"),
    ({"seconds": 500, "sub_actions": [{"text": "a person walks", "start": 0, "end": 500}]}, "out of range"),
    ([1, 2], "sub_actions"),
    ({"prompt": 7, "sub_actions": [{"text": "a person walks", "start": 0, "end": 4}]}, "\"prompt\" must be text"),
])
def test_bad_timelines_are_one_line_naming_the_problem(tmp_path, doc, problem):
    path = tmp_path / "t.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(TimelineError) as err:
        load_timeline(path)
    assert problem in str(err.value) and "\n" not in str(err.value)


def test_a_timeline_file_round_trips_with_simultaneous_sub_actions(tmp_path):
    doc = {"seconds": 12.0, "sub_actions": [{"text": "a person walks forward", "start": 0.0, "end": 8.0, "pose": 12},
                                            {"text": "a person waves", "start": 2.0, "end": 5.0, "simultaneous": True},
                                            {"text": "a person bows", "start": 8.0, "end": 12.0}]}
    (tmp_path / "t.json").write_text(json.dumps(doc))
    timeline = load_timeline(tmp_path / "t.json")
    assert to_json(timeline) == doc and timeline.spans(20.0) == [(0, 160), (40, 100), (160, 240)]


def _clip(frames=30):
    rng = np.random.default_rng(1)
    rot = rng.standard_normal((frames, 22, 4)) * 0.1 + [1.0, 0, 0, 0]
    return MotionClip(rot / np.linalg.norm(rot, axis=-1, keepdims=True), np.c_[np.linspace(0, 1, frames), np.zeros(frames),
                                                                              np.full(frames, 0.9)], 20.0)


def test_keys_files_and_start_poses_are_read_and_checked(tmp_path):
    clip = _clip()
    save_clip(clip, tmp_path / "c.npz")
    key, before = start_pose(str(tmp_path / "c.npz") + ":5")
    np.testing.assert_allclose(key.rotations, clip.rotations[5], atol=1e-6)
    np.testing.assert_allclose(before.rotations, clip.rotations[4], atol=1e-6)  # a 20 fps clip: the frame before
    assert start_pose(str(tmp_path / "c.npz"))[0].frame == 0  # the last frame, placed at frame 0
    assert start_pose(str(tmp_path / "c.npz") + ":0")[1] is None  # nothing before it: no velocity to carry
    np.savez(tmp_path / "k.npz", times=np.array([0.0, 1.5]), rotations=clip.rotations[[0, 9]].astype(np.float32))
    keys = load_keys(tmp_path / "k.npz")
    assert [k.frame for k in keys] == [0, 30] and keys[0].root is None
    for arrays, problem in (({"times": np.array([0.0])}, "needs 'rotations'"),
                            ({"rotations": clip.rotations[:2]}, "needs 'times'"),
                            ({"times": np.array([0.0, 0.01]), "root_translation": np.zeros((2, 3))}, "same frame"),
                            ({"times": np.array([0.0]), "root_translation": np.zeros((2, 3))}, "shape (1, 3)")):
        np.savez(tmp_path / "bad.npz", **arrays)
        with pytest.raises(ConstraintError, match=problem.replace("(", r"\(").replace(")", r"\)")):
            load_keys(tmp_path / "bad.npz")
    with pytest.raises(ConstraintError, match="outside the clip"):
        Constraints([Key(400, clip.rotations[0], None)]).check(120, loop=False, in_place=False)
    with pytest.raises(ConstraintError, match="loop"):
        Constraints(path=GroundPath(np.array([[0.0, 0], [1, 0]]))).check(120, loop=True, in_place=False)


def test_the_pose_before_a_start_pose_is_taken_1_20_s_earlier_at_any_frame_rate():
    clip = replace(_clip(), fps=40.0)  # frame 10 is 0.25 s, 1/20 s earlier is frame 8
    start, before = start_from(clip, 10)
    np.testing.assert_allclose(before.root, clip.root_translation[8])
    clip30 = replace(clip, fps=30.0)  # 1.5 frames earlier: halfway between frames 8 and 9
    _, between = start_from(clip30, 10)
    np.testing.assert_allclose(between.root, (clip.root_translation[8] + clip.root_translation[9]) / 2)
    with pytest.raises(ConstraintError, match="before the start needs a start pose"):
        Constraints([], before=before).check(40, loop=False, in_place=False)


def test_carrying_momentum_keeps_the_start_pose_takes_the_arriving_step_and_fades_out():
    still = MotionClip(np.tile([1.0, 0, 0, 0], (30, 22, 1)), np.tile([0.0, 0, 0.9], (30, 1)), 20.0)  # holds still
    turned = np.tile([np.cos(0.05), 0, 0, np.sin(0.05)], (22, 1))  # 0.1 rad about Z
    before = turned * [1, -1, -1, -1]  # every joint arrives turning 0.1 rad a frame, the root moving 5 cm a frame
    out = carry_momentum(still, before, np.array([-0.05, 0, 0.9]), 10)
    np.testing.assert_allclose(out.rotations[0], still.rotations[0], atol=1e-12)  # the start pose stays exact
    np.testing.assert_allclose(out.root_translation[0], still.root_translation[0], atol=1e-12)
    np.testing.assert_allclose(out.rotations[1], turned, atol=1e-9)  # the first step is the arriving one
    np.testing.assert_allclose(out.root_translation[1] - out.root_translation[0], [0.05, 0, 0], atol=1e-9)
    assert np.all(np.diff(out.root_translation[:4, 0]) > 0)  # it goes on, slowing
    np.testing.assert_array_equal(out.rotations[10:], still.rotations[10:])  # back to the clip by frame 10
    np.testing.assert_array_equal(out.root_translation[10:], still.root_translation[10:])
    # a clip turning about another axis of its own: the first step is still exactly the arriving one
    spin = quat_from_axis_angle(np.arange(30)[:, None, None] * np.array([0.3, 0.0, 0.0]) + np.zeros((30, 22, 3)))
    moving = replace(still, rotations=spin)
    about_y = quat_from_axis_angle(np.tile([0.0, -0.3, 0.0], (22, 1)))  # arrives turning 0.3 rad about y
    out = carry_momentum(moving, about_y, np.array([0.0, 0, 0.9]), 10)
    np.testing.assert_allclose(qmul(out.rotations[1], qconj(out.rotations[0])), qconj(about_y), atol=1e-9)


def test_a_pose_before_that_jumps_is_a_cut_not_motion_and_keys_close_by_leave_no_room():
    start = Key(0, np.tile([1.0, 0, 0, 0], (22, 1)), np.array([0.0, 0, 0.9]))
    near = Key(-1, start.rotations, np.array([-0.05, 0, 0.9]))
    far = Key(-1, start.rotations, np.array([-1.0, 0, 0.9]))  # 1 m in 1/20 s
    assert Constraints([start], before=near).provenance() == {"keys": 1, "carries_velocity": True}
    assert Constraints([start], before=far).provenance() == {"keys": 1}
    assert any("too far" in w for w in Constraints([start], before=far).warnings())
    assert "carries_velocity" not in Constraints([start, Key(1, start.rotations)], before=near).provenance()
    with pytest.raises(ConstraintError, match=r"\(22, 4\)"):
        Constraints([start], before=Key(-1, np.array([1.0, 0, 0, 0]), near.root)).check(40, loop=False, in_place=False)


def test_a_continued_clip_goes_on_at_the_velocity_it_arrives_with(gen):
    from pgt2m_engine.evaluation.control import seam_jump
    from pgt2m_engine.generate import Settings

    first = gen.generate("a person walks forward", Settings(seconds=6.0)).clip
    start, before = start_from(first)
    jumps = []
    for b in (None, before):
        nxt = gen.generate("a person waves with the right hand", Settings(seconds=5.0), Constraints([start], before=b)).clip
        np.testing.assert_allclose(nxt.positions()[0], first.positions()[-1], atol=1e-5)
        jumps.append(seam_jump(np.concatenate([first.positions()[:-1], nxt.positions()]), 20.0, first.num_frames - 1))
    print(f"largest velocity jump where the clips meet: {jumps[0]:.2f} m/s with the pose alone, {jumps[1]:.2f} carrying")
    assert jumps[1] < 0.95 * jumps[0] and nxt.generation["carries_velocity"]  # 2.22 -> 2.03 m/s with step31250


def test_keys_a_metre_apart_in_one_frame_get_a_warning_naming_the_frames():
    pose = _clip().rotations[0]
    keys = [Key(10, pose, np.array([0.0, 0, 0.9])), Key(11, pose, np.array([1.0, 0, 0.9]))]
    (line,) = Constraints(keys).warnings()
    assert "frames 10 and 11" in line and "1.00 m apart in 0.05 s" in line


@pytest.fixture(scope="module")
def gen():
    if not HAS_MODEL:
        pytest.skip("no shipped model in assets/model (run pgt2m export-model)")
    from pgt2m_engine.generate import Generator

    return Generator()


def test_a_long_timeline_is_one_continuous_motion_in_its_sub_actions_order(gen):
    from pgt2m_engine.generate import Settings

    timeline = Timeline((TimelineEntry("a person walks forward", 0, 9), TimelineEntry("a person bows", 9, 16)), 16.0)
    r = gen.generate_timeline(timeline, Settings(**FAST))
    assert r.clip.num_frames == 320 and r.clip.generation["windows"] == 2 and r.spans == [(0, 180), (180, 320)]
    assert r.clip.sub_actions == ["a person walks forward", "a person bows"]
    assert velocity_jumps(r.clip.positions(), 20.0).max() < 30  # continuous: no teleport between windows


def test_keyed_poses_and_positions_are_met_at_their_frames(gen):
    from pgt2m_engine.generate import Settings

    source = gen.generate("a person waves with the right hand", Settings(seconds=4.0, seed=2, **FAST)).clip
    keys = [key_from_clip(source, 0, 0), Key(50, source.rotations[60], np.array([1.5, -1.0, source.root_translation[60, 2]]))]
    r = gen.generate("a person walks forward", Settings(seconds=4.0, seed=1, **FAST), Constraints(keys))
    err = key_errors(r.clip, keys)
    assert err["joint_m"] < 0.02 and err["root_m"] < 0.05 and err["heading_deg"] < 5


def test_a_loop_runs_into_its_first_frame_and_in_place_keeps_root_motion(gen, tmp_path):
    from pgt2m_engine.generate import Settings

    clip = gen.generate("a person walks forward", Settings(seconds=3.0, loop=True, in_place=True, fps=24, **FAST)).clip
    assert clip.fps == 24 and clip.num_frames == 73  # 3 s at 24 fps plus the closing frame
    np.testing.assert_allclose(clip.rotations[-1], clip.rotations[0], atol=1e-6)
    assert np.ptp(clip.root_translation[:, :2], axis=0).max() < 1e-9  # in place
    assert np.linalg.norm(clip.root_motion[-1]) > 0.5  # ...and the walk is kept in its own channel
    save_clip(clip, tmp_path / "l.npz")
    np.testing.assert_allclose(load_clip(tmp_path / "l.npz").root_motion, clip.root_motion, atol=1e-6)
    assert loop_positions(clip, 3).shape[0] == 3 * 72 + 1


def test_a_path_is_followed_and_regenerating_one_part_keeps_the_rest(gen):
    from pgt2m_engine.generate import Settings

    path = GroundPath(np.stack([np.linspace(0, 8, 50), np.sin(np.linspace(0, 2 * np.pi, 50))], axis=1))
    r = gen.generate("a person walks forward", Settings(seconds=4.0, **FAST), Constraints(path=path))
    assert path_distance(r.clip, path) < 0.10
    r = gen.generate("a person walks forward, then bows, then waves with the right hand", Settings(seconds=6.0, **FAST))
    again = gen.regenerate(r, 1, Settings(seconds=6.0, seed=9, **FAST))
    a, b = r.spans[1]
    moved = np.linalg.norm(again.clip.positions() - r.clip.positions(), axis=-1).max(axis=1)
    assert moved[:a].max() < 1e-4 and moved[b:].max() < 1e-4 and moved[a:b].max() > 0.01


def test_a_key_on_a_guide_poses_frame_is_the_key(gen):
    """Guide poses and keys fix the same columns (root height and rotations): the key keeps its
    frame and the guide pose moves out of its way (two poses a frame apart would be a jump)."""
    from pgt2m_engine.sampling.guidance import GUIDE_GAP
    from pgt2m_engine.generate import Settings

    source = gen.generate("a person waves with the right hand", Settings(seconds=4.0, seed=2, **FAST)).clip
    first = gen.generate("a person bows", Settings(seconds=4.0, **FAST))
    frame = first.guide_frames[0]
    key = Key(frame, source.rotations[60], np.array([0.0, 0.0, source.root_translation[60, 2]]))
    r = gen.generate("a person bows", Settings(seconds=4.0, **FAST), Constraints([key]))
    assert abs(r.guide_frames[0] - frame) >= GUIDE_GAP and key_errors(r.clip, [key])["joint_m"] < 0.02


def test_regenerating_keeps_the_direction_of_a_turn_said_without_one(gen):
    from pgt2m_engine.generate import Settings

    prompt = "a person walks forward, then turns around, then waves with the right hand"
    r = gen.generate(prompt, Settings(seconds=6.0, seed=0, **FAST))
    for seed in range(1, 6):  # whichever way each of these seeds would draw it
        again = gen.regenerate(r, 1, Settings(seconds=6.0, seed=seed, **FAST))
        assert again.clip.generation["turns"] == r.clip.generation["turns"]
        twice = gen.regenerate(again, 1, Settings(seconds=6.0, seed=seed + 10, **FAST))
        assert twice.clip.generation["turns"] == r.clip.generation["turns"]


@pytest.mark.parametrize("extra, problem", [
    (["--keys", "{d}/k.npz"], "outside the clip"),
    (["--path", "{d}/p1.json"], "at least two points"),
    (["--loop", "--path", "{d}/p2.json"], "loop"),
    (["--fps", "23"], "fps must be one of"),
    (["--start-pose", "{d}/missing.npz"], "no such file"),
    (["--timeline", "{d}/p2.json"], "replaces the prompt"),
])
def test_bad_constraints_on_the_command_line_are_one_line_and_write_nothing(tmp_path, capsys, extra, problem):
    np.savez(tmp_path / "k.npz", times=np.array([30.0]), root_translation=np.zeros((1, 3)))
    (tmp_path / "p1.json").write_text(json.dumps({"points": [[0, 0]]}))
    (tmp_path / "p2.json").write_text(json.dumps({"points": [[0, 0], [2, 0]]}))
    code = main(["generate", "a person walks", "--seconds", "4", "--out", str(tmp_path / "a.npz")]
                + [a.format(d=tmp_path) for a in extra])
    err = capsys.readouterr().err
    assert code == 2 and problem in err and err.count("\n") == 1
    assert not (tmp_path / "a.npz").exists()


def test_export_fbx_without_a_bpy_python_is_one_clear_line(tmp_path, capsys, monkeypatch):
    from pgt2m_engine.cli import blender_runner

    save_clip(_clip(), tmp_path / "c.npz")
    monkeypatch.setattr(blender_runner, "REPO", tmp_path)  # a checkout without .venv-bpy
    assert main(["export", str(tmp_path / "c.npz"), "--fbx", str(tmp_path / "c.fbx")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no Python with bpy" in err and not (tmp_path / "c.fbx").exists()


@needs_model
def test_generate_a_timeline_file_and_continue_it_from_the_command_line(tmp_path, capsys):
    doc = {"sub_actions": [{"text": "a person walks forward", "start": 0, "end": 7},
                           {"text": "a person waves with the right hand", "start": 7, "end": 12}]}
    (tmp_path / "t.json").write_text(json.dumps(doc))
    assert main(["generate", "--timeline", str(tmp_path / "t.json"), "--steps", "2", "--fps", "30",
                 "--out", str(tmp_path / "a.npz"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frames"] == 12 * 30 - 1 and out["generation"]["windows"] == 2
    assert [e["text"] for e in out["timeline"]["sub_actions"]] == [e["text"] for e in doc["sub_actions"]]
    assert main(["generate", "a person bows", "--seconds", "2", "--steps", "2", "--start-pose", str(tmp_path / "a.npz"),
                 "--out", str(tmp_path / "b.npz")]) == 0
    a, b = load_clip(tmp_path / "a.npz"), load_clip(tmp_path / "b.npz")
    assert np.linalg.norm(b.positions()[0] - a.positions()[-1], axis=-1).mean() < 0.02


def test_a_prompts_json_timeline_fed_back_gives_the_same_motion(tmp_path, capsys):
    """``generate --json`` reports the timeline "ready to edit and feed back": unedited, with the
    same seed, it must give the same clip (it carries the prompt, read as the prompt's run read it)."""
    prompt = "a person walks forward, then waves with the left hand"
    assert main(["generate", prompt, "--seconds", "4", "--seed", "5", "--steps", "2", "--out", str(tmp_path / "a.npz"),
                 "--json"]) == 0
    timeline = json.loads(capsys.readouterr().out)["timeline"]
    assert timeline["prompt"] == prompt
    (tmp_path / "t.json").write_text(json.dumps(timeline))
    assert main(["generate", "--timeline", str(tmp_path / "t.json"), "--seed", "5", "--steps", "2",
                 "--out", str(tmp_path / "b.npz")]) == 0
    a, b = load_clip(tmp_path / "a.npz"), load_clip(tmp_path / "b.npz")
    assert np.abs(a.positions() - b.positions()).max() == 0.0


def test_export_glb_runs_blenders_exporter_in_the_bpy_venv(tmp_path, capsys):
    from pgt2m_engine.cli import blender_runner

    python = blender_runner.REPO / ".venv-bpy" / "bin" / "python"
    if not python.is_file():
        pytest.skip(f"{python} not found (a venv with the bpy wheel)")
    save_clip(_clip(), tmp_path / "c.npz")
    assert main(["export", str(tmp_path / "c.npz"), "--glb", str(tmp_path / "c.glb"), "--rig", "mixamo", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rig"] == "mixamo" and out["frames"] == 30
    assert (tmp_path / "c.glb").read_bytes()[:4] == b"glTF"


def test_a_path_that_starts_away_from_the_start_pose_is_warned_about():
    key = Key(0, _clip().rotations[0], np.array([2.0, 0.0, 0.9]))
    (line,) = Constraints([key], GroundPath(np.array([[0.0, 0.0], [3.0, 0.0]]))).warnings()
    assert "path starts 2.00 m from the start pose" in line


def test_a_standing_loop_does_not_drift_and_a_walking_loop_keeps_its_travel():
    from pgt2m_engine.control.trajectory import close_loop

    standing = _walk_features(speed=0.01, turn=0.02)
    standing[:, 136:140] = 1.0  # both feet down all along
    closed = close_loop(standing)
    assert abs(closed[:, 3].sum()) < 1e-5 and np.abs(closed[:, 1:3].mean(axis=0)).max() < 1e-7
    walking = _walk_features(speed=0.06, turn=0.02)
    walking[::2, [136, 138]], walking[1::2, [137, 139]] = 1.0, 1.0  # one foot down at a time
    closed = close_loop(walking)
    assert abs(closed[:, 3].sum()) < 1e-5 and np.allclose(closed[:, 1:3], walking[:, 1:3])


def test_cyclic_cleanup_treats_the_seam_like_any_other_frame():
    from pgt2m_engine.cleanup import detect_contacts, fix_feet_cyclic

    clip = _clip(40)
    offset = clip.root_translation[-1] - clip.root_translation[0] + np.array([1 / 39, 0, 0])
    contacts = detect_contacts(clip.positions())
    fixed = fix_feet_cyclic(clip, contacts, offset, pad=10)
    assert fixed.num_frames == 40
    again = fix_feet_cyclic(replace(clip, rotations=np.roll(clip.rotations, -5, axis=0),
                                    root_translation=np.concatenate([clip.root_translation[5:], clip.root_translation[:5] + offset])),
                            np.roll(contacts, -5, axis=0), offset, pad=10)
    np.testing.assert_allclose(again.rotations[10:30], fixed.rotations[15:35], atol=1e-6)  # where it starts does not matter
