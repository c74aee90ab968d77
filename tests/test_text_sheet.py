"""Text on pictures (render/text.py, Pillow) and the captioned pose sheet (render/sheet.py)."""

from __future__ import annotations

import numpy as np
import pytest
from test_render import blue, orange

from pgt2m_engine.memory.pose import pose_positions
from pgt2m_engine.render import preview
from pgt2m_engine.render.text import ELLIPSIS, LINE_HEIGHT, draw_text, ellipsize, text_height, text_width, wrap_text
from pgt2m_engine.render.sheet import CAPTION_GAP, CELL_GAP, PAD, PAPER, ROW_GAP, TITLE_GAP, make_pose_sheet
from pgt2m_engine.motion.rotations import quat_from_axis_angle, qidentity, sixd_from_quat
from pgt2m_engine.motion.skeleton import JOINT_INDEX

INK = (0, 0, 0, 255)


def canvas(h: int = 40, w: int = 200) -> np.ndarray:
    return np.full((h, w, 4), 255, dtype=np.uint8)


def ink(img: np.ndarray) -> np.ndarray:
    return img[..., 0] < 128


def identity_pose() -> np.ndarray:
    return pose_positions(np.tile(np.array([1, 0, 0, 0, 1, 0], dtype=np.float32), 22))


def kick_pose() -> np.ndarray:
    q = qidentity((22,))
    q[JOINT_INDEX["right_hip"]] = quat_from_axis_angle(np.array([-np.pi / 2, 0.0, 0.0]))
    return pose_positions(sixd_from_quat(q).reshape(-1).astype(np.float32))


# --- text ---------------------------------------------------------------------------------------

def test_draw_text_inks_within_its_measured_box():
    img = canvas()
    draw_text(img, "a person bows", 7, 5, color=INK)
    rows, cols = np.nonzero(ink(img))
    assert cols.min() >= 7 and cols.max() <= 7 + text_width("a person bows")
    assert rows.min() >= 5 and rows.max() < 5 + LINE_HEIGHT


def test_text_width_grows_with_text_and_scale():
    assert text_width("") == 0 and 0 < text_width("A") < text_width("AB") < text_width("A B C")
    assert text_width("abc", 2) > 1.8 * text_width("abc")
    assert text_width("ab\nlonger line") == text_width("longer line")
    assert text_height(0) == 0 and text_height(3, 2) == 6 * LINE_HEIGHT


def test_newlines_start_new_lines():
    a, b = canvas(), canvas()
    draw_text(a, "ab\ncd", 3, 2, color=INK)
    draw_text(b, "ab", 3, 2, color=INK)
    draw_text(b, "cd", 3, 2 + LINE_HEIGHT, color=INK)
    assert np.array_equal(a, b)


def test_text_outside_the_image_is_clipped_and_bold_is_heavier():
    img = canvas(10, 10)
    draw_text(img, "Clipped Text?", 5, 5, color=INK)  # must not raise
    draw_text(img, "far away", 1000, 1000, color=INK)
    a, b = canvas(), canvas()
    draw_text(a, "Title", 0, 0, color=INK)
    draw_text(b, "Title", 0, 0, color=INK, bold=True)
    assert ink(b).sum() > ink(a).sum()


def test_unicode_text_draws():
    img = canvas()
    draw_text(img, "caf\u00e9 \u2192 \u00fcber", 2, 2, color=INK)
    assert ink(img).any()


def test_draw_text_rejects_non_rgba():
    with pytest.raises(ValueError):
        draw_text(np.zeros((10, 10, 3), dtype=np.uint8), "x", 0, 0)


def test_ellipsize():
    assert ellipsize("short", 100) == "short"
    cut = ellipsize("a person kicks forward with the right leg", 60)
    assert cut.endswith(ELLIPSIS) and text_width(cut) <= 60
    assert ellipsize("abc", 2) == ""
    assert ellipsize("abcdef", 30, scale=2).endswith(ELLIPSIS) and text_width(ellipsize("abcdef", 30, scale=2), 2) <= 30


def test_wrap_keeps_words_and_fits():
    text = "a person walks forward, then waves with the right hand"
    lines = wrap_text(text, 120)
    assert len(lines) > 1 and all(text_width(line) <= 120 for line in lines) and " ".join(lines) == text


def test_wrap_splits_long_words_and_ellipsizes():
    lines = wrap_text("supercalifragilisticexpialidocious", 40)
    assert len(lines) > 1 and all(text_width(line) <= 40 for line in lines) and "".join(lines) == "supercalifragilisticexpialidocious"
    short = wrap_text("one two three four five six seven eight", 50, max_lines=2)
    assert len(short) == 2 and short[-1].endswith(ELLIPSIS) and all(text_width(line) <= 50 for line in short)
    assert wrap_text("", 50) == []


def test_preview_labels_its_frames():
    from pgt2m_engine.motion.clip import MotionClip
    from pgt2m_engine.motion.skeleton import REST_OFFSETS
    trans = np.tile(REST_OFFSETS[0], (4, 1))
    clip = MotionClip(rotations=qidentity((4, 22)), root_translation=trans, fps=20.0)
    with_labels = preview.make_animation(clip, size=(80, 80), labels=True)
    without = preview.make_animation(clip, size=(80, 80), labels=False)
    diff = (with_labels[1] != without[1]).any(axis=-1)
    rows, cols = np.nonzero(diff)
    assert diff.any() and rows.max() < 3 + LINE_HEIGHT and cols.max() < 3 + text_width("frame 2 | 0.05 s") + 1
    assert preview.frame_label(1, 20.0) == "frame 2 | 0.05 s"  # Blender's frame numbers: from 1


def test_contact_sheet_has_a_title_sub_action_strips_and_guide_frames():
    from pgt2m_engine.motion.clip import MotionClip
    from pgt2m_engine.motion.skeleton import REST_OFFSETS
    trans = np.tile(REST_OFFSETS[0], (40, 1))
    guides = [{"frames": [0, 20], "guide_frame": 5}, {"frames": [20, 40], "guide_frame": 30}]
    clip = MotionClip(rotations=qidentity((40, 22)), root_translation=trans, fps=20.0, text="a person walks, then sits",
                      sub_actions=["a person walks", "a person sits"], guides=guides)
    idx = preview.frame_indices(40, 8)
    assert preview.guide_cells(clip, idx) == {1, 5} and preview.sub_action_at(clip, 25) == 1
    unimposed = [guides[0], {"frames": [20, 40], "guide_frame": None}]  # a body standing still: no guide imposed
    assert preview.guide_cells(MotionClip(rotations=clip.rotations, root_translation=trans, fps=20.0, guides=unimposed), idx) == {1}
    sheet = preview.make_contact_sheet(clip, frames=8, cols=4, cell=(60, 50))
    bare = preview.make_contact_sheet(clip, frames=8, cols=4, cell=(60, 50), labels=False)
    assert sheet.shape[1] == bare.shape[1] and sheet.shape[0] > bare.shape[0] + 5 * LINE_HEIGHT  # title block
    top = sheet.shape[0] - bare.shape[0] - preview.BAND * 2  # the grid starts under the title block
    strip = sheet[top + 60 + 1, 5]  # under the first cell: the first sub-action's colour
    assert tuple(strip) == preview.SUB_ACTION_COLORS[0]


# --- pose sheet ---------------------------------------------------------------------------------

def expected_size(rows, cell, title_lines, caption_lines):
    h, w = cell
    cols = max(len(c) for _, c in rows)
    cap = CAPTION_GAP + text_height(caption_lines) if caption_lines else 0
    row_h = [text_height(t) + TITLE_GAP + h + cap for t in title_lines]
    return 2 * PAD + sum(row_h) + (len(rows) - 1) * ROW_GAP, 2 * PAD + cols * w + (cols - 1) * CELL_GAP


def cell_boxes(rows, cell, title_lines, caption_lines):
    h, w = cell
    cap = CAPTION_GAP + text_height(caption_lines) if caption_lines else 0
    y, out = PAD, []
    for (_, cells), t in zip(rows, title_lines):
        top = y + text_height(t) + TITLE_GAP
        out.append([(top, PAD + c * (w + CELL_GAP)) for c in range(len(cells))])
        y = top + h + cap + ROW_GAP
    return out


def test_sheet_size_and_every_cell_has_a_figure():
    rest, kick = identity_pose(), kick_pose()
    rows = [
        ('cluster 17  cos 0.83  "a person kicks"', [(kick, "clip 12 f40"), (rest, "rest"), (kick, "kick")]),
        ("cluster 3  cos 0.61  \"walks\"", [(rest, "walk")]),
        ("cluster 9  cos 0.40", [(rest, ""), (kick, "user: my pose")]),
    ]
    cell = (96, 80)
    sheet = make_pose_sheet(rows, cell=cell)
    assert sheet.dtype == np.uint8 and sheet.shape == expected_size(rows, cell, [1, 1, 1], 1) + (4,)
    h, w = cell
    for row, boxes in zip(rows, cell_boxes(rows, cell, [1, 1, 1], 1)):
        for (pos, caption), (y, x) in zip(row[1], boxes):
            img = sheet[y : y + h, x : x + w]
            assert blue(img).sum() > 20 and orange(img).sum() > 20
            band = sheet[y + h + CAPTION_GAP : y + h + CAPTION_GAP + LINE_HEIGHT, x : x + w, 0] < 140
            assert band.any() == bool(caption)
        title = sheet[y - TITLE_GAP - LINE_HEIGHT : y - TITLE_GAP, PAD:-PAD, 0] < 100
        assert title.any()
    # The short second row leaves paper where the first row has cells.
    y, x = cell_boxes(rows, cell, [1, 1, 1], 1)[1][0]
    assert (sheet[y : y + h, x + w + CELL_GAP :] == PAPER).all()


def test_sheet_draws_every_pose_at_one_scale():
    rest = identity_pose()
    moved = rest + np.array([3.0, -2.0, 0.0])  # recentred: same picture
    rows = [("a", [(rest, "x"), (moved, "x")]), ("b", [(kick_pose(), "x"), (rest, "x")])]
    cell = (100, 100)
    sheet = make_pose_sheet(rows, cell=cell)
    (a, b), (_, d) = cell_boxes(rows, cell, [1, 1], 1)
    crop = lambda yx: sheet[yx[0] : yx[0] + 100, yx[1] : yx[1] + 100]  # noqa: E731
    assert np.array_equal(crop(a), crop(b)) and np.array_equal(crop(a), crop(d))
    alone = make_pose_sheet([("a", [(rest, "x")])], cell=cell)
    # A pose among a wider one is drawn smaller than alone: every cell shares the camera.
    assert blue(crop(a)).sum() < blue(alone[PAD + LINE_HEIGHT + TITLE_GAP :][:100, PAD : PAD + 100]).sum()


def test_sheet_wraps_long_titles_and_captions():
    rest = identity_pose()
    long = "cluster 1  cos 0.9  " + " ".join(["someone walks forward slowly"] * 20)
    rows = [(long, [(rest, "a long caption that will need more than two lines to say in a cell")]), ("short", [(rest, "b")])]
    cell = (64, 64)
    sheet = make_pose_sheet(rows, cell=cell, title_lines=2, caption_lines=2)
    assert sheet.shape[:2] == expected_size(rows, cell, [2, 1], 2)
    one = make_pose_sheet(rows, cell=cell, title_lines=1, caption_lines=1)
    assert one.shape[:2] == expected_size(rows, cell, [1, 1], 1)
    none = make_pose_sheet([("t", [(rest, ""), (rest, "")])], cell=cell)
    assert none.shape[:2] == expected_size([("t", [0, 0])], cell, [1], 0)


def test_sheet_scale_and_transparent_cells():
    rest = identity_pose()
    rows = [("Title", [(rest, "cap")])]
    big = make_pose_sheet(rows, cell=(60, 60), scale=2, background=None)
    h = 2 * PAD + text_height(1, 2) + TITLE_GAP + 60 + CAPTION_GAP + text_height(1, 2)
    assert big.shape == (h, 2 * PAD + 60, 4)
    y = PAD + text_height(1, 2) + TITLE_GAP
    assert (big[y + 5 : y + 55, PAD + 5 : PAD + 55, 3] == 0).any()  # transparent around the figure


def test_sheet_rejects_bad_input():
    with pytest.raises(ValueError):
        make_pose_sheet([])
    with pytest.raises(ValueError):
        make_pose_sheet([("t", [(np.zeros((21, 3)), "x")])])
    with pytest.raises(ValueError):
        make_pose_sheet([("t", [(np.full((22, 3), np.nan), "x")])])
    with pytest.raises(ValueError):
        make_pose_sheet([("t", [(identity_pose(), "x")])], cell=(0, 10))


def test_sheet_of_rows_without_cells():
    sheet = make_pose_sheet([("nothing here", [])], cell=(50, 100))
    assert sheet.shape[:2] == (2 * PAD + text_height(1) + TITLE_GAP + 50, 2 * PAD + 100)
    narrow = make_pose_sheet([("nothing here", [])], cell=(50, 40))  # the title wraps to the sheet's width
    assert narrow.shape[:2] == (2 * PAD + text_height(2) + TITLE_GAP + 50, 2 * PAD + 40)
