"""What the add-on registers when Blender's Python lacks a module it cannot bundle (numpy, which
must be Blender's own): the reason and the fix, in its preferences and in the sidebar tab,
instead of a traceback from ``register()``. Imports nothing beyond bpy and the standard library."""

import importlib.util

import bpy

from .ui_text import draw_lines

# module -> how to get it where Blender comes from a distribution's packages
NEEDED = {"numpy": "Debian, Ubuntu: sudo apt install python3-numpy; Fedora: sudo dnf install python3-numpy"}

_problem = ""


def missing_modules() -> list[str]:
    """The needed modules this Blender's Python cannot import."""
    return [name for name in NEEDED if importlib.util.find_spec(name) is None]


def message(missing: list[str]) -> str:
    names = ", ".join(missing)
    fixes = "; ".join(NEEDED[m] for m in missing)
    return f"PG-T2M needs {names}, which this Blender lacks. Install it ({fixes}) or use Blender from blender.org, then restart Blender"


class PGT2M_MissingPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    def draw(self, context):
        draw_lines(self.layout, _problem, context.region.width if context.region else 600, icon="ERROR")


class PGT2M_PT_missing(bpy.types.Panel):
    bl_label = "PG-T2M"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "PG-T2M"

    def draw(self, context):
        draw_lines(self.layout, _problem, context.region.width if context.region else 0, icon="ERROR")


CLASSES = (PGT2M_MissingPreferences, PGT2M_PT_missing)


def register(missing: list[str]) -> None:
    global _problem
    _problem = message(missing)
    print(_problem, flush=True)  # the one console line; the preferences and the sidebar say it in the UI
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def registered() -> bool:
    return bool(_problem)


def unregister() -> None:
    global _problem
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
    _problem = ""
