"""What a user must never lose: undo of Split, Generate and Regenerate; a bake onto a linked rig
(refused, with the override that keeps it); a saved clip baked from the UI; and the add-on on a
Blender whose Python lacks numpy (a message, not a traceback)."""

from __future__ import annotations

import pytest

from blender_helpers import addon, empty_scene, prompt_scene, require_bpy, wavy_clip  # noqa: F401 (addon: autouse fixture)

bpy = require_bpy()

from pgt2m_blender import armature, missing, operators  # noqa: E402
from pgt2m_engine.motion.clip import save_clip  # noqa: E402

PROMPT = "a person walks forward, then waves with the right hand"


@pytest.fixture(autouse=True)
def scene(tmp_path, monkeypatch):
    return prompt_scene(bpy, monkeypatch, tmp_path / "user_poses.npz", prompt=PROMPT, seconds=2.0, seed=3, steps=3)


def _pressed(op, **props) -> set[str]:
    """Call an operator as a button press does: with an undo step."""
    return op("EXEC_DEFAULT", True, **props)


def test_undo_of_generate_and_regenerate_brings_the_earlier_motion_and_seed_back(scene):
    s = scene.pgt2m
    bpy.ops.ed.undo_push(message="start")
    assert _pressed(bpy.ops.pgt2m.split) == {"FINISHED"} and len(s.sub_actions) == 2
    assert _pressed(bpy.ops.pgt2m.generate) == {"FINISHED"}
    first = operators.scene_result(bpy.context.scene)[0]
    assert _pressed(bpy.ops.pgt2m.regenerate_sub_action, sub_action=1) == {"FINISHED"}
    scene = bpy.context.scene
    assert scene.pgt2m.seed != 3 and operators.scene_result(scene)[0] is not first
    bpy.ops.ed.undo()
    scene = bpy.context.scene  # undo replaces the scene's data
    assert scene.pgt2m.seed == 3 and operators.scene_result(scene)[0] is first
    bpy.ops.ed.undo()
    scene = bpy.context.scene
    assert operators.scene_result(scene) is None and len(scene.pgt2m.sub_actions) == 2
    bpy.ops.ed.undo()
    assert len(bpy.context.scene.pgt2m.sub_actions) == 0


def test_a_saved_clip_bakes_from_the_ui_and_other_files_are_refused(tmp_path):
    path = save_clip(wavy_clip(), tmp_path / "clip.npz")
    assert bpy.ops.pgt2m.bake_file(filepath=str(path)) == {"FINISHED"}
    assert "baked" in bpy.context.scene.pgt2m.status and len(bpy.data.actions) == 1
    with pytest.raises(RuntimeError, match="choose a .npz clip"):
        bpy.ops.pgt2m.bake_file(filepath=str(tmp_path / "clip.bvh"))
    assert bpy.context.scene.pgt2m.status.startswith("choose a .npz clip")  # the status line follows the error


def test_a_linked_rig_is_refused_and_its_override_keeps_the_bake(tmp_path):
    clip = wavy_clip()
    rig = armature.create_smpl_armature(bpy.context, clip.rest_offsets, mannequin=False)
    rig.name = "LibRig"
    lib = tmp_path / "lib.blend"
    bpy.data.libraries.write(str(lib), {rig, rig.data})
    empty_scene(bpy, fps=20)
    with bpy.data.libraries.load(str(lib), link=True) as (src, dst):
        dst.objects = ["LibRig"]
    linked = dst.objects[0]
    bpy.context.scene.collection.objects.link(linked)
    bpy.context.view_layer.objects.active = linked
    linked.select_set(True)
    path = save_clip(clip, tmp_path / "clip.npz")
    with pytest.raises(RuntimeError, match="is linked from .*lib.blend: a bake onto it would be lost on save"):
        bpy.ops.pgt2m.bake(filepath=str(path))
    assert len(bpy.data.actions) == 0
    assert bpy.ops.pgt2m.make_override() == {"FINISHED"}
    rig = bpy.context.active_object
    assert rig.override_library is not None
    assert bpy.ops.pgt2m.bake(filepath=str(path)) == {"FINISHED"}
    saved = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(saved))
    bpy.ops.wm.open_mainfile(filepath=str(saved))
    kept = [o for o in bpy.data.objects if o.type == "ARMATURE" and o.override_library is not None][0]
    assert kept.animation_data.action is not None and kept.animation_data.action.name.startswith("PG-T2M")


def test_without_numpy_the_add_on_says_how_to_get_it():
    text = missing.message(["numpy"])
    assert "needs numpy" in text and "apt install python3-numpy" in text and "restart Blender" in text
    import pgt2m_blender

    pgt2m_blender.unregister()  # the message takes the add-on's place (its preferences' id)
    missing.register(["numpy"])
    try:
        assert missing.registered() and hasattr(bpy.types, "PGT2M_PT_missing")
        assert not hasattr(bpy.types, "PGT2M_PT_main")
    finally:
        pgt2m_blender.unregister()  # unregisters the message only
        pgt2m_blender.register()
    assert not missing.registered() and hasattr(bpy.types, "PGT2M_PT_main")


def test_save_clip_remembers_its_path_for_bake_clip_file(scene, tmp_path):
    assert bpy.ops.pgt2m.generate() == {"FINISHED"}
    out = tmp_path / "walk.npz"
    assert bpy.ops.pgt2m.save_clip(filepath=str(out)) == {"FINISHED"} and out.is_file()
    assert scene.pgt2m.clip_path == str(out) and scene.pgt2m.status == f"saved {out}"
    assert bpy.ops.pgt2m.bake_file(filepath=scene.pgt2m.clip_path) == {"FINISHED"}
