"""The reader gate (limits.py) and the readers behind it: what a hostile but ordinary user can hand
the tools (issue 31) is one Pgt2mError line naming the file, the field and the value."""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from bvh_fixtures import write_chain_bvh
from pgt2m_engine import limits
from pgt2m_engine.rig.bvh import reader as bvh_reader
from pgt2m_engine.rig.bvh.reader import BvhError, read_bvh
from pgt2m_engine.control.constraints import load_path
from pgt2m_engine.corpus.library import read_captions
from pgt2m_engine.errors import Pgt2mError
from pgt2m_engine.rig.humanml3d import HumanML3DError, load_new_joints
from pgt2m_engine.rig.importers import import_motion
from pgt2m_engine.control.keys import load_keys
from pgt2m_engine.motion.support import clearance
from pgt2m_engine.control.timeline import load_timeline

RIGS = Path(__file__).parent / "data" / "rigs"


# --- the gate: regular files only, sized before reading, UTF-8 with or without a BOM ---------


def test_fifo_device_folder_and_missing_are_refused_without_opening(tmp_path):
    fifo = tmp_path / "x.bvh"
    os.mkfifo(fifo)  # opening it would block: the gate must not
    (tmp_path / "zero.json").symlink_to("/dev/zero")
    cases = {fifo: "not a regular file", tmp_path / "zero.json": "not a regular file", tmp_path: "is a folder",
             tmp_path / "no\nsuch.json": "no such file"}
    for path, problem in cases.items():
        with pytest.raises(Pgt2mError, match=problem) as exc:
            limits.read_bytes(path, 100, "file")
        assert "\n" not in str(exc.value)  # a newline in a name is shown as \n
    with pytest.raises(BvhError, match="not a regular file"):
        read_bvh(fifo)


def test_size_is_checked_before_reading(tmp_path):
    path = tmp_path / "t.json"
    path.write_bytes(b"[" + b" " * 200 + b"]")
    with pytest.raises(limits.LimitError, match=r"the timeline is 202 bytes; the limit is .* \(100 bytes\)"):
        limits.read_bytes(path, 100, "timeline")  # a size just over a limit does not read as equal to it


def test_text_utf8_with_bom_accepted_latin1_named(tmp_path):
    path = tmp_path / "p.txt"
    path.write_bytes(b"\xef\xbb\xbfa person walks\n")
    assert limits.read_text(path) == "a person walks\n"
    path.write_bytes("caf\xe9".encode("latin-1"))
    with pytest.raises(Pgt2mError, match=r"not UTF-8 text \(byte 0xe9 at offset 3\)"):
        limits.read_text(path)


def test_json_depth_and_non_finite_constants(tmp_path):
    path = tmp_path / "m.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(limits.LimitError, match="nested 100000 deep"):
        limits.read_json(path, "map")
    path.write_text('{"end": Infinity}')
    with pytest.raises(Pgt2mError, match="Infinity is not a number JSON allows"):
        limits.read_json(path, "map")


def _npz_with(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(f"{name}.npy", data)
    return path


def _npy(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=True)
    return buf.getvalue()


def test_npz_total_cap_checked_before_any_member_is_inflated(tmp_path, monkeypatch):
    path = _npz_with(tmp_path / "k.npz", {k: _npy(np.zeros(40_000)) for k in ("times", "rotations", "root_translation")})
    monkeypatch.setattr(limits, "MAX_NPZ_BYTES", 700_000)  # each member 320 KB: two fit, three do not
    with pytest.raises(limits.LimitError, match=r"inflate to 0.9 MiB; the limit is 0.6676 MiB \(700,000 bytes\) together"):
        limits.npz_members(path, ("times", "rotations", "root_translation"))
    assert set(limits.npz_members(path, ("times", "rotations"))) == {"times", "rotations"}


def test_npz_header_larger_than_member_and_pickles_refused(tmp_path):
    header = io.BytesIO()
    np.lib.format.write_array_header_2_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**9,)})
    path = _npz_with(tmp_path / "c.npz", {"times": header.getvalue() + b"\0" * 64})
    with pytest.raises(limits.LimitError, match="declares shape"):
        limits.npz_members(path, ("times",))
    path = _npz_with(tmp_path / "p.npz", {"times": _npy(np.array([{"x": 1}], dtype=object))})
    with pytest.raises(Pgt2mError, match="pickled"):
        limits.npz_members(path, ("times",))


# --- BVH: blocks, the joints x frames cap, --max-seconds, a BOM ---------------------------------


def test_bvh_block_parser_matches_across_block_edges(tmp_path, monkeypatch):
    frames = np.random.default_rng(1).normal(size=(50, 12)) * 30
    path = write_chain_bvh(tmp_path / "c.bvh", frames=frames)
    whole = read_bvh(path)
    monkeypatch.setattr(bvh_reader, "_BLOCK", 7)  # every value split across reads somewhere
    small = read_bvh(path)
    np.testing.assert_array_equal(whole.rotations, small.rotations)
    np.testing.assert_array_equal(whole.translations, small.translations)


def _declared(tmp_path: Path, joints: int, frames: int) -> Path:
    """A small file whose header declares ``joints`` joints without channels and ``frames`` frames."""
    lines = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0", "CHANNELS 0"]
    for j in range(1, joints):
        lines += [f"JOINT j{j}", "{", "OFFSET 0 1 0", "CHANNELS 0"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * joints + ["MOTION", f"Frames: {frames}", "Frame Time: 0.016666"]
    path = tmp_path / "declared.bvh"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_bvh_joints_times_frames_cap_names_the_way_out(tmp_path):
    path = _declared(tmp_path, 1024, 216_000)  # 40 KB that once allocated 7 GB
    with pytest.raises(BvhError, match=r"221,184,000 joint-frames; the limit is 4,500,000 .*--max-seconds"):
        read_bvh(path)
    assert read_bvh(path, max_seconds=10).num_frames == 600  # the first part of the take


def test_bvh_with_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "bom.bvh"
    path.write_bytes(b"\xef\xbb\xbf" + (RIGS / "mixamo.bvh").read_bytes())
    assert read_bvh(path).names == read_bvh(RIGS / "mixamo.bvh").names


def test_limit_message_shows_the_excess(tmp_path):
    with pytest.raises(limits.LimitError, match=r"3600.072 s of motion; the limit is 3600 s"):
        limits.check_frames(216_000, 1 / 0.016667, "x")


# --- HumanML3D .npy ------------------------------------------------------------------------------


@pytest.mark.parametrize("make, problem", [
    (lambda p: np.save(p, np.full((4, 22, 3), "a")), "real numbers"),
    (lambda p: np.save(p, np.ones((4, 22, 3), np.complex64)), "real numbers"),
    (lambda p: p.write_bytes(b""), "it is empty"),
    (lambda p: np.savez(open(p, "wb"), x=np.zeros(3)), "not a .npy array"),
    (lambda p: np.lib.format.open_memmap(p, "w+", np.float32, (72_001, 22, 3)), "3600.05 s of motion.*--max-seconds"),
])
def test_humanml3d_bad_files(tmp_path, make, problem):
    path = tmp_path / "j.npy"
    make(path)
    with pytest.raises(HumanML3DError, match=problem):
        load_new_joints(path)


def test_humanml3d_first_seconds_of_a_long_take(tmp_path):
    path = tmp_path / "j.npy"
    np.lib.format.open_memmap(path, "w+", np.float32, (72_001, 22, 3))
    assert load_new_joints(path, max_seconds=2).shape == (40, 22, 3)


# --- keys, timelines, paths, captions: the field and the value -----------------------------------


@pytest.mark.parametrize("arrays, problem", [
    (dict(times=np.array(["a", "b"]), root_translation=np.zeros((2, 3))), "'times' must hold real numbers, not <U1"),
    (dict(times=np.array([0.0, 1.0]), rotations=np.ones((2, 22, 4), np.complex64)), "'rotations' must hold real numbers"),
    (dict(frames=np.array([0, 10]), fps=np.array([20.0, 30.0]), root_translation=np.zeros((2, 3))), "'fps' must be one"),
    (dict(times=np.array([0.0, 1e300]), root_translation=np.zeros((2, 3))), "'times' puts a key at 1e\\+300 s"),
    (dict(times=np.array([0.0, 1.0]), root_translation=np.full((2, 3), 1e9)), "reaches 1e\\+09 m"),
])
def test_keys_file_types(tmp_path, arrays, problem):
    path = tmp_path / "k.npz"
    np.savez(path, **arrays)
    with pytest.raises(Pgt2mError, match=problem):
        load_keys(path)


@pytest.mark.parametrize("item, problem", [
    ({"simultaneous": "false"}, '"simultaneous" must be true or false'),
    ({"start": False, "end": True}, '"start" must be a number of seconds, got \'False\''),
    ({"end": "4"}, '"end" must be a number of seconds'),
    ({"pose": 1.5}, '"pose" must be a pose id'),
])
def test_timeline_field_types(tmp_path, item, problem):
    path = tmp_path / "t.json"
    entry = {"text": "a person walks forward", "start": 0, "end": 4, **item}
    path.write_text(json.dumps({"sub_actions": [{"text": "a person stands", "start": 0, "end": 4}, entry]}))
    with pytest.raises(Pgt2mError, match=problem):
        load_timeline(path)


@pytest.mark.parametrize("doc, problem", [
    ('{"points": [[0, 0], [1e9, 0]]}', '"points" reaches 1e\\+09; the limit is 10000 m'),
    ('{"points": [[-1e308, 0], [1e308, 0]]}', "reaches 1e\\+308"),
    ('{"points": [[0, 0], [1' + "0" * 400 + ', 0]]}', "reaches inf"),
    ('{"points": [[0, 0], [true, 0]]}', '"points" must be \\[x, y\\] pairs of numbers'),
    ('{"points": [[0, 0], [1, 0]], "times": [0, 1e9]}', '"times" reaches 1e\\+09; the limit is 3600 s'),
])
def test_path_file_magnitudes_and_types(tmp_path, doc, problem):
    path = tmp_path / "p.json"
    path.write_text(doc)
    with pytest.raises(Pgt2mError, match=problem):
        load_path(str(path))


@pytest.mark.parametrize("name, data, problem", [
    ("c.csv", "file,caption\nwalk.bvh,caf\xe9\n".encode("latin-1"), "not UTF-8 text"),
    ("c.json", '[{"file": "w.bvh", "caption": "caf\xe9"}]'.encode("latin-1"), "not UTF-8 text"),
    ("c.json", b"[" * 100_000 + b"]" * 100_000, "nested 100000 deep"),
    ("c.json", b'[{"file": "w.bvh", "sub_actions": [{"text": "walks", "start": 0, "end": 1e999}]}]', "0..3600"),
    ("c.csv", b"file,caption,start,end\nw.bvh,walks,0,inf\n", "line 2: start and end must both be seconds"),
])
def test_captions_files(tmp_path, name, data, problem):
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(Pgt2mError, match=problem):
        read_captions(path)


def test_captions_csv_with_bom_is_read(tmp_path):
    path = tmp_path / "c.csv"
    path.write_bytes(b"\xef\xbb\xbffile,caption\nw.bvh,a person walks\n")
    assert read_captions(path) == [{"file": "w.bvh", "captions": ["a person walks"], "sub_actions": []}]


# --- imports stand on the floor -------------------------------------------------------------------


def test_sparse_take_starting_above_its_floor_imports_standing(tmp_path):
    """A capture without toes or neck whose first frame is 9.8 cm above the floor the rest of the
    take stands on: the import starts on the floor."""
    text = (RIGS / "sparse_no_neck.bvh").read_text()
    head, _, motion = text.partition("MOTION")
    rows = [r.split() for r in motion.strip().split("\n")[2:]]
    take = [list(rows[0]) for _ in range(40)]
    take[0][1] = f"{float(take[0][1]) + 9.8:.4f}"  # the root's Y, in cm
    path = tmp_path / "sparse.bvh"
    path.write_text(head + f"MOTION\nFrames: 40\nFrame Time: 0.0333333\n" + "\n".join(" ".join(r) for r in take) + "\n")
    low = clearance(import_motion(path).retarget.clip.positions())
    assert abs(low[0]) < 0.011 and abs(np.percentile(low, 50)) < 0.002


def test_a_map_that_does_not_fit_names_the_map_file(tmp_path):
    doc = json.loads((RIGS / "mixamo.map.json").read_text())
    doc["joints"]["left_knee"] = doc["joints"]["right_knee"]
    path = tmp_path / "m_same_twice.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(Pgt2mError, match=rf"^{path}: map 'mixamo' puts both left_knee and right_knee"):
        import_motion(RIGS / "mixamo.bvh", path)
