"""A command's outputs land all together or not at all, errors name the user's paths, and what
libraries print stays out of a successful run (issue 31); export and generate name and shape the
files they write (issue 27 items 6 and 9)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from pgt2m_engine.atomic import atomic_outputs, remove_stale_temporaries
from pgt2m_engine.rig.bvh.reader import read_bvh
from pgt2m_engine.cli import main
from pgt2m_engine.motion.clip import MotionClip, save_clip
from pgt2m_engine.motion.rotations import qidentity
from pgt2m_engine.motion.skeleton import REST_OFFSETS

RIGS = os.path.join(os.path.dirname(__file__), "data", "rigs")


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _clip(tmp_path, frames=40):
    return save_clip(MotionClip(qidentity((frames, 22)), np.tile(REST_OFFSETS[0], (frames, 1)), 20.0), tmp_path / "c.npz")


# --- atomic_outputs -------------------------------------------------------------------------------


def test_a_failure_keeps_every_existing_file_and_leaves_no_temporary(tmp_path):
    old = tmp_path / "o.npz"
    old.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_outputs({"clip": old, "bvh": tmp_path / "o.bvh"}) as tmp:
            tmp["clip"].write_bytes(b"new")
            raise RuntimeError("the BVH failed")
    assert old.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["o.npz"]


def test_a_folder_target_fails_before_anything_is_written(tmp_path):
    (tmp_path / "m.json").mkdir()
    ran = []
    with pytest.raises(IsADirectoryError) as exc:
        with atomic_outputs({"clip": tmp_path / "o.npz", "map": tmp_path / "m.json"}):
            ran.append(True)
    assert not ran and exc.value.filename == str(tmp_path / "m.json") and not (tmp_path / "o.npz").exists()


def test_errors_name_the_target_not_the_temporary(tmp_path):
    target = tmp_path / "o.bvh"
    with pytest.raises(OSError) as exc:
        with atomic_outputs({"bvh": target}) as tmp:
            raise PermissionError(13, "Permission denied", str(tmp["bvh"]))
    assert exc.value.filename == str(target)


def test_stale_temporaries_of_a_live_writer_are_kept(tmp_path):
    target = tmp_path / "0000.npz"
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        dead_tmp = tmp_path / f".0000.npz.{int(gone.stdout)}-abcdefgh.npz"
        live_tmp = tmp_path / f".0000.npz.{live.pid}-abcdefgh.npz"
        dead_tmp.write_bytes(b"x")
        live_tmp.write_bytes(b"x")
        assert remove_stale_temporaries(target) == 1
        assert live_tmp.exists() and not dead_tmp.exists()
    finally:
        live.kill()
        live.wait()


# --- the command line -----------------------------------------------------------------------------


def test_generate_with_an_output_it_cannot_create_keeps_the_existing_clip(tmp_path, capsys):
    old = tmp_path / "o.npz"
    old.write_bytes(b"old")
    code, _, err = run(["generate", "a person walks forward", "--seconds", 2, "--out", old, "--bvh", "/proc/x.bvh"], capsys)
    assert code == 2 and err.startswith("pgt2m: error: /proc/x.bvh:") and err.count("\n") == 1
    assert old.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["o.npz"]


def test_import_with_a_folder_as_map_writes_no_clip(tmp_path, capsys):
    (tmp_path / "m.json").mkdir()
    code, _, err = run(["import", f"{RIGS}/mixamo.bvh", "--out", tmp_path / "o.npz", "--write-map", tmp_path / "m.json"], capsys)
    assert code == 2 and f"{tmp_path / 'm.json'}: Is a directory" in err and not (tmp_path / "o.npz").exists()


def test_import_max_seconds(tmp_path, capsys):
    code, out, _ = run(["import", f"{RIGS}/mixamo.bvh", "--out", tmp_path / "o.npz", "--max-seconds", 0.05, "--json"], capsys)
    assert code == 0 and json.loads(out.splitlines()[-1])["frames"] == 1


def test_export_bvh_in_metres_at_the_asked_rate(tmp_path, capsys):
    clip = _clip(tmp_path)  # 40 frames at 20 fps: 0..1.95 s
    code, out, _ = run(["export", clip, "--bvh", tmp_path / "o.bvh", "--fps", 24], capsys)
    assert code == 0 and out.startswith(f"wrote {tmp_path / 'o.bvh'}: 47 frames at 24 fps (1.96 s), in m")
    motion = read_bvh(tmp_path / "o.bvh")
    height = motion.world_positions()[0, :, 1].max() - motion.world_positions()[0, :, 1].min()
    assert motion.num_frames == 47 and abs(motion.fps - 24) < 1e-3 and 1.2 < height < 2.0  # metres: human size
    code, _, _ = run(["export", clip, "--bvh", tmp_path / "cm.bvh", "--unit", "cm"], capsys)
    assert code == 0 and read_bvh(tmp_path / "cm.bvh").world_positions()[0, :, 1].max() > 100


def test_export_to_a_folder_names_the_folder(tmp_path, capsys):
    (tmp_path / "o.bvh").mkdir()
    code, _, err = run(["export", _clip(tmp_path), "--bvh", tmp_path / "o.bvh"], capsys)
    assert code == 2 and err == f"pgt2m: error: {tmp_path / 'o.bvh'}: Is a directory\n"


@pytest.mark.parametrize("python, said", [("/bin/true", "it printed nothing"), ("/bin/echo", "it printed '-m pgt2m_blender")])
def test_export_through_a_python_without_bpy(tmp_path, capsys, python, said):
    code, _, err = run(["export", _clip(tmp_path), "--glb", tmp_path / "o.glb", "--python", python], capsys)
    assert code == 2 and said in err and "Python with the bpy module" in err and err.count("\n") == 1


def test_timeline_with_another_length_is_an_error(tmp_path, capsys):
    path = tmp_path / "t.json"
    path.write_text(json.dumps({"sub_actions": [{"text": "a person walks forward", "start": 0, "end": 8}]}))
    code, _, err = run(["generate", "--timeline", path, "--seconds", 4, "--out", tmp_path / "o.npz"], capsys)
    assert code == 2 and "--seconds 4: the timeline" in err and "lasts 8 s" in err


@pytest.mark.parametrize("value", ["1e308,1e308", "nan,1", "inf,1"])
def test_absurd_durations(tmp_path, capsys, value):
    code, _, err = run(["generate", "a person walks, then waves", "--durations", value, "--out", tmp_path / "o.npz"], capsys)
    assert code == 2 and "is not a duration" in err and err.count("\n") == 1


def test_generate_names_every_file_and_skip_existing_says_so(tmp_path, capsys):
    out = [tmp_path / n for n in ("g.npz", "g.bvh", "g.png")]
    code, text, _ = run(["generate", "a person walks forward", "--seconds", 1, "--out", out[0], "--bvh", out[1],
                         "--preview", out[2]], capsys)
    assert code == 0 and text.startswith(f"wrote {out[0]}, {out[1]}, {out[2]}: 1.0 s")
    (tmp_path / "p.txt").write_text("a person walks forward\n")
    (tmp_path / "d").mkdir()
    save_clip(MotionClip(qidentity((2, 22)), np.tile(REST_OFFSETS[0], (2, 1)), 20.0), tmp_path / "d" / "0000.npz")
    code, text, _ = run(["generate", "--prompts", tmp_path / "p.txt", "--out-dir", tmp_path / "d", "--skip-existing"], capsys)
    assert code == 0 and text == f"skipped 1 of 1 clips already in {tmp_path / 'd'} (--skip-existing)\n"


def test_library_output_is_held_back_and_folded_into_an_error():
    """What C libraries write to descriptor 2 and Python warnings stay out of the terminal; the
    command's own stderr lines go through; the first held line is there for an error line."""
    code = textwrap.dedent("""
        import os, sys, warnings
        from pgt2m_engine.cli import _library_output
        with _library_output() as chatter:
            os.write(2, b"\\x1b[0;93m[W:onnxruntime] telemetry\\x1b[m\\n")
            warnings.warn("overflow encountered in subtract", RuntimeWarning)
            print("warning: the command's own", file=sys.stderr)
            held = chatter()
        print(held)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.stderr == "warning: the command's own\n"
    assert proc.stdout == " (also: overflow encountered in subtract)\n"
