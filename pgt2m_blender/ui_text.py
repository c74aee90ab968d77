"""Text for labels: Blender cuts a label that does not fit its region instead of wrapping it."""

import textwrap

import bpy


def wrapped(text: str, region_width: int) -> list[str]:
    """``text`` in lines that fit a region ``region_width`` pixels wide (0: unknown, a sidebar's
    300 assumed), at about 7 px a character at the user's UI scale."""
    scale = (bpy.context.preferences.system.ui_scale if bpy.context.preferences else 0) or 1.0
    chars = max(20, int((region_width or 300) / (7 * scale)) - 6)
    return textwrap.wrap(text, chars) or [""]


def draw_lines(layout, text: str, region_width: int, icon: str = "INFO") -> None:
    """``text`` as wrapped labels, ``icon`` on the first line and the others indented to match."""
    col = layout.column(align=True)
    for i, line in enumerate(wrapped(text, region_width)):
        col.label(text=line, icon=icon if i == 0 else "BLANK1")
