"""Property-based fuzzing (Hypothesis) of every reader of user input: the reader gate (any bytes,
any kind of file), random and mutated BVH files, joint maps, clip files, keys files, HumanML3D
``.npy`` files, timelines, paths, captions files, prompts and prompts files are either accepted as
a valid result or rejected with the project's error (Pgt2mError), never anything else, and each
within a time bound.

The examples per test come from the Hypothesis profile: "ci" (default: 150 a reader, 300 for the
prompt readers) or "long" (``HYPOTHESIS_PROFILE=long``: 100,000 a reader, or
``PGT2M_FUZZ_EXAMPLES``, 300 for the prompt readers; scripts/fuzz.sh).
"""

from __future__ import annotations

import io
import json
import re
import os
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from bvh_fixtures import write_chain_bvh  # noqa: E402
from pgt2m_engine import limits  # noqa: E402
from pgt2m_engine.rig.bvh.reader import read_bvh  # noqa: E402
from pgt2m_engine.motion.clip import MotionClip, load_clip, save_clip  # noqa: E402
from pgt2m_engine.control.constraints import load_path  # noqa: E402
from pgt2m_engine.corpus.library import read_captions  # noqa: E402
from pgt2m_engine.errors import Pgt2mError  # noqa: E402
from pgt2m_engine.rig.humanml3d import load_new_joints  # noqa: E402
from pgt2m_engine.rig.joint_map import load_map  # noqa: E402
from pgt2m_engine.control.keys import KEY_ARRAYS, load_keys  # noqa: E402
from pgt2m_engine.limits import MAX_EXTENT_M, MAX_FRAMES  # noqa: E402
from pgt2m_engine.control.timeline import load_timeline  # noqa: E402
from pgt2m_engine.motion.rotations import qidentity  # noqa: E402
from pgt2m_engine.motion.skeleton import JOINT_NAMES, REST_OFFSETS  # noqa: E402

COMMON = dict(deadline=2000, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile("ci", max_examples=150, **COMMON)
settings.register_profile("long", max_examples=int(os.environ.get("PGT2M_FUZZ_EXAMPLES", 100_000)), **COMMON)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

OUTCOMES: Counter = Counter()  # (reader, "accepted"|"rejected") -> count, printed by scripts/fuzz.sh
TMP = Path(tempfile.mkdtemp(prefix="pgt2m-fuzz-"))


def _outcome(reader: str, fn):
    """Run ``fn``: a project error counts as rejected, a result as accepted; anything else fails."""
    try:
        result = fn()
    except Pgt2mError:
        OUTCOMES[reader, "rejected"] += 1
        return None
    OUTCOMES[reader, "accepted"] += 1
    return result


def _damaged(draw, data: bytes) -> bytes:
    """``data`` with up to two bytes changed, maybe cut short."""
    raw = bytearray(data)
    for _ in range(draw(st.integers(0, 2))):
        raw[draw(st.integers(0, len(raw) - 1))] = draw(st.integers(0, 255))
    if draw(st.booleans()):
        raw = raw[: draw(st.integers(0, len(raw)))]
    return bytes(raw)


def _npz_bytes(data: dict, draw) -> bytes:
    """``data`` saved as an .npz, its bytes maybe damaged (:func:`_damaged`)."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **data)
    return _damaged(draw, buf.getvalue())


def _mutated_npz(draw, data: dict, names: list[str], values) -> bytes:
    """``data`` with 0..4 of ``names`` dropped or set to ``values``, as damaged .npz bytes."""
    for _ in range(draw(st.integers(0, 4))):
        key = draw(st.sampled_from(names))
        if draw(st.booleans()) and key in data:
            del data[key]
        else:
            data[key] = draw(values)
    return _npz_bytes(data, draw)


def _read(name: str, data: bytes, reader: str, read):
    """``data`` written to a file ``name`` and given to ``read`` (:func:`_outcome`)."""
    path = TMP / name
    path.write_bytes(data)
    return _outcome(reader, lambda: read(path))


def _seed_bvh() -> bytes:
    path = write_chain_bvh(TMP / "seed.bvh", frames=np.random.default_rng(0).normal(size=(5, 12)) * 10)
    return path.read_bytes()


SEED_BVH = _seed_bvh()
TOKENS = ["HIERARCHY", "ROOT", "JOINT", "End", "Site", "{", "}", "OFFSET", "CHANNELS", "MOTION", "Frames:",
          "Frame", "Time:", "nan", "inf", "-inf", "1e400", "0", "-1", "3", "6", "10000000", "Xrotation",
          "Yposition", "0.0333", "1e-9", "1e6", "\t", "\n", "\x00", "é"]


@st.composite
def mutated_bvh(draw) -> bytes:
    """The seed file with (none or some) tokens replaced, inserted or deleted, and bytes flipped."""
    words = SEED_BVH.decode().split(" ")
    for _ in range(draw(st.integers(0, 4))):
        k = draw(st.integers(0, len(words) - 1))
        op = draw(st.sampled_from(["replace", "insert", "delete"]))
        if op == "delete" and len(words) > 1:
            del words[k]
        else:
            tok = draw(st.sampled_from(TOKENS) | st.text(max_size=8))
            words[k:k + (op == "replace")] = [tok]
    data = bytearray(" ".join(words).encode("utf-8", "replace"))
    for _ in range(draw(st.integers(0, 3))):
        if data:
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    return bytes(data)


def _check_bvh(motion) -> None:
    assert 1 <= motion.num_frames <= MAX_FRAMES
    assert np.all(np.isfinite(motion.rotations)) and np.all(np.isfinite(motion.translations))
    assert np.all(np.isfinite(motion.offsets)) and motion.frame_time > 0


@given(mutated_bvh() | st.binary(max_size=400))
def test_bvh_reader(data):
    motion = _read("x.bvh", data, "bvh", read_bvh)
    if motion is not None:
        _check_bvh(motion)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=12), inner, max_size=4),
    max_leaves=30,
)


@st.composite
def joint_maps(draw) -> bytes:
    """Maps close to valid (every joint named, entries of every kind, some wrong) and raw JSON."""
    kinds = st.one_of(
        st.text(max_size=10), json_values,
        st.fixed_dictionaries({"joint": st.text(max_size=8) | json_values}),
        st.fixed_dictionaries({"between": st.lists(st.text(max_size=6) | json_values, max_size=3), "t": json_values}),
        st.fixed_dictionaries({"end_site": st.text(max_size=8) | json_values}),
    )
    joints = {name: draw(kinds | st.lists(kinds, max_size=3)) for name in JOINT_NAMES}
    doc = {"name": draw(st.text(max_size=8) | json_values), "up_axis": draw(st.sampled_from(["Y", "Z", "x", 3])), "joints": joints}
    raw = draw(st.sampled_from(["map", "json", "deep", "latin1"]))
    if raw == "json":
        return json.dumps(draw(json_values)).encode()
    if raw == "deep":
        n = draw(st.integers(10, 100_000))
        return ("[" * n + "]" * n).encode()
    text = json.dumps(doc)
    return text.encode("latin-1", "replace") + (b"\xe9" if raw == "latin1" else b"")


@given(joint_maps())
def test_joint_map_loader(data):
    _read("map.json", data, "joint map", load_map)


def _valid_clip_arrays() -> dict:
    clip = MotionClip(qidentity((4, 22)), np.tile(REST_OFFSETS[0], (4, 1)), 20.0, text="x")
    save_clip(clip, TMP / "seed.npz")
    with np.load(TMP / "seed.npz") as z:
        return {k: z[k] for k in z.files}


SEED_CLIP = _valid_clip_arrays()
arrays = st.one_of(
    st.just(np.array(np.nan)), st.just(np.array(1e9)), st.just(np.array("text")), st.just(np.zeros((0,))),
    st.just(np.zeros((4, 22, 4), np.complex64)), st.just(np.full((4, 22, 4), np.nan)), st.just(np.zeros((4, 22, 4))),
    st.just(np.zeros((3, 3))), st.just(np.array([1, 2, 3], np.int8)), st.just(np.array(-1)),
    st.builds(lambda v: np.array(v), st.floats(allow_nan=True, allow_infinity=True)),
)


@st.composite
def mutated_clips(draw) -> bytes:
    """A valid clip with keys dropped or replaced by odd arrays, or its bytes damaged."""
    return _mutated_npz(draw, dict(SEED_CLIP), sorted(SEED_CLIP) + ["extra", "fps.npy"], arrays)


@given(mutated_clips())
def test_clip_loader(data):
    clip = _read("c.npz", data, "clip", load_clip)
    if clip is not None:
        assert clip.num_frames >= 1 and np.all(np.isfinite(clip.positions())) and 1 <= clip.fps <= 1000


@settings(max_examples=min(settings().max_examples, 300))
@given(st.text(max_size=120))
def test_prompt_splitter(text):
    from pgt2m_engine.text.split import split_prompt

    subs = _outcome("prompt", lambda: split_prompt(text, backend="rules"))
    if subs is not None:
        assert subs and all(s.text and 0 <= s.span[0] < s.span[1] <= len(text) for s in subs)


@settings(max_examples=min(settings().max_examples, 300))
@given(st.lists(st.text(max_size=40), max_size=6), st.sampled_from(["\n", "\r\n", "\u2028", "\x0c"]))
def test_prompts_file_reader(lines, sep):
    from pgt2m_engine.cli.split_commands import read_prompt_file

    path = TMP / "prompts.txt"
    path.write_text(sep.join(lines), encoding="utf-8")
    prompts = _outcome("prompts file", lambda: read_prompt_file(str(path)))
    if prompts is not None:
        # text mode reads \r\n and a lone \r as line ends too; nothing else splits a prompt
        assert len(prompts) <= len(re.split(r"\r\n|\r|\n", sep.join(lines))) and all(p.strip() for p in prompts)


@st.composite
def file_kinds(draw) -> Path:
    """Any bytes (maybe with a UTF-8 byte-order mark) in a regular file, or a FIFO, a folder, a
    symlink to a device, a missing name: what the reader gate is handed."""
    kind = draw(st.sampled_from(["bytes", "bytes", "bytes", "fifo", "folder", "device", "missing"]))
    path = TMP / f"gate-{kind}"
    for p in (path,):
        if p.is_symlink() or p.is_file() or p.is_fifo():
            p.unlink()
        elif p.is_dir():
            p.rmdir()
    if kind == "bytes":
        data = draw(st.binary(max_size=300) | st.text(max_size=100).map(lambda t: t.encode("utf-8"))
                    | json_values.map(lambda v: json.dumps(v).encode("utf-8")))
        path.write_bytes((b"\xef\xbb\xbf" if draw(st.booleans()) else b"") + data)
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "folder":
        path.mkdir()
    elif kind == "device":
        path.symlink_to("/dev/zero")
    return path


@given(file_kinds())
def test_reader_gate(path):
    text = _outcome("gate: text", lambda: limits.read_text(path, 1000))
    if text is not None:
        assert isinstance(text, str) and not text.startswith("\ufeff")
    _outcome("gate: json", lambda: limits.read_json(path, "file"))


key_arrays = arrays | st.just(np.array([0.0, 0.5])) | st.just(np.zeros((2, 22, 4)) + [1, 0, 0, 0]) | st.just(np.zeros((2, 3)))


@st.composite
def keys_files(draw) -> bytes:
    """Keys files near valid (two keys) with arrays replaced, dropped or added."""
    data = {"times": np.array([0.0, 0.5]), "rotations": np.tile([1.0, 0, 0, 0], (2, 22, 1)), "root_translation": np.zeros((2, 3))}
    return _mutated_npz(draw, data, list(KEY_ARRAYS), key_arrays)


@given(keys_files())
def test_keys_loader(data):
    keys = _read("k.npz", data, "keys", load_keys)
    for k in keys or []:
        assert k.frame >= -1 and (k.root is None or np.all(np.abs(k.root) <= MAX_EXTENT_M))
        assert k.rotations is None or np.allclose(np.linalg.norm(k.rotations, axis=-1), 1.0)


@st.composite
def new_joints_files(draw) -> bytes:
    """``.npy`` files: random shapes and dtypes, near-valid (T, 22, 3) arrays, damaged bytes."""
    shape = draw(st.sampled_from([(4, 22, 3), (1, 22, 3), (0, 22, 3), (4, 21, 3), (4, 22), (2, 2, 22, 3)]))
    dtype = draw(st.sampled_from(["<f4", "<f8", "<i2", "<U1", "<c8", "|b1", ">f8"]))
    arr = np.zeros(shape, dtype=dtype)
    if arr.dtype.kind == "f" and arr.size and draw(st.booleans()):
        arr.flat[draw(st.integers(0, arr.size - 1))] = draw(st.sampled_from([np.nan, np.inf, 1e30]))
    buf = io.BytesIO()
    np.save(buf, arr)
    return _damaged(draw, buf.getvalue())


@given(new_joints_files())
def test_humanml3d_reader(data):
    pos = _read("j.npy", data, "humanml3d", load_new_joints)
    if pos is not None:
        assert pos.ndim == 3 and pos.shape[1:] == (22, 3) and 1 <= len(pos) <= MAX_FRAMES and np.all(np.isfinite(pos))


seconds_values = st.integers(-5, 200) | st.floats(allow_nan=True, allow_infinity=True) | json_values


def _mutated(draw, doc: dict, fields: dict) -> dict:
    """``doc`` with 0..3 of ``fields`` (dotted paths into it -> strategies) set to drawn values."""
    for _ in range(draw(st.integers(0, 3))):
        where = draw(st.sampled_from(sorted(fields)))
        *parents, leaf = where.split(".")
        node = doc
        try:  # an earlier replacement may have taken the field's parent away
            for part in parents:
                node = node[int(part)] if isinstance(node, list) else node[part]
            node[int(leaf) if isinstance(node, list) else leaf] = draw(fields[where])
        except (KeyError, IndexError, TypeError, ValueError):
            continue
    return doc


@st.composite
def timelines(draw) -> bytes:
    """A valid two-part timeline with some fields set to other values or types, or any JSON."""
    doc = {"seconds": 4, "sub_actions": [{"text": "a person walks forward", "start": 0, "end": 2},
                                         {"text": "a person waves", "start": 2, "end": 4, "pose": 1, "simultaneous": False}]}
    fields = {f"sub_actions.{i}.{k}": seconds_values for i in (0, 1) for k in ("start", "end", "pose", "simultaneous")}
    fields.update({"seconds": seconds_values, "sub_actions.0.text": st.text(max_size=10) | json_values})
    return json.dumps(draw(st.just(_mutated(draw, doc, fields)) | json_values)).encode()


@given(timelines())
def test_timeline_loader(data):
    timeline = _read("t.json", data, "timeline", load_timeline)
    if timeline is not None:
        assert all(0 <= e.start < e.end <= timeline.seconds + 1e-6 and isinstance(e.simultaneous, bool)
                   for e in timeline.entries)


@st.composite
def paths(draw) -> bytes:
    """A valid three-point path with timed points, some values set to other numbers or types."""
    number = st.floats(-20, 20) | st.floats(allow_nan=True, allow_infinity=True) | st.integers() | json_values
    doc = {"points": [[0, 0], [1, 0], [2, 1]], "times": [0, 1, 2]}
    fields = {f"points.{i}.{k}": number for i in range(3) for k in range(2)}
    fields.update({f"times.{i}": number for i in range(3)}, points=json_values, times=json_values)
    return json.dumps(_mutated(draw, doc, fields)).encode()


@given(paths())
def test_path_loader(data):
    ground = _read("p.json", data, "path", lambda p: load_path(str(p)))
    if ground is not None:
        assert np.all(np.abs(ground.points) <= MAX_EXTENT_M) and len(ground.points) >= 2


@st.composite
def captions_files(draw) -> tuple[str, bytes]:
    """CSV rows or JSON entries with captions and sub-action times of any type, in UTF-8 or not."""
    if draw(st.booleans()):
        cell = st.sampled_from(["w.bvh", "a person walks", "0", "1.5", "inf", "nan", "-1", "1e999", ""]) | st.text(max_size=6)
        rows = [",".join(draw(st.lists(cell, min_size=1, max_size=4))) for _ in range(draw(st.integers(0, 4)))]
        header = draw(st.sampled_from(["file,caption", "file,caption,start,end", "name,text"]))
        text, name = "\n".join([header] + rows), "c.csv"
    else:
        entry = st.fixed_dictionaries({"file": st.just("w.bvh") | json_values},
                                      optional={"caption": json_values, "captions": json_values,
                                                "sub_actions": st.lists(st.fixed_dictionaries(
                                                    {"text": st.just("walks") | json_values, "start": seconds_values,
                                                     "end": seconds_values}), max_size=3) | json_values})
        text, name = json.dumps(draw(st.lists(entry, max_size=3) | json_values)), "c.json"
    encoding = draw(st.sampled_from(["utf-8", "utf-8-sig", "latin-1"]))
    return name, text.encode(encoding, "replace")


@given(captions_files())
def test_captions_reader(case):
    entries = _read(*case, "captions", read_captions)
    for e in entries or []:
        assert isinstance(e["file"], str) and all(isinstance(c, str) for c in e["captions"])


def test_known_hostile_inputs_are_one_line_errors(tmp_path):
    """The cases the hardening issue found, each rejected with the project's error."""
    cases = {
        "channels-nan.bvh": SEED_BVH.replace(b"CHANNELS 3", b"CHANNELS nan", 1),
        "channels-huge.bvh": SEED_BVH.replace(b"CHANNELS 3", b"CHANNELS 1e400", 1),
        "frame-time-inf.bvh": SEED_BVH.replace(b"Frame Time: 0.0333", b"Frame Time: inf"),
        "frame-time-1e6.bvh": SEED_BVH.replace(b"Frame Time: 0.0333", b"Frame Time: 1e6"),
        "frames-1e7.bvh": SEED_BVH.split(b"MOTION")[0].replace(b"CHANNELS 3 ", b"CHANNELS 0 ").replace(
            b"CHANNELS 6 Xposition Yposition Zposition", b"CHANNELS 3") + b"MOTION\nFrames: 10000000\nFrame Time: 0.0333\n",
    }
    for name, data in cases.items():
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(Pgt2mError):
            read_bvh(path)
    # a clip whose header declares a 37 GiB array, in a small file
    big = tmp_path / "big.npz"
    buf = io.BytesIO()
    np.lib.format.write_array_header_2_0(buf, {"descr": "<f4", "fortran_order": False, "shape": (10**9, 10)})
    import zipfile

    with zipfile.ZipFile(big, "w", zipfile.ZIP_DEFLATED) as zf:
        for k, v in SEED_CLIP.items():
            if k != "rotations":
                with zf.open(f"{k}.npy", "w") as fh:
                    np.lib.format.write_array(fh, v)
        zf.writestr("rotations.npy", b"\x93NUMPY" + buf.getvalue()[6:] + b"\x00" * 100)
    with pytest.raises(Pgt2mError, match="declares shape"):
        load_clip(big)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(Pgt2mError, match="nested"):
        load_map(deep)


def teardown_module(module) -> None:
    if OUTCOMES and os.environ.get("PGT2M_FUZZ_REPORT"):
        Path(os.environ["PGT2M_FUZZ_REPORT"]).write_text(json.dumps({f"{r}/{o}": n for (r, o), n in sorted(OUTCOMES.items())}))
