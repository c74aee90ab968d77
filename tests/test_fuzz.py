"""Property-based fuzzing (Hypothesis) of every reader of user input: random and mutated BVH
files, joint maps, clip files, prompts and prompts files are either accepted as a valid result or
rejected with the project's error (Pgt2mError), never anything else, and each within a time bound.

The examples per test come from the Hypothesis profile: "ci" (default, a few hundred) or "long"
(``HYPOTHESIS_PROFILE=long``: 100,000 for the BVH reader and the clip loader; scripts/fuzz.sh).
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
from pgt2m_engine.bvh.reader import read_bvh  # noqa: E402
from pgt2m_engine.clip import MotionClip, load_clip, save_clip  # noqa: E402
from pgt2m_engine.errors import Pgt2mError  # noqa: E402
from pgt2m_engine.joint_map import load_map  # noqa: E402
from pgt2m_engine.limits import MAX_FRAMES  # noqa: E402
from pgt2m_engine.rotations import qidentity  # noqa: E402
from pgt2m_engine.skeleton import JOINT_NAMES, REST_OFFSETS  # noqa: E402

COMMON = dict(deadline=2000, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile("ci", max_examples=150, **COMMON)
settings.register_profile("long", max_examples=100_000, **COMMON)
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


def _seed_bvh() -> bytes:
    path = write_chain_bvh(TMP / "seed.bvh", frames=np.random.default_rng(0).normal(size=(5, 9)) * 10)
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
    path = TMP / "x.bvh"
    path.write_bytes(data)
    motion = _outcome("bvh", lambda: read_bvh(path))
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
    path = TMP / "map.json"
    path.write_bytes(data)
    _outcome("joint map", lambda: load_map(path))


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
    data = dict(SEED_CLIP)
    for _ in range(draw(st.integers(0, 4))):
        key = draw(st.sampled_from(sorted(data) + ["extra", "fps.npy"]))
        if draw(st.booleans()) and key in data:
            del data[key]
        else:
            data[key] = draw(arrays)
    buf = io.BytesIO()
    np.savez_compressed(buf, **data)
    raw = bytearray(buf.getvalue())
    for _ in range(draw(st.integers(0, 2))):
        raw[draw(st.integers(0, len(raw) - 1))] = draw(st.integers(0, 255))
    if draw(st.booleans()):
        raw = raw[: draw(st.integers(0, len(raw)))]
    return bytes(raw)


@given(mutated_clips())
def test_clip_loader(data):
    path = TMP / "c.npz"
    path.write_bytes(data)
    clip = _outcome("clip", lambda: load_clip(path))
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
