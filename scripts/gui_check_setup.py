"""Run inside Blender by scripts/gui_check.sh: lays the window out for the screenshots (no
splash, the 3D view's sidebar open, the Properties editor turned into the Info editor), writes
the areas' screen rectangles to $GUI_GEOMETRY for the driver's clicks, and keeps writing what
the panel shows to $GUI_STATE, so the driver knows when a job has ended. It never presses a
button: the driver's real mouse and keyboard input does."""

import json
import os
import sys

import bpy

ADDON = "bl_ext.user_default.pgt2m"


def _layout() -> None:
    bpy.context.preferences.view.show_splash = False
    win = bpy.context.window_manager.windows[0]
    for area in win.screen.areas:
        if area.type == "VIEW_3D":
            area.spaces[0].show_region_ui = True
        elif area.type == "PROPERTIES":
            area.type = "INFO"
    areas = []
    for area in win.screen.areas:
        # X11 counts y from the top, Blender from the bottom
        regions = {r.type: [r.x, win.height - r.y - r.height, r.width, r.height] for r in area.regions}
        areas.append({"type": area.type, "rect": [area.x, win.height - area.y - area.height, area.width, area.height],
                      "regions": regions})
    with open(os.environ["GUI_GEOMETRY"], "w") as f:
        json.dump({"window": [win.width, win.height], "areas": areas}, f, indent=1)


def _state() -> dict:
    scene = bpy.context.scene
    jobs = sys.modules.get(f"{ADDON}.state")
    job = getattr(jobs, "current_job", None) if jobs else None
    out = {"frame": scene.frame_current, "actions": [a.name for a in bpy.data.actions],
           "armatures": [o.name for o in scene.objects if o.type == "ARMATURE"],
           "job": f"{job.text} {round(100 * job.progress)}%" if job is not None else None}
    s = getattr(scene, "pgt2m", None)
    if s is not None:
        out.update(status=s.status, prompt=s.prompt, seed=s.seed, result_id=s.result_id, clip_path=s.clip_path,
                   sub_actions=[{"text": a.text, "candidates": len(a.candidates), "pick": a.pick} for a in s.sub_actions])
    return out


def _observe():
    try:
        state = _state()
    except Exception as exc:  # noqa: BLE001 (observation only: report and keep going)
        state = {"error": repr(exc)}
    tmp = os.environ["GUI_STATE"] + ".tmp"
    with open(tmp, "w") as f:
        json.dump(state, f)
    os.replace(tmp, os.environ["GUI_STATE"])
    return 0.25


def _first():
    _layout()
    bpy.app.timers.register(_observe, first_interval=0.1, persistent=True)
    return None


bpy.app.timers.register(_first, first_interval=1.0)
