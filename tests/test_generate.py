"""Text to motion with the shipped model: CLI contract, bad input, determinism, no torch."""

import json
import subprocess
import sys

import numpy as np
import pytest

from pgt2m_engine.assets import assets_dir
from pgt2m_engine.cli import main
from pgt2m_engine.motion.clip import load_clip

HAS_MODEL = (assets_dir() / "model" / "denoiser.onnx").is_file()
needs_model = pytest.mark.skipif(not HAS_MODEL, reason="no shipped model in assets/model (run pgt2m export-model)")


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("argv, problem", [
    (["   ", "--out", "{d}/a.npz"], "empty"),
    (["a person walks", "--out", "{d}/a.npz", "--seconds", "0.5"], "out of range"),
    (["a person walks", "--out", "{d}/a.npz", "--seconds", "121"], "out of range"),
    (["a person walks", "--out", "{d}/a.npz", "--steps", "0"], "steps"),
    (["a person walks", "--out", "{d}/missing/a.npz"], "does not exist"),
    (["a person walks", "--out", "{d}/a.txt"], ".npz"),
    (["a person walks", "--out", "{d}/a.npz", "--pick", "x"], "I:POSE"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, argv, problem):
    code, _, err = run(["generate"] + [a.format(d=tmp_path) for a in argv], capsys)
    assert code == 2 and problem in err and err.count("\n") == 1
    assert not list(tmp_path.rglob("*.npz"))


@needs_model
def test_generate_writes_a_valid_clip_with_provenance(tmp_path, capsys):
    out = tmp_path / "c.npz"
    code, text, _ = run(["generate", "a person walks forward, then waves with the right hand", "--seconds", "3",
                         "--seed", "5", "--out", str(out), "--bvh", str(tmp_path / "c.bvh")], capsys)
    assert code == 0, text
    clip = load_clip(out)
    assert clip.num_frames == 60 and clip.fps == 20.0 and clip.seed == 5
    assert clip.sub_actions == ["a person walks forward", "a person waves with the right hand"]
    assert len(clip.guides) == 2 and clip.guides[0]["source"] == "memory" and clip.model.startswith("pgt2m-default@")
    with np.load(out) as npz:
        assert json.loads(str(npz["guides"]))[1]["cluster"] >= 0
    assert (tmp_path / "c.bvh").read_text().startswith("HIERARCHY")


@needs_model
def test_same_seed_same_motion_and_batch_order(tmp_path, capsys):
    prompts = tmp_path / "p.txt"
    prompts.write_text("a person kicks\n\na person bows\n")
    code, _, _ = run(["generate", "--prompts", str(prompts), "--out-dir", str(tmp_path / "d"), "--seconds", "2", "--seed", "3"], capsys)
    assert code == 0
    a, b = load_clip(tmp_path / "d" / "0000.npz"), load_clip(tmp_path / "d" / "0001.npz")
    assert (a.text, b.text) == ("a person kicks", "a person bows")
    run(["generate", "a person kicks", "--seconds", "2", "--seed", "3", "--out", str(tmp_path / "again.npz")], capsys)
    np.testing.assert_allclose(load_clip(tmp_path / "again.npz").positions(), a.positions(), atol=1e-5)


@needs_model
def test_inference_works_without_torch():
    # torch made unimportable, as inside Blender (spaCy's thinc would otherwise pick it up)
    code = ("import sys; sys.modules['torch'] = None; from pgt2m_engine.generate import Generator, Settings; "
            "clip = Generator().generate('a person walks', Settings(seconds=1, steps=2)).clip; "
            "assert clip.num_frames == 20")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


@needs_model
def test_a_picked_pose_is_the_pose_at_its_frame():
    """Guide-pose imputation: with cleanup off (which moves planted legs), the generated body at
    the guide's frame is the picked pose."""
    from pgt2m_engine.evaluation.guide_distance import pick_distance
    from pgt2m_engine.generate import Generator, Settings

    gen = Generator()
    prompt = "a person walks forward, then bows"
    emb = gen.encoder.encode(["a person bows"])[0]
    pose = gen.retriever.candidates(emb, np.random.default_rng(0), top_clusters=1, per_cluster=1)[0][0].pose_id
    d = pick_distance(gen, prompt, 1, pose, Settings(seconds=4.0, steps=5, cleanup=False))
    result = gen.generate(prompt, Settings(seconds=4.0, steps=5, cleanup=False, picks={1: pose}))
    a, b = result.spans[1]
    assert d.distance_cm < 1.0 and a <= d.frame < b
    loose = gen.generate(prompt, Settings(seconds=4.0, steps=5, cleanup=False, picks={1: pose}, pose_strength=0.0))
    assert not np.allclose(loose.clip.rotations[d.frame], result.clip.rotations[d.frame], atol=1e-3)


@needs_model
def test_a_picked_wave_pose_decides_which_hand_waves():
    """The picked pose's own text joins its sub-action's: a left-hand wave pose makes "a person
    waves" wave the left hand, a right-hand one the right (evaluation/realism.py picks them)."""
    from pgt2m_engine.evaluation.realism import picked_pose, waving_share
    from pgt2m_engine.generate import Generator, Settings

    gen = Generator()
    for side in ("left", "right"):
        pose = picked_pose(gen, f"wave-{side}")
        p = gen.generate("a person waves", Settings(seconds=4.0, seed=1, picks={0: pose})).clip.positions()
        assert waving_share(p, side) > 0.5, side


@needs_model
def test_a_guide_pose_stands_at_the_height_it_was_taken_at():
    """A crouch guide puts the pelvis down where the crouch had it, not over straight legs."""
    from pgt2m_engine.generate import Generator, Settings

    gen = Generator()
    result = gen.generate("a person bends down to pick something up", Settings(seconds=4.0, steps=5, cleanup=False))
    (guide,), (frame,) = result.guides, result.guide_frames
    want = gen.retriever.height(guide.pose_id)
    assert np.isfinite(want)
    # decoding sets the clip on the floor (a constant shift of a few cm, from the model's drift)
    assert result.clip.root_translation[frame, 2] == pytest.approx(want, abs=0.05)


@needs_model
def test_durations_divide_the_clip_and_are_recorded(tmp_path, capsys):
    out = tmp_path / "c.npz"
    code, text, err = run(["generate", "a person walks forward, then bows", "--seconds", "4", "--durations", "1,3",
                           "--steps", "3", "--out", str(out), "--json"], capsys)
    assert code == 0, err
    record = json.loads(text)
    assert [s["frames"] for s in record["sub_actions"]] == [[0, 20], [20, 80]]
    assert [s["turn"] for s in record["sub_actions"]] == load_clip(out).generation["turns"]
    clip = load_clip(out)
    assert clip.generation["durations"] == [1.0, 3.0] and clip.generation["steps"] == 3
    assert clip.generation["sampler"] == "ddim" and clip.generation["guidance"] > 0
    code, _, err = run(["generate", "a person walks forward, then bows", "--durations", "1,2,3", "--steps", "3",
                        "--out", str(tmp_path / "d.npz")], capsys)
    assert code == 2 and "3 durations for 2 sub-actions" in err and err.count("\n") == 1


@needs_model
def test_a_sub_action_outside_the_training_data_gets_a_warning(tmp_path, capsys):
    code, text, err = run(["generate", "a person walks forward, then swims", "--seconds", "2", "--steps", "2",
                           "--out", str(tmp_path / "c.npz"), "--json"], capsys)
    assert code == 0
    warnings = json.loads(text)["warnings"]
    assert len(warnings) == 1 and warnings[0].startswith("'a person swims' is not in the training data; nearest: '")
    assert f"warning: {warnings[0]}" in err


@pytest.mark.parametrize("argv, problem", [
    (["...", "--out", "{d}/a.npz"], "has no words"),
    (["12345", "--out", "{d}/a.npz"], "has no words"),
    (["\U0001F600\U0001F57A", "--out", "{d}/a.npz"], "has no words"),
    (["a person walks", "--out", "{d}/a.npz", "--seed", "-1"], "seed must be a whole number 0..2147483647"),
    (["a person walks", "--out", "{d}/a.npz", "--seed", "9223372036854775808"], "seed must be"),
    (["a person walks", "--out", "{d}/a.npz", "--seed", "2147483648"], "seed must be a whole number 0..2147483647"),
    (["a person walks", "--out", "{d}/a.npz", "--guidance", "1e30"], "guidance must be 0..20"),
    (["a person walks", "--out", "{d}/a.npz", "--guidance", "nan"], "guidance must be"),
    (["a person walks", "--out", "{d}/a.npz", "--pose-strength", "2"], "pose strength must be 0..1"),
    (["a person walks", "--out", "{d}/a.npz", "--durations", "1,x"], "--durations"),
    (["a person walks", "--out", "{d}/a.npz", "--durations", "-1"], "durations must be positive"),
    (["a person walks", "--out", "{d}/a.npz", "--bvh", "{d}/dir.bvh"], "is a folder"),
])
def test_bad_settings_are_one_line_before_anything_is_written(tmp_path, capsys, argv, problem):
    (tmp_path / "dir.bvh").mkdir()
    code, _, err = run(["generate"] + [a.format(d=tmp_path) for a in argv], capsys)
    assert code == 2 and problem in err and err.count("\n") == 1, err
    assert not list(tmp_path.rglob("*.npz"))


@needs_model
def test_batch_rerun_skips_existing_clips_and_cleans_stale_temporaries(tmp_path, capsys):
    prompts = tmp_path / "p.txt"
    prompts.write_text("a person kicks\na person bows\n")
    out = tmp_path / "d"
    args = ["generate", "--prompts", str(prompts), "--out-dir", str(out), "--seconds", "1", "--steps", "2"]
    assert run(args, capsys)[0] == 0
    first = (out / "0000.npz").stat().st_mtime_ns
    (out / "0001.npz").unlink()
    stale = out / ".0001.npz.abcd1234.npz"  # what a killed run leaves
    stale.write_bytes(b"half")
    assert run(args + ["--skip-existing"], capsys)[0] == 0
    assert (out / "0000.npz").stat().st_mtime_ns == first and (out / "0001.npz").is_file() and not stale.exists()


@needs_model
def test_sigterm_during_a_batch_leaves_no_temporary_file(tmp_path):
    import signal
    import time

    prompts = tmp_path / "p.txt"
    prompts.write_text("a person walks forward, then waves\n" * 30)
    out = tmp_path / "d"
    proc = subprocess.Popen([sys.executable, "-m", "pgt2m_engine", "generate", "--prompts", str(prompts), "--out-dir", str(out),
                             "--seconds", "10", "--steps", "60"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (out / "0000.npz").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.strip().splitlines()[-1] == "pgt2m: interrupted"
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]


@needs_model
def test_on_step_reports_every_step_and_cancels():
    """The progress hook: called before the first step and after each; False stops the work."""
    from pgt2m_engine.generate import GenerationCancelled, Generator, Settings

    gen = Generator()
    seen = []
    result = gen.generate("a person walks", Settings(seconds=2.0, steps=3), on_step=lambda done, total: seen.append((done, total)) or True)
    assert seen == [(0, 3), (1, 3), (2, 3), (3, 3)]
    again = gen.regenerate(result, 0, Settings(seconds=2.0, steps=2, seed=1), on_step=lambda done, total: seen.append(done) or True)
    assert seen[-3:] == [0, 1, 2] and again.clip.num_frames == result.clip.num_frames
    with pytest.raises(GenerationCancelled, match="after 1 of 3"):
        gen.generate_timeline(result.timeline, Settings(steps=3), on_step=lambda done, total: done < 1)


@needs_model
def test_the_model_reads_its_schedule_from_model_json(tmp_path):
    """model.json's "schedule" is the one sampling uses; the shipped one predates the record and
    gets the default it was trained with; a broken record is one line naming the file."""
    from pgt2m_engine.generate import GenerationError, MotionModel
    from pgt2m_engine.sampling.schedule import DEFAULT_SCHEDULE, Schedule

    assert MotionModel().schedule == DEFAULT_SCHEDULE
    shipped = assets_dir() / "model"
    for name in ("denoiser.onnx", "pose_encoder.onnx"):
        (tmp_path / name).symlink_to(shipped / name)
    meta = json.loads((shipped / "model.json").read_text())
    (tmp_path / "model.json").write_text(json.dumps(meta | {"schedule": Schedule(500).as_record()}))
    assert MotionModel(tmp_path).schedule == Schedule(500)
    (tmp_path / "model.json").write_text(json.dumps(meta | {"schedule": {"kind": "linear"}}))
    with pytest.raises(GenerationError, match="model.json: schedule must be") as err:
        MotionModel(tmp_path)
    assert "\n" not in str(err.value)
