"""The SMPL body mesh from the user's model folder (a tiny synthetic model in SMPL's format),
else the mannequin with a note saying why."""

from __future__ import annotations

import pickle
import sys
import types

import numpy as np

from blender_helpers import addon, empty_scene, prefs, require_bpy, wavy_clip, write_smpl_npz  # noqa: F401

bpy = require_bpy()

from pgt2m_engine.motion.clip import save_clip  # noqa: E402
from pgt2m_engine.motion.skeleton import JOINT_NAMES  # noqa: E402

from pgt2m_blender import armature, smpl_model  # noqa: E402


def _body(arm):
    meshes = [c for c in arm.children if c.type == "MESH"]
    assert len(meshes) == 1
    return meshes[0]


def test_bake_skins_the_smpl_mesh_and_it_moves_with_the_bones(prefs, tmp_path):  # noqa: F811
    scene = empty_scene(bpy, fps=20)
    regressor = write_smpl_npz(tmp_path / "SMPL_NEUTRAL.npz")
    prefs.smpl_dir = str(tmp_path)
    clip_path = save_clip(wavy_clip(frames=21), tmp_path / "clip.npz")
    assert bpy.ops.pgt2m.bake(filepath=str(clip_path)) == {"FINISHED"}
    arm = bpy.context.active_object
    body = _body(arm)
    assert body.name.endswith("SMPL body") and body.parent == arm and len(body.data.vertices) == 72
    assert body.modifiers["Armature"].object == arm
    assert {g.name for g in body.vertex_groups} == set(JOINT_NAMES)
    # The hands' vertices went into the wrists' groups.
    wrist = body.vertex_groups["left_wrist"].index
    assert sum(any(g.group == wrist for g in v.groups) for v in body.data.vertices) == 6
    # Rest: the regressed joints sit on the bone heads (the fixture's skeleton is 10 % smaller).
    rest = np.array([tuple(v.co) for v in body.data.vertices])
    heads = np.array([tuple(arm.data.bones[n].head_local) for n in JOINT_NAMES])
    np.testing.assert_allclose(regressor[:22] @ rest, heads, atol=1e-4)
    # Posed: each vertex follows its bone (weights are one-hot in the fixture).
    scene.frame_set(11)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    posed = body.evaluated_get(depsgraph).to_mesh()
    got = np.array([tuple(v.co) for v in posed.vertices])
    body.evaluated_get(depsgraph).to_mesh_clear()
    ev = arm.evaluated_get(depsgraph)
    for j, name in enumerate(JOINT_NAMES):
        m = np.array(ev.pose.bones[name].matrix) @ np.linalg.inv(np.array(arm.data.bones[name].matrix_local))
        idx = np.arange(3 * j, 3 * j + 3)
        want = rest[idx] @ m[:3, :3].T + m[:3, 3]
        np.testing.assert_allclose(got[idx], want, atol=1e-4, err_msg=name)
    assert np.abs(got - rest).max() > 0.05  # it did move


def test_without_a_model_the_mannequin_says_why(tmp_path):
    empty_scene(bpy)
    cases = [("", "no SMPL model folder"), (str(tmp_path), "no SMPL_NEUTRAL")]
    bad = tmp_path / "bad"
    bad.mkdir()
    np.savez(bad / "SMPL_MALE.npz", v_template=np.zeros((3, 3)))
    cases.append((str(bad), "SMPL_MALE.npz: not an SMPL model, it lacks f, weights"))
    for folder, why in cases:
        arm = armature.create_smpl_armature(bpy.context, mannequin=False)
        level, note = armature.add_body(bpy.context, arm, folder)
        assert why in note and note.startswith("mannequin body") and "\n" not in note, note
        assert {g.name for g in _body(arm).vertex_groups} == set(JOINT_NAMES)
    assert level == "WARNING"


def test_pkl_reads_without_chumpy(tmp_path):
    """The original .pkl holds chumpy arrays and a scipy sparse regressor: read without either."""
    write_smpl_npz(tmp_path / "m.npz")
    arrays = dict(np.load(tmp_path / "m.npz"))
    fake = types.ModuleType("chumpy")

    class Ch:  # pickles as chumpy.Ch with its value in x, as chumpy's objects do
        def __init__(self, x):
            self.x = x

    Ch.__module__, Ch.__qualname__ = "chumpy", "Ch"
    fake.Ch = Ch
    sys.modules["chumpy"] = fake
    try:
        data = {k: Ch(v) if k in ("v_template", "shapedirs") else v for k, v in arrays.items()}
        try:
            import scipy.sparse
            data["J_regressor"] = scipy.sparse.csc_matrix(arrays["J_regressor"])
        except ImportError:
            pass
        (tmp_path / "SMPL_FEMALE.pkl").write_bytes(pickle.dumps(data, protocol=2))
    finally:
        del sys.modules["chumpy"]
    path = smpl_model.find_model_file(tmp_path)
    assert path.name == "SMPL_FEMALE.pkl"
    model = smpl_model.load_model(path)
    np.testing.assert_array_equal(model.v_template, arrays["v_template"])
    np.testing.assert_array_equal(model.j_regressor, arrays["J_regressor"])
