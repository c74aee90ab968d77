import json

import numpy as np
import pytest

from pgt2m_engine.motion.clip import FORMAT_ID, ClipError, MotionClip, load_clip, save_clip
from pgt2m_engine.motion.rotations import quat_from_axis_angle


def make_clip(frames=5):
    rng = np.random.default_rng(0)
    rot = quat_from_axis_angle(rng.normal(size=(frames, 22, 3)) * 0.3)
    root = np.cumsum(rng.normal(size=(frames, 3)) * 0.01, axis=0) + [0, 0, 1.0]
    return MotionClip(rot, root, 20.0, text="a person waves", sub_actions=["a person waves"],
                      guides=[{"cluster": 3, "pose": 7, "source": "memory"}], seed=11, model="test@1")


def test_round_trip_keeps_everything(tmp_path):
    clip = make_clip()
    path = save_clip(clip, tmp_path / "c.npz")
    back = load_clip(path)
    np.testing.assert_allclose(back.rotations, clip.rotations, atol=1e-6)
    np.testing.assert_allclose(back.positions(), clip.positions(), atol=1e-5)
    assert (back.text, back.sub_actions, back.guides, back.seed, back.model) == (
        clip.text, clip.sub_actions, clip.guides, clip.seed, clip.model)
    with np.load(path, allow_pickle=False) as npz:  # the file itself follows docs/clip-format.md
        assert str(npz["format"]) == FORMAT_ID
        assert npz["rotations"].dtype == np.float32 and npz["parents"].dtype == np.int32
        assert json.loads(str(npz["guides"]))[0]["source"] == "memory"
    assert not list(tmp_path.glob(".*"))  # no temporary left behind


def _rewrite(path, **changes):
    with np.load(path, allow_pickle=False) as npz:
        data = {k: npz[k] for k in npz.files}
    for k, v in changes.items():
        if v is None:
            del data[k]
        else:
            data[k] = v
    np.savez(path, **data)


@pytest.mark.parametrize("change, problem", [
    ({"rotations": None}, "missing keys"),
    ({"format": np.array("other/1")}, "format"),
    ({"rotations": np.zeros((5, 21, 4), np.float32)}, "shape"),
    ({"root_translation": np.zeros((4, 3), np.float32)}, "root_translation"),
    ({"positions": np.zeros((5, 22, 3), np.float32)}, "forward kinematics"),
    ({"fps": np.array(-1.0)}, "fps"),
    ({"rotations": np.full((5, 22, 4), 2.0, np.float32)}, "unit quaternions"),
])
def test_bad_files_name_the_problem(tmp_path, change, problem):
    path = save_clip(make_clip(), tmp_path / "c.npz")
    _rewrite(path, **change)
    with pytest.raises(ClipError, match=problem) as exc:
        load_clip(path)
    assert str(path) in str(exc.value) and "\n" not in str(exc.value)


def test_pickled_object_arrays_are_refused(tmp_path):
    path = save_clip(make_clip(), tmp_path / "c.npz")
    _rewrite(path, text=np.array([{"evil": 1}], dtype=object))
    with pytest.raises(ClipError, match="not a readable"):
        load_clip(path)


def test_not_a_zip(tmp_path):
    path = tmp_path / "x.npz"
    path.write_text("hello")
    with pytest.raises(ClipError, match="not a readable"):
        load_clip(path)


def test_failed_save_keeps_the_old_file(tmp_path):
    path = save_clip(make_clip(), tmp_path / "c.npz")
    before = path.read_bytes()
    bad = make_clip()
    bad.extra = {"text": np.array("clash")}
    with pytest.raises(ClipError):
        save_clip(bad, path)
    assert path.read_bytes() == before and not list(tmp_path.glob(".*"))
