"""Shared pieces of the Blender add-on tests: the bpy import guard, a clean scene, test clips.

Run these tests with a Python that has the ``bpy`` wheel, e.g.
``.venv-bpy/bin/python -m pytest tests/test_blender_*.py``; elsewhere they skip.
"""

from __future__ import annotations

import numpy as np
import pytest

from pgt2m_engine.motion.clip import GENERATED_FPS, MotionClip
from pgt2m_engine.motion.rotations import qnormalize, quat_from_axis_angle
from pgt2m_engine.motion.skeleton import NUM_JOINTS, REST_OFFSETS


def require_bpy():
    """Import and return ``bpy``, or skip the calling test module with the reason."""
    try:
        import bpy
    except ImportError as exc:
        pytest.skip(f"bpy is not importable here ({exc}); run with a venv that has the bpy wheel, "
                    "e.g. .venv-bpy/bin/python -m pytest tests/test_blender_*.py", allow_module_level=True)
    return bpy


def prompt_scene(bpy, monkeypatch, user_poses, fps: int = 20, **settings) -> "bpy.types.Scene":
    """A fresh scene whose panel holds ``settings`` (prompt, seconds, seed, ...), with no kept
    generation and the user's poses at ``user_poses`` (a test's own file)."""
    from pgt2m_blender import state

    monkeypatch.setenv("PGT2M_USER_POSES", str(user_poses))
    state.SESSION.forget()
    scene = empty_scene(bpy, fps=fps)
    for name, value in settings.items():
        setattr(scene.pgt2m, name, value)
    return scene


def empty_scene(bpy, fps: int = 20) -> "bpy.types.Scene":
    """Reset to an empty file (add-ons stay enabled, unlike read_factory_settings) at ``fps``."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = fps
    scene.render.fps_base = 1.0
    scene.frame_start = 1
    return scene


def wavy_clip(frames: int = 61, seed: int = 0, text: str = "a person waves both arms") -> MotionClip:
    """A smooth synthetic clip: every joint swings up to ~70 degrees, the root walks and turns.

    Large, all-axis rotations on every joint, so a wrong bone-space conversion cannot pass.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / GENERATED_FPS
    amp = rng.uniform(0.3, 1.2, (NUM_JOINTS, 3))
    freq = rng.uniform(0.3, 1.5, (NUM_JOINTS, 3))
    phase = rng.uniform(0, 2 * np.pi, (NUM_JOINTS, 3))
    aa = amp * np.sin(2 * np.pi * freq * t[:, None, None] + phase)
    rot = qnormalize(quat_from_axis_angle(aa))
    trans = np.stack([0.4 * t, -0.8 * t, REST_OFFSETS[0, 2] + 0.05 * np.sin(3 * t)], axis=1)
    return MotionClip(rot, trans, GENERATED_FPS, text=text, sub_actions=[text], guides=[], seed=seed, model="test")


def render_frame(bpy, scene, arm, frame: int, path, size: int = 480, pelvis: str = "pelvis") -> None:
    """Render ``frame`` of the baked ``arm`` with Workbench (EEVEE is unusable in background
    mode, docs/blender.md) from a camera in front of it, to its right, on a floor."""
    import bmesh
    from mathutils import Vector

    scene.frame_set(frame)
    pelvis = arm.matrix_world @ arm.pose.bones[pelvis].head
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(cam)
    target = pelvis + Vector((0.0, 0.0, -0.1))
    cam.location = target + Vector((-2.2, -3.4, 0.7))
    cam.rotation_euler = (target - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    floor = bpy.data.meshes.new("floor")
    bm = bmesh.new()
    bmesh.ops.create_grid(bm, x_segments=12, y_segments=12, size=8.0)
    bm.to_mesh(floor)
    bm.free()
    scene.collection.objects.link(bpy.data.objects.new("floor", floor))
    scene.render.engine = "BLENDER_WORKBENCH"
    shading = scene.display.shading
    shading.light, shading.show_shadows, shading.show_cavity = "STUDIO", True, True
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)


class FakeLayout:
    """A stand-in for ``bpy.types.UILayout`` that records every call (panels are never drawn in
    background mode, so their ``draw()`` is tested on this). Sub-layouts (row, column, ...) are
    FakeLayouts too; ``operator()`` returns a namespace the draw code sets properties on.
    """

    CONTAINERS = {"row", "column", "box", "split", "grid_flow", "column_flow"}

    def __init__(self, kind: str = "column", options: dict | None = None) -> None:
        self.kind = kind
        self.options = options or {}
        self.calls: list[tuple[str, tuple, dict, object]] = []
        self.enabled = True

    def __getattr__(self, name: str):
        from types import SimpleNamespace

        def record(*args, **kwargs):
            child = (FakeLayout(name, kwargs) if name in self.CONTAINERS
                     else SimpleNamespace() if name == "operator" else None)
            self.calls.append((name, args, kwargs, child))
            return child

        return record

    def walk(self):
        """Every call in this layout and its sub-layouts."""
        for call in self.calls:
            yield call
            if isinstance(call[3], FakeLayout):
                yield from call[3].walk()

    def find(self, name: str) -> list[tuple]:
        return [c for c in self.walk() if c[0] == name]

    def operators(self) -> list[tuple[str, object]]:
        return [(c[1][0], c[3]) for c in self.find("operator")]

    def labels(self) -> list[str]:
        return [c[2].get("text", "") for c in self.find("label")]


@pytest.fixture(scope="module", autouse=True)
def addon():
    """The add-on registered for a whole test module (import this name to use it)."""
    import pgt2m_blender

    pgt2m_blender.register()
    yield
    pgt2m_blender.unregister()


@pytest.fixture
def prefs(addon):
    """The add-on's preferences: ``register()`` alone makes no add-on entry, so add one for the
    test (as enabling the add-on in Blender does) and remove it after."""
    import bpy

    import pgt2m_blender

    entry = bpy.context.preferences.addons.new()
    entry.module = pgt2m_blender.__name__
    yield entry.preferences
    bpy.context.preferences.addons.remove(entry)


def write_smpl_npz(path, scale: float = 0.9, betas: int = 10, seed: int = 0):
    """A tiny model file in the SMPL ``.npz`` format smplx reads: three vertices around each of
    SMPL's 24 joints (Y up, the armature's skeleton scaled by ``scale``), one triangle each, each
    vertex weighted fully to its joint, the regressor averaging them, random ``shapedirs``.

    Returns the ``J_regressor`` (24, V) to regress joints from fitted vertices.
    """
    from pgt2m_blender.armature import rest_layout

    heads, _ = rest_layout()
    zup = np.concatenate([heads, heads[20:22] + [[0.08, 0, 0], [-0.08, 0, 0]]])  # + the hands
    joints = scale * np.stack([zup[:, 0], zup[:, 2], -zup[:, 1]], axis=1)  # Z up -> SMPL's Y up
    around = np.array([[0.02, 0.0, 0.0], [-0.01, 0.02, 0.0], [-0.01, -0.02, 0.01]])
    verts = (joints[:, None] + around[None]).reshape(-1, 3)
    n = len(verts)
    weights = np.repeat(np.eye(24), 3, axis=0)
    regressor = weights.T / 3.0
    rng = np.random.default_rng(seed)
    np.savez(path, v_template=verts, f=np.arange(n).reshape(-1, 3), weights=weights, J_regressor=regressor,
             kintree_table=np.stack([np.r_[-1, np.arange(23)], np.arange(24)]),
             shapedirs=rng.normal(scale=0.01, size=(n, 3, betas)), posedirs=np.zeros((n, 3, 207)))
    return regressor
