"""Add-on preferences: where the assets and the user's SMPL model are, how many threads the model
may use, and the duration new scenes start with."""

import bpy
from bpy.props import FloatProperty, IntProperty, StringProperty

from pgt2m_engine import places
from pgt2m_engine.defaults import MAX_SECONDS, MIN_SECONDS, SECONDS as DEFAULT_SECONDS

from . import BUNDLED_ASSETS, state


def _apply(prefs, _context=None) -> None:
    """Make the engine use these settings: the warm generator is dropped and reloads on next use."""
    bundled = BUNDLED_ASSETS if (BUNDLED_ASSETS / "manifest.json").is_file() else None
    places.use("assets", bpy.path.abspath(prefs.assets_dir) if prefs.assets_dir else bundled)
    state.SESSION.configure(threads=prefs.threads or None)


def get(context: bpy.types.Context | None = None):
    """This add-on's preferences, or None where it runs without an add-on entry (``register()``
    called by a script or test rather than enabled in Blender)."""
    addon = (context or bpy.context).preferences.addons.get(__package__)
    return addon.preferences if addon is not None else None


def default_seconds(context: bpy.types.Context | None = None) -> float:
    prefs = get(context)
    return prefs.default_seconds if prefs is not None else DEFAULT_SECONDS


def smpl_dir(context: bpy.types.Context | None = None) -> str:
    """The SMPL model folder (absolute), or "" when not set."""
    prefs = get(context)
    return bpy.path.abspath(prefs.smpl_dir) if prefs is not None and prefs.smpl_dir else ""


class PGT2M_Preferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    assets_dir: StringProperty(
        name="Model folder", subtype="DIR_PATH", update=_apply,
        description="Your own model: a folder made by 'pgt2m export-model CHECKPOINT --out DIR' (manifest.json, model/, "
                    "text_encoder/, pose_memory/); empty: the bundled default model")
    threads: IntProperty(name="Threads", default=0, min=0, max=64, update=_apply,
                         description="CPU threads for the motion model (0: all cores but one)")
    default_seconds: FloatProperty(
        name="Default duration", default=DEFAULT_SECONDS, min=MIN_SECONDS, max=MAX_SECONDS, step=50,
        unit="TIME_ABSOLUTE", description="The motion length a scene starts with, until Seconds is set in it")
    smpl_dir: StringProperty(
        name="SMPL model folder", subtype="DIR_PATH",
        description="A folder with your SMPL model (SMPL_NEUTRAL.npz, SMPL_MALE.npz, ... or .pkl): new armatures "
                    "get the SMPL body mesh instead of the mannequin. The model is not bundled (its licence)")

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "assets_dir")
        layout.prop(self, "threads")
        layout.prop(self, "default_seconds")
        layout.prop(self, "smpl_dir")


def register() -> None:
    bpy.utils.register_class(PGT2M_Preferences)
    prefs = get()
    if prefs is not None:
        _apply(prefs)


def unregister() -> None:
    bpy.utils.unregister_class(PGT2M_Preferences)
