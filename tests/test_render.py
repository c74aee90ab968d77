"""The numpy rasteriser, PNG/GIF writers and ``pgt2m preview`` (files read back with Pillow)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pgt2m_engine import cli
from pgt2m_engine.motion.clip import MotionClip, save_clip
from pgt2m_engine.motion.kinematics import rest_positions
from pgt2m_engine.render.png import encode_gif, encode_png, gif_delays, write_png
from pgt2m_engine.render.preview import BAND, GAP, frame_indices, make_animation, make_contact_sheet
from pgt2m_engine.render.raster import BACKGROUND, VIEWS, make_camera, pose_bounds, render_pose
from pgt2m_engine.motion.rotations import qidentity
from pgt2m_engine.motion.skeleton import JOINT_INDEX, PARENTS, REST_OFFSETS


def rest_pose() -> np.ndarray:
    return rest_positions(REST_OFFSETS, PARENTS)


def walking_clip(frames: int = 12) -> MotionClip:
    trans = np.zeros((frames, 3))
    trans[:, 2] = REST_OFFSETS[0, 2]
    trans[:, 1] = -np.linspace(0.0, 1.5, frames)  # walks forward (-Y)
    return MotionClip(rotations=qidentity((frames, 22)), root_translation=trans, fps=20.0)


def blue(img: np.ndarray) -> np.ndarray:
    rgb = img[..., :3].astype(int)
    return (rgb[..., 2] > rgb[..., 0] + 60) & (img[..., 3] > 0)


def orange(img: np.ndarray) -> np.ndarray:
    rgb = img[..., :3].astype(int)
    return (rgb[..., 0] > rgb[..., 2] + 60) & (img[..., 3] > 0)


# --- files read back with Pillow -----------------------------------------------------------------

def read_png(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)))


def read_gif(data: bytes) -> dict:
    """Size, loop count, per-frame durations (ms) and RGBA frames of an animated GIF."""
    im = Image.open(io.BytesIO(data))
    frames, durations = [], []
    for k in range(im.n_frames):
        im.seek(k)
        durations.append(im.info["duration"])
        frames.append(np.asarray(im.convert("RGBA")))
    return {"size": (im.height, im.width), "loop": im.info.get("loop"), "durations": durations, "frames": frames}


# --- raster -------------------------------------------------------------------------------------

def test_front_view_draws_left_side_on_image_right():
    img = render_pose(rest_pose(), size=(128, 128), view="front")
    assert img.shape == (128, 128, 4) and img.dtype == np.uint8
    half = 64
    left_colour, right_colour = blue(img), orange(img)
    assert left_colour[:, half:].sum() > 50 and left_colour[:, :half].sum() == 0
    assert right_colour[:, :half].sum() > 50 and right_colour[:, half:].sum() == 0


def test_figure_is_upright_with_ground_below():
    pos = rest_pose()
    cam = make_camera(pose_bounds(pos), (128, 128), "front")
    img = render_pose(pos, camera=cam)
    col_head, row_head, _ = cam.project(pos[JOINT_INDEX["head"]])
    _, row_ankle, _ = cam.project(pos[JOINT_INDEX["left_ankle"]])
    assert row_head < 40 < 90 < row_ankle  # head near the top, feet near the bottom
    ground_row = int(cam.project(np.zeros(3))[1])
    line = img[ground_row - 1 : ground_row + 2, 2:20, :3].astype(int)
    assert (line.min(axis=0).sum(axis=-1) < sum(BACKGROUND[:3]) - 60).all()  # a visible ground line


@pytest.mark.parametrize("view", list(VIEWS))
def test_clip_bounds_keep_every_frame_in_view(view):
    pos = walking_clip().positions()
    cam = make_camera(pose_bounds(pos), (96, 128), view)
    p = cam.project(pos)
    assert (p[..., 0] > 0).all() and (p[..., 0] < 128).all() and (p[..., 1] > 0).all() and (p[..., 1] < 96).all()


def test_transparent_background():
    img = render_pose(rest_pose(), size=(64, 48), view="side", background=None, ground=False)
    assert img.shape == (64, 48, 4)
    assert img[0, 0, 3] == 0 and img[-1, -1, 3] == 0
    assert (img[..., 3] == 255).sum() > 50


def test_render_rejects_bad_shape():
    with pytest.raises(ValueError):
        render_pose(np.zeros((21, 3)))


# --- PNG ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("channels", [None, 3, 4])
def test_png_round_trip(channels):
    rng = np.random.default_rng(channels or 1)
    shape = (17, 23) if channels is None else (17, 23, channels)
    img = rng.integers(0, 256, shape, dtype=np.uint8)
    assert np.array_equal(read_png(encode_png(img)), img)


def test_write_png_is_atomic_and_reads_back(tmp_path):
    img = render_pose(rest_pose(), size=(40, 30))
    path = write_png(tmp_path / "a.png", img)
    assert np.array_equal(read_png(path.read_bytes()), img)
    assert [p.name for p in tmp_path.iterdir()] == ["a.png"]


def test_png_refuses_what_is_not_an_image():
    for bad in (np.zeros((4, 4), np.float32), np.zeros((4, 4, 2), np.uint8), np.zeros((0, 4, 3), np.uint8)):
        with pytest.raises(ValueError, match="image must be uint8"):
            encode_png(bad)


# --- GIF ----------------------------------------------------------------------------------------

def test_gif_delays_track_the_frame_rate_in_centiseconds():
    assert gif_delays(4, 30.0) == [30, 40, 30, 30]
    assert gif_delays(3, 20.0) == [50, 50, 50]


def test_gif_frames_pixels_timing_and_loop():
    rng = np.random.default_rng(3)
    colours = rng.integers(0, 256, (5, 3), dtype=np.uint8)
    frames = [colours[rng.integers(0, 5, (9, 11))] for _ in range(4)]
    gif = read_gif(encode_gif(frames, fps=30.0))
    assert gif["size"] == (9, 11) and gif["loop"] == 0  # 0: forever
    assert gif["durations"] == [30, 40, 30, 30]
    for f, got in zip(frames, gif["frames"]):
        assert np.array_equal(got[..., :3], f)  # few colours: exact
    frames[2] = frames[1].copy()  # a held frame is stored once, shown for both frames' time
    held = read_gif(encode_gif(frames, fps=30.0))
    assert held["durations"] == [30, 70, 30]


def test_gif_keeps_transparency():
    frames = make_animation(walking_clip(6), size=(48, 40), background=None)
    gif = read_gif(encode_gif(frames, fps=20.0))
    assert len(gif["frames"]) == 6 and gif["durations"] == [50] * 6
    for want, got in zip(frames, gif["frames"]):
        assert np.array_equal(got[..., 3] > 0, want[..., 3] >= 128)
        solid = want[..., 3] >= 128
        assert np.abs(got[..., :3][solid].astype(int) - want[..., :3][solid]).mean() < 4  # quantised to 255 colours


def test_gif_refuses_bad_rates():
    for fps in (0.0, 1000.0):
        with pytest.raises(ValueError, match="fps"):
            encode_gif([np.zeros((2, 2, 3), np.uint8)], fps)


# --- previews -----------------------------------------------------------------------------------

def test_frame_indices_are_distinct_and_span_the_clip():
    for n, k in [(60, 24), (24, 24), (5, 24), (100, 1), (31, 30)]:
        idx = frame_indices(n, k)
        assert len(idx) == min(n, k) and len(set(idx.tolist())) == len(idx)
        assert idx[0] == 0 and (k == 1 or idx[-1] == n - 1)


def test_contact_sheet_layout_and_first_frame_orientation():
    clip = walking_clip(30)
    sheet = make_contact_sheet(clip, frames=24, cell=(60, 50), view="front", labels=False)
    assert sheet.shape == (4 * 60 + 3 * GAP, 6 * 50 + 5 * GAP, 4)
    first = sheet[:60, :50]
    cols = np.arange(50)[None, :].repeat(60, axis=0)
    assert cols[blue(first)].mean() > cols[orange(first)].mean() + 5  # left side on the image right


def test_animation_frame_count():
    clip = walking_clip(12)
    assert len(make_animation(clip, size=(32, 32))) == 12
    assert len(make_animation(clip, size=(32, 32), frames=5)) == 5


# --- CLI ----------------------------------------------------------------------------------------

@pytest.fixture()
def clip_file(tmp_path: Path) -> Path:
    return save_clip(walking_clip(8), tmp_path / "walk.npz")


def test_cli_writes_png_contact_sheet(clip_file, tmp_path, capsys):
    out = tmp_path / "sheet.png"
    rc = cli.main(["preview", str(clip_file), "--out", str(out), "--size", "40x30", "--frames", "4", "--view", "side"])
    assert rc == 0
    img = read_png(out.read_bytes())
    title = img.shape[0] - (2 * (30 + BAND) + GAP)
    assert img.shape[1] == 2 * 40 + GAP and title > 0  # 4 frames -> 2 x 2 cells of 40 wide, 30 high, under a title


def test_cli_writes_gif(clip_file, tmp_path):
    out = tmp_path / "anim.gif"
    assert cli.main(["preview", str(clip_file), "--out", str(out), "--size", "32x24", "--transparent"]) == 0
    gif = read_gif(out.read_bytes())
    assert gif["size"] == (24, 32) and len(gif["frames"]) == 8 and gif["loop"] == 0


@pytest.mark.parametrize(
    "extra",
    [["--out", "x.jpg"], ["--out", "x.png", "--size", "big"], ["--out", "x.png", "--view", "top"],
     ["--out", "x.gif", "--frames", "0"]],
)
def test_cli_bad_options_exit_2_with_one_line(clip_file, tmp_path, capsys, extra):
    extra = [str(tmp_path / a) if a.startswith("x.") else a for a in extra]
    assert cli.main(["preview", str(clip_file), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pgt2m: error:") and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == [clip_file]


def test_cli_unreadable_clip_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert cli.main(["preview", str(bad), "--out", str(tmp_path / "p.png")]) == 2
    err = capsys.readouterr().err
    assert "bad.npz" in err and err.count("\n") == 1
    assert not (tmp_path / "p.png").exists()
