"""What the add-on registers when Blender's Python lacks a module it cannot bundle (numpy, which
must be Blender's own): the reason and the fix, in its preferences and in the sidebar tab,
instead of a traceback from ``register()``. Imports nothing beyond bpy and the standard library."""

import importlib.util
import textwrap

import bpy

# module -> how to get it where Blender comes from a distribution's packages
NEEDED = {"numpy": "Debian/Ubuntu: sudo apt install python3-numpy; Fedora: sudo dnf install python3-numpy"}

_problem = ""


def missing_modules() -> list[str]:
    """The needed modules this Blender's Python cannot import."""
    return [name for name in NEEDED if importlib.util.find_spec(name) is None]


def message(missing: list[str]) -> str:
    names = ", ".join(missing)
    fixes = "; ".join(NEEDED[m] for m in missing)
    return (f"PG-T2M needs {names}, which this Blender's Python does not have ({fixes}; or use Blender from "
            "blender.org, which ships it), then restart Blender")


def _draw_lines(layout, text: str) -> None:
    col = layout.column(align=True)
    for i, line in enumerate(textwrap.wrap(text, 70)):
        col.label(text=line, icon="ERROR" if i == 0 else "BLANK1")


class PGT2M_MissingPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    def draw(self, context):
        _draw_lines(self.layout, _problem)


class PGT2M_PT_missing(bpy.types.Panel):
    bl_label = "PG-T2M"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "PG-T2M"

    def draw(self, context):
        _draw_lines(self.layout, _problem)


CLASSES = (PGT2M_MissingPreferences, PGT2M_PT_missing)


def register(missing: list[str]) -> None:
    global _problem
    _problem = message(missing)
    print(_problem)  # the one console line; the preferences and the sidebar say it in the UI
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def registered() -> bool:
    return bool(_problem)


def unregister() -> None:
    global _problem
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
    _problem = ""
