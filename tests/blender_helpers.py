"""Shared pieces of the Blender add-on tests: the bpy import guard, a clean scene, test clips.

Run these tests with a Python that has the ``bpy`` wheel, e.g.
``.venv-bpy/bin/python -m pytest tests/test_blender_*.py``; elsewhere they skip.
"""

from __future__ import annotations

import numpy as np
import pytest

from pgt2m_engine.clip import GENERATED_FPS, MotionClip
from pgt2m_engine.rotations import qnormalize, quat_from_axis_angle
from pgt2m_engine.skeleton import NUM_JOINTS, REST_OFFSETS


def require_bpy():
    """Import and return ``bpy``, or skip the calling test module with the reason."""
    try:
        import bpy
    except ImportError as exc:
        pytest.skip(f"bpy is not importable here ({exc}); run with a venv that has the bpy wheel, "
                    "e.g. .venv-bpy/bin/python -m pytest tests/test_blender_*.py", allow_module_level=True)
    return bpy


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
    mode, platform-notes) from a camera in front of it, to its right, on a floor."""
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


# A sketch of Blender's dark theme.
_PANEL_BG, _WIDGET, _PRESSED, _TEXT, _HEADER = (48, 48, 48, 255), (84, 84, 84, 255), (71, 114, 179, 255), (230, 230, 230, 255), (40, 40, 40, 255)
_ROW = 22


def layout_image(bpy, panels: list[tuple[str, FakeLayout]], width: int = 300,
                 icons: list[np.ndarray] | None = None) -> np.ndarray:
    """Draw recorded panel layouts as an RGBA image, one panel under another with its header.

    Widgets are boxes with their text (props show their current value, operators their label);
    rows share their width, grids wrap. ``icons``: RGBA images for the ``template_icon`` calls in
    order (background mode has no icon ids to look them up by).
    """
    from pgt2m_engine.render.text import draw_text, ellipsize

    img = np.zeros((4000, width, 4), np.uint8)
    img[:] = _PANEL_BG
    icon_iter = iter(icons or [])

    def box(x, y, w, h, color):
        img[y + 1 : y + h - 1, x + 1 : x + w - 1] = color

    def text(x, y, w, s, dim=False):
        color = _TEXT if not dim else (150, 150, 150, 255)
        draw_text(img, ellipsize(s, max(0, w - 8)), x + 4, y + 7, color=color)

    def widget(call, x, y, w, enabled):
        name, args, kw, _ = call
        if name == "prop":
            data, prop = args[0], args[1]
            rna = data.bl_rna.properties[prop]
            value = getattr(data, prop)
            value = f"{value:.2f}" if isinstance(value, float) else str(value)
            label = kw.get("text", rna.name)
            box(x, y, w, _ROW, _WIDGET)
            text(x, y, w, f"{label}: {value}" if label else value, not enabled)
            return _ROW
        if name == "operator":
            idname = args[0]
            group, op = idname.split(".")
            label = kw.get("text", getattr(getattr(bpy.ops, group), op).get_rna_type().name)
            box(x, y, w, _ROW, _PRESSED if kw.get("depress") else _WIDGET)
            text(x, y, w, label or "(icon)", not enabled)
            return _ROW
        if name == "label":
            text(x, y, w, kw.get("text", ""))
            return _ROW
        if name == "progress":
            box(x, y, w, _ROW, _WIDGET)
            box(x, y, int(w * kw.get("factor", 0)), _ROW, _PRESSED)
            text(x, y, w, kw.get("text", ""))
            return _ROW
        if name == "template_list":
            data, prop, active = args[2], args[3], getattr(args[4], args[5])
            items = list(getattr(data, prop))
            rows = max(kw.get("rows", 3), len(items))
            box(x, y, w, rows * _ROW + 4, (36, 36, 36, 255))
            for i, item in enumerate(items):
                if i == active:
                    box(x + 2, y + 2 + i * _ROW, w - 4, _ROW, (60, 80, 110, 255))
                mark = "* " if item.pick >= 0 else ""
                text(x + 2, y + 2 + i * _ROW, w - 4, f"{mark}{i + 1}. {item.text}")
            return rows * _ROW + 4
        if name == "template_icon":
            thumb = next(icon_iter, None)
            size = min(w - 4, int(20 * kw.get("scale", 1)))
            if thumb is not None:
                idx = (np.arange(size) * thumb.shape[0] / size).astype(int)
                img[y + 2 : y + 2 + size, x + 2 : x + 2 + size] = thumb[idx][:, idx]
            return size + 4
        return 0  # separators and the like

    def place(layout, x, y, w, enabled=True):
        enabled = enabled and layout.enabled
        calls = layout.calls
        if layout.kind == "row" and calls:
            cw = w // len(calls)
            return max(draw(c, x + i * cw, y, cw, enabled) for i, c in enumerate(calls))
        if layout.kind == "grid_flow" and calls:
            cols = layout.options.get("columns", 3)
            cw, h_total = w // cols, 0
            for r in range(0, len(calls), cols):
                h_total += max(draw(c, x + i * cw, y + h_total, cw, enabled) for i, c in enumerate(calls[r : r + cols]))
            return h_total
        h = 0
        for c in calls:
            h += draw(c, x, y + h, w, enabled)
        return h

    def draw(call, x, y, w, enabled):
        child = call[3]
        return place(child, x, y, w, enabled) if isinstance(child, FakeLayout) else widget(call, x, y, w, enabled)

    y = 0
    for title, layout in panels:
        img[y : y + _ROW] = _HEADER
        draw_text(img, title, 8, y + 7, color=_TEXT, bold=True)
        y += _ROW + 4
        y += place(layout, 6, y, width - 12) + 8
    return img[:y]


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
