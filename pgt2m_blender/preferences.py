"""Add-on preferences: where the assets are, and how many threads the model may use."""

import os

import bpy
from bpy.props import IntProperty, StringProperty

from . import state

_DEFAULT_ASSETS = os.environ.get("PGT2M_ASSETS", "")  # bundled (or the user's override) at start-up


def _apply(prefs, _context=None) -> None:
    """Make the engine use these settings: the warm generator is dropped and reloads on next use."""
    folder = bpy.path.abspath(prefs.assets_dir) if prefs.assets_dir else _DEFAULT_ASSETS
    if folder:
        os.environ["PGT2M_ASSETS"] = folder
    elif "PGT2M_ASSETS" in os.environ:
        del os.environ["PGT2M_ASSETS"]
    state.SESSION.configure(threads=prefs.threads or None)


class PGT2M_Preferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    assets_dir: StringProperty(
        name="Assets folder", subtype="DIR_PATH", update=_apply,
        description="A folder with manifest.json, model/, text_encoder/ and pose_memory/ (empty: the bundled assets)")
    threads: IntProperty(name="Threads", default=0, min=0, max=64, update=_apply,
                         description="CPU threads for the motion model (0: all cores but one)")

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "assets_dir")
        layout.prop(self, "threads")


def register() -> None:
    bpy.utils.register_class(PGT2M_Preferences)
    addon = bpy.context.preferences.addons.get(__package__)
    if addon is not None and addon.preferences is not None:
        _apply(addon.preferences)


def unregister() -> None:
    bpy.utils.unregister_class(PGT2M_Preferences)
