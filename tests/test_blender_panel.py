"""Panel draw() logic with a recording fake layout (background mode never draws panels)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from blender_helpers import addon, FakeLayout, prompt_scene, require_bpy  # noqa: F401 (addon: autouse fixture)

bpy = require_bpy()

from pgt2m_blender import armature, panel, state  # noqa: E402
from pgt2m_engine.generate import Settings  # noqa: E402


def draw(panel_cls) -> FakeLayout:
    layout = FakeLayout()
    panel_cls.draw(SimpleNamespace(layout=layout), bpy.context)
    return layout


@pytest.fixture(autouse=True)
def scene(tmp_path, monkeypatch):
    state.current_job = None
    return prompt_scene(bpy, monkeypatch, tmp_path / "user_poses.npz", prompt="a person jumps, then sits down")


def test_main_panel_settings_and_generate():
    layout = draw(panel.PGT2M_PT_main)
    props = [c[1][1] for c in layout.find("prop")]
    assert props == ["prompt", "seconds", "seed", "base", "guidance", "steps", "pose_strength", "turn_strength", "seat_height"]
    ops = [name for name, _ in layout.operators()]
    assert ops == ["pgt2m.random_seed", "pgt2m.split", "pgt2m.generate"]
    assert not layout.find("progress")


def test_main_panel_offers_load_from_a_baked_action(scene):
    from blender_helpers import wavy_clip

    from pgt2m_blender import bake

    arm = armature.create_smpl_armature(bpy.context, mannequin=False)
    assert "pgt2m.load_from_action" not in [n for n, _ in draw(panel.PGT2M_PT_main).operators()]
    bake.bake_clip(arm, wavy_clip(frames=3), scene)
    assert "pgt2m.load_from_action" in [n for n, _ in draw(panel.PGT2M_PT_main).operators()]


def test_main_panel_shows_progress_and_cancel_while_running(scene):
    job = state.GenerationJob(state.SESSION, scene.pgt2m.prompt, Settings(steps=10), scene.name)
    job.steps_done = 4
    job._loads = True  # as for the first job of a session: loading fills the first part of the bar
    job._on_stage("parser", 0.5)  # what Session.generator() calls as each loading stage begins
    state.current_job = job
    layout = draw(panel.PGT2M_PT_main)
    (progress,) = layout.find("progress")
    loading = state.LOAD_SHARE * 0.5 + (1 - state.LOAD_SHARE) * 0.4
    assert progress[2]["factor"] == pytest.approx(loading) and progress[2]["text"] == f"Loading parser {round(100 * loading)}%"
    assert "pgt2m.cancel" in [n for n, _ in layout.operators()] and "pgt2m.generate" not in [n for n, _ in layout.operators()]
    job._loads = False  # a warm session: the bar is the job's own steps
    (progress,) = draw(panel.PGT2M_PT_main).find("progress")
    assert progress[2]["factor"] == pytest.approx(0.4) and progress[2]["text"] == "Generating 40%"


def test_guides_panel_before_and_after_split(scene):
    assert draw(panel.PGT2M_PT_guides).labels() == ["Press Split to list the sub-actions"]
    bpy.ops.pgt2m.split()
    bpy.ops.pgt2m.pick_pose(sub_action=0, candidate=1)
    layout = draw(panel.PGT2M_PT_guides)
    (tl,) = layout.find("template_list")
    assert tl[1][0] == "PGT2M_UL_sub_actions" and tl[1][3] == "sub_actions"
    picks = [(op.sub_action, op.candidate) for name, op in layout.operators() if name == "pgt2m.pick_pose"]
    assert picks[:6] == [(0, j) for j in range(6)] and picks[6] == (0, -1)  # six thumbnails, then "clear pick"
    assert len(layout.find("template_icon")) == 6
    pressed = [c[2].get("depress") for c in layout.find("operator") if c[1][0] == "pgt2m.pick_pose"][:6]
    assert pressed == [False, True, False, False, False, False]
    others = {name for name, _ in layout.operators()}
    assert {"pgt2m.another_pose", "pgt2m.other_clusters", "pgt2m.use_current_pose"} <= others
    scene.pgt2m.prompt = "a person runs"
    assert any("Split again" in t for t in draw(panel.PGT2M_PT_guides).labels())


def test_sub_action_list_rows(scene):
    bpy.ops.pgt2m.split()
    scene.pgt2m.sub_actions[1].pick = 5
    rows = []
    for i, item in enumerate(scene.pgt2m.sub_actions):
        layout = FakeLayout()
        panel.PGT2M_UL_sub_actions.draw_item(None, bpy.context, layout, scene.pgt2m, item, 0, scene.pgt2m, "active_sub_action", i)
        rows.append(layout.find("label")[0][2])
    assert rows[0] == {"text": "1. a person jumps", "icon": "DOT"}
    assert rows[1]["text"] == "2. a person sits down" and rows[1].get("icon") == "PINNED"  # no icons in background


def test_timing_panel_and_each_sub_actions_start_and_regenerate(scene):
    props = [c[1][1] for c in draw(panel.PGT2M_PT_control).find("prop")]
    assert props == ["use_times", "continue_from_pose", "use_keys", "loop", "path_object"]
    s = scene.pgt2m
    s.prompt, s.seconds, s.steps = "a person walks forward, then waves with the right hand", 4.0, 2
    bpy.ops.pgt2m.split()
    s.active_sub_action = 1
    assert not any(t.startswith("Starts") for t in draw(panel.PGT2M_PT_guides).labels())  # unknown before Generate
    bpy.ops.pgt2m.generate()
    layout = draw(panel.PGT2M_PT_guides)
    start = state.SESSION.last.timeline.entries[1].start
    assert f"Starts {start:.1f} s" in layout.labels() and start > 0
    assert "pgt2m.regenerate_sub_action" in [n for n, _ in layout.operators()]


def test_output_panel_enabled_only_with_a_result():
    layout = draw(panel.PGT2M_PT_output)
    col = layout.find("column")[0][3]
    assert not col.enabled and [n for n, _ in col.operators()] == ["pgt2m.bake", "pgt2m.save_clip"]
    bpy.ops.pgt2m.generate()
    assert draw(panel.PGT2M_PT_output).find("column")[0][3].enabled
    assert {"export_anim.bvh", "export_scene.fbx"} <= {n for n, _ in layout.operators()}


def test_thumbnails_are_the_rasterised_pose_flipped_for_blender():
    import numpy as np

    from pgt2m_blender import previews, thumbnails
    from pgt2m_engine.memory.pose import pose_positions
    from pgt2m_engine.render.raster import render_pose

    guide = state.SESSION.guide(0)
    flat = thumbnails.thumbnail_pixels(guide.pose)
    size = thumbnails.THUMB_SIZE
    assert flat.shape == (size * size * 4,) and 0.0 <= flat.min() and flat.max() <= 1.0
    top_first = render_pose(pose_positions(guide.pose), size=(size, size))
    # Blender stores images bottom row first.
    assert (flat.reshape(size, size, 4)[0] * 255).round().astype(int).tolist() == top_first[-1].tolist()
    previews.pose_icon(0, guide.pose)
    preview = previews._previews()["pose0"]
    assert tuple(preview.image_size) == (size, size)
    # the list row draws the small icon: it must hold the same picture, averaged down
    icon = np.array(preview.icon_pixels_float[:]).reshape(thumbnails.ICON_SIZE, thumbnails.ICON_SIZE, 4)
    k = size // thumbnails.ICON_SIZE
    assert np.allclose(icon[0, 0], flat.reshape(size, size, 4)[:k, :k].mean(axis=(0, 1)), atol=1e-6)
    assert icon.std() > 0.01  # not blank
