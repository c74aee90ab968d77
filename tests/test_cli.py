"""The pgt2m command line: exit codes, one-line errors, nothing half-written."""

import numpy as np
import pytest

from bvh_fixtures import write_chain_bvh
from pgt2m_engine.cli import main
from pgt2m_engine.motion.clip import load_clip

from test_clip import make_clip


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_every_command_has_help(capsys):
    for argv in (["--help"], ["import", "--help"], ["export", "--help"], ["data", "build", "--help"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 0
    assert "usage" in capsys.readouterr().out


def test_unknown_skeleton_without_map(tmp_path, capsys):
    bvh = write_chain_bvh(tmp_path / "odd.bvh")
    out = tmp_path / "o.npz"
    code, _, err = run(["import", str(bvh), "--out", str(out)], capsys)
    assert code == 2 and "cannot map this skeleton automatically" in err and "--map" in err and err.count("\n") == 1
    assert not out.exists() and not list(tmp_path.glob(".o.npz*"))


def test_export_then_import_round_trip(tmp_path, capsys):
    from pgt2m_engine.motion.clip import save_clip

    clip = make_clip(frames=12)
    save_clip(clip, tmp_path / "c.npz")
    code, out, _ = run(["export", str(tmp_path / "c.npz"), "--bvh", str(tmp_path / "c.bvh")], capsys)
    assert code == 0 and "12 frames" in out
    code, out, _ = run(["import", str(tmp_path / "c.bvh"), "--out", str(tmp_path / "back.npz")], capsys)
    assert code == 0 and "map smpl22" in out
    back = load_clip(tmp_path / "back.npz")
    # the imported clip is re-grounded and re-faced; joint layout relative to the pelvis is kept
    a = clip.positions() - clip.positions()[:, :1]
    b = back.positions() - back.positions()[:, :1]
    from pgt2m_engine.motion.clip_ops import facing_angle
    from pgt2m_engine.motion.rotations import qrot, yaw_quat
    turn = yaw_quat(facing_angle(back.positions()[:1])[0] - facing_angle(clip.positions()[:1])[0])
    np.testing.assert_allclose(qrot(turn, a), b, atol=2e-3)


def test_bad_clip_and_bad_output_names(tmp_path, capsys):
    (tmp_path / "bad.npz").write_text("nope")
    code, _, err = run(["export", str(tmp_path / "bad.npz"), "--bvh", str(tmp_path / "x.bvh")], capsys)
    assert code == 2 and "bad.npz" in err and not (tmp_path / "x.bvh").exists()
    code, _, err = run(["import", str(tmp_path / "a.bvh"), "--out", str(tmp_path / "x.txt")], capsys)
    assert code == 2 and ".npz" in err


def test_missing_shared_data_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PGT2M_CACHE", str(tmp_path / "cache"))
    code, _, err = run(["data", "build", "--data", str(tmp_path / "nowhere")], capsys)
    assert code == 2 and "shared data not found" in err and err.count("\n") == 1
