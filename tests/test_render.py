"""The numpy rasteriser, PNG/GIF writers and ``pgt2m preview`` (decoded here with zlib and a small GIF reader)."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from pgt2m_engine import cli
from pgt2m_engine.clip import MotionClip, save_clip
from pgt2m_engine.kinematics import rest_positions
from pgt2m_engine.render import encode_gif, encode_png, make_camera, pose_bounds, render_pose, write_png
from pgt2m_engine.render.gif import lzw_encode, quantize
from pgt2m_engine.render.preview import GAP, frame_indices, make_animation, make_contact_sheet
from pgt2m_engine.render.raster import BACKGROUND, VIEWS
from pgt2m_engine.rotations import qidentity
from pgt2m_engine.skeleton import JOINT_INDEX, PARENTS, REST_OFFSETS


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


# --- decoders written independently of the encoders ---------------------------------------------

def decode_png(data: bytes) -> np.ndarray:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, []
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])
        assert crc == zlib.crc32(kind + body), kind
        chunks.append((kind, body))
        pos += 12 + length
    assert chunks[0][0] == b"IHDR" and chunks[-1][0] == b"IEND"
    w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", chunks[0][1])
    assert depth == 8 and interlace == 0
    c = {0: 1, 2: 3, 6: 4}[ctype]
    raw = np.frombuffer(zlib.decompress(b"".join(b for k, b in chunks if k == b"IDAT")), dtype=np.uint8)
    raw = raw.reshape(h, w * c + 1)
    out = np.zeros((h, w * c), dtype=np.uint8)
    for r in range(h):
        ftype, line = raw[r, 0], raw[r, 1:]
        prev = out[r - 1] if r else np.zeros(w * c, dtype=np.uint8)
        if ftype == 0:
            out[r] = line
        elif ftype == 2:
            out[r] = line + prev
        elif ftype == 1:
            row = line.astype(np.int64)
            for i in range(c, w * c):
                row[i] = (row[i] + row[i - c]) % 256
            out[r] = row
        else:
            raise AssertionError(f"filter {ftype} not expected")
    return out.reshape(h, w, c).squeeze(-1) if c == 1 else out.reshape(h, w, c)


def lzw_decode(data: bytes, min_code: int) -> list[int]:
    bits = np.unpackbits(np.frombuffer(data, dtype=np.uint8), bitorder="little")
    clear, end = 1 << min_code, (1 << min_code) + 1
    pos, width, table, prev, out = 0, min_code + 1, None, None, []
    while True:
        code = int(bits[pos : pos + width] @ (1 << np.arange(width)))
        pos += width
        if code == clear:
            table = [[i] for i in range(clear)] + [[], []]
            width, prev = min_code + 1, None
            continue
        if code == end:
            return out
        if prev is None:
            entry = table[code]
        else:
            entry = table[code] if code < len(table) else prev + prev[:1]
            table.append(prev + entry[:1])
        out.extend(entry)
        prev = entry
        if len(table) == (1 << width) and width < 12:
            width += 1


def decode_gif(data: bytes) -> dict:
    """Blocks of a GIF: screen size, palette, loop flag, each frame's delay and composited indices (H, W)."""
    assert data[:6] == b"GIF89a"
    w, h, packed, _, _ = struct.unpack("<HHBBB", data[6:13])
    assert packed & 0x80, "global colour table expected"
    ncol = 2 ** ((packed & 7) + 1)
    palette = np.frombuffer(data[13 : 13 + 3 * ncol], dtype=np.uint8).reshape(ncol, 3)
    # -1 marks a transparent screen pixel.
    pos, screen, frames, delays, loops, gce = 13 + 3 * ncol, np.full((h, w), -1), [], [], False, None

    def blocks(pos: int) -> tuple[bytes, int]:
        out = b""
        while data[pos]:
            out += data[pos + 1 : pos + 1 + data[pos]]
            pos += 1 + data[pos]
        return out, pos + 1

    while data[pos] != 0x3B:
        if data[pos] == 0x21:
            label = data[pos + 1]
            body, pos = blocks(pos + 2)
            if label == 0xFF and body.startswith(b"NETSCAPE2.0"):
                loops = body[11:14] == b"\x01\x00\x00"
            elif label == 0xF9:
                gce = struct.unpack("<BHB", body)
        elif data[pos] == 0x2C:
            x, y, fw, fh, fpacked = struct.unpack("<HHHHB", data[pos + 1 : pos + 10])
            assert fpacked == 0, "no local palette, no interlace"
            min_code = data[pos + 10]
            body, pos = blocks(pos + 11)
            idx = np.array(lzw_decode(body, min_code)).reshape(fh, fw)
            flags, delay, tr = gce
            region = screen[y : y + fh, x : x + fw]
            region[:] = np.where(idx == tr, region, idx) if flags & 1 else idx
            frames.append(screen.copy())
            delays.append(delay)
            if (flags >> 2) & 7 == 2:
                region[:] = -1
        else:
            raise AssertionError(f"unexpected block 0x{data[pos]:02x}")
    return {"size": (h, w), "palette": palette, "frames": frames, "delays": delays, "loops": loops}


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
    assert np.array_equal(decode_png(encode_png(img)), img)


def test_write_png_is_atomic_and_decodes(tmp_path):
    img = render_pose(rest_pose(), size=(40, 30))
    path = write_png(tmp_path / "a.png", img)
    assert np.array_equal(decode_png(path.read_bytes()), img)
    assert [p.name for p in tmp_path.iterdir()] == ["a.png"]


# --- GIF ----------------------------------------------------------------------------------------

def test_lzw_round_trip_with_table_resets():
    data = np.random.default_rng(0).integers(0, 256, 20000, dtype=np.uint8).tobytes()  # fills the table
    assert lzw_decode(lzw_encode(data, 8), 8) == list(data)
    small = bytes([0, 1, 1, 2, 3, 3, 3, 3, 0] * 50)
    assert lzw_decode(lzw_encode(small, 2), 2) == list(small)


def test_gif_blocks_frames_and_pixels():
    rng = np.random.default_rng(3)
    colours = rng.integers(0, 256, (5, 3), dtype=np.uint8)
    frames = [colours[rng.integers(0, 5, (9, 11))] for _ in range(4)]
    frames[2] = frames[1].copy()  # an unchanged frame still counts
    gif = decode_gif(encode_gif(frames, fps=30.0))
    assert gif["size"] == (9, 11) and gif["loops"]
    assert len(gif["frames"]) == 4
    assert gif["delays"] == [3, 4, 3, 3]  # whole centiseconds tracking 1/30 s
    for f, idx in zip(frames, gif["frames"]):
        assert np.array_equal(gif["palette"][idx], f)  # few colours: exact


def test_gif_of_animation_matches_quantised_frames():
    frames = make_animation(walking_clip(6), size=(48, 40), background=None)
    palette, indices, transparent = quantize(frames)
    assert transparent is not None and len(palette) <= 256
    gif = decode_gif(encode_gif(frames, fps=20.0))
    assert len(gif["frames"]) == 6 and gif["delays"] == [5] * 6
    for got, want in zip(gif["frames"], indices):
        assert np.array_equal(got, np.where(want == transparent, -1, want.astype(int)))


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
    img = decode_png(out.read_bytes())
    assert img.shape == (2 * 30 + GAP, 2 * 40 + GAP, 4)  # 4 frames -> 2 x 2 cells of 40 wide, 30 high


def test_cli_writes_gif(clip_file, tmp_path):
    out = tmp_path / "anim.gif"
    assert cli.main(["preview", str(clip_file), "--out", str(out), "--size", "32x24", "--transparent"]) == 0
    gif = decode_gif(out.read_bytes())
    assert gif["size"] == (24, 32) and len(gif["frames"]) == 8 and gif["loops"]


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
