import numpy as np
import pytest

from bvh_fixtures import write_chain_bvh
from pgt2m_engine.rig.bvh import BvhError, read_bvh
from pgt2m_engine.motion.rotations import qrot, quat_from_euler


@pytest.mark.parametrize("order", ["ZXY", "XYZ", "YZX", "ZYX"])
def test_any_rotation_order(tmp_path, order):
    frames = np.zeros((2, 12))
    frames[:, 1] = 90
    frames[1, 3:6] = [10, 20, 30]
    m = read_bvh(write_chain_bvh(tmp_path / "a.bvh", order=order, frames=frames))
    expected = quat_from_euler(np.array([10.0, 20.0, 30.0]), order)
    np.testing.assert_allclose(m.rotations[1, 0], expected, atol=1e-9)
    # the spine sits at the root's position plus the rotated offset
    pos = m.world_positions()
    np.testing.assert_allclose(pos[1, 1], [0, 90, 0] + qrot(expected, np.array([0, 30.0, 0])), atol=1e-9)


def test_root_without_position_tabs_and_frame_rate(tmp_path):
    m = read_bvh(write_chain_bvh(tmp_path / "b.bvh", root_pos=False, sep="\t", frame_time=1 / 120))
    assert m.num_frames == 4 and abs(m.fps - 120) < 1e-3
    assert m.channels[0] == ["Zrotation", "Xrotation", "Yrotation"]
    np.testing.assert_allclose(m.world_positions()[0, 2], [0, 50, 0])
    assert 2 in m.end_sites


def test_truncated_file_is_a_one_line_error(tmp_path):
    path = write_chain_bvh(tmp_path / "t.bvh", truncate=40)
    with pytest.raises(BvhError) as exc:
        read_bvh(path)
    msg = str(exc.value)
    assert "t.bvh" in msg and "truncated" in msg and "\n" not in msg


@pytest.mark.parametrize("text, problem", [
    ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0\n", "MOTION"),
    ("not a bvh", "MOTION"),
    ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Wrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n", "CHANNELS"),
    ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 x 0\n", "not a number"),
    ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n", "braces"),
])
def test_malformed_files(tmp_path, text, problem):
    path = tmp_path / "bad.bvh"
    path.write_text(text)
    with pytest.raises(BvhError, match=problem):
        read_bvh(path)


def test_missing_file(tmp_path):
    with pytest.raises(BvhError, match="cannot read"):
        read_bvh(tmp_path / "nope.bvh")
