#!/usr/bin/env python3
"""The real-window check's driver, run inside the chroot by scripts/gui_check.sh: a real Blender
window under Xvfb, driven with real mouse clicks and typing (xdotool), with screenshots
(ImageMagick's import) after each step. Blender's own gui_check_setup.py only lays the window
out and reports what the panel shows.

Button positions are offsets from the 3D view sidebar's top-left corner, measured on Blender
4.3.2 at 1600x1000 with the default UI scale: after a change to the panel's layout, run the check,
look at the screenshots and adjust ``AT`` here.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

OUT = Path(sys.argv[1])  # then the mode: main or missing
PROMPT = "a person walks forward, then waves with the left hand, then sits down"
GEOMETRY, STATE = Path(os.environ["GUI_GEOMETRY"]), Path(os.environ["GUI_STATE"])

# (dx, dy) from the sidebar's top-left corner
AT = {
    "prompt": (134, 72), "split": (134, 250), "generate": (134, 276),
    "second_sub_action": (129, 581), "pick_third": (212, 779),
}
AT_BOTTOM = {"bake": (134, -140), "save_clip": (134, -99), "bake_file": (134, -73)}  # from the sidebar's bottom-left corner, scrolled to its end
TAB = (279, 175)  # the PG-T2M tab, from the sidebar's top-left corner


def xdo(*args: str) -> None:
    subprocess.run(["xdotool", *args], check=True)


def click(name: str, origin: tuple[int, int]) -> None:
    dx, dy = AT.get(name) or AT_BOTTOM.get(name) or TAB
    x, y = origin[0] + dx, origin[1] + dy
    xdo("mousemove", str(x - 5), str(y))
    time.sleep(0.2)
    xdo("mousemove", str(x), str(y))  # Blender highlights a button on hover before it takes the click
    time.sleep(0.3)
    xdo("click", "1")
    print(f"click {name} at {x},{y}", flush=True)


def shot(name: str) -> None:
    subprocess.run(["import", "-window", "root", str(OUT / f"{name}.png")], check=True)
    print(f"screenshot {name}.png", flush=True)


def state() -> dict:
    try:
        return json.loads(STATE.read_text())
    except (OSError, ValueError):
        return {}


def wait(what: str, done, timeout: float = 120.0, during=None) -> dict:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        s = state()
        if during is not None and s.get("job"):
            during(s)
            during = None
        if done(s):
            print(f"{what}: {time.monotonic() - t0:.1f} s; status: {s.get('status')!r}", flush=True)
            return s
        time.sleep(0.25)
    shot("failed")
    raise SystemExit(f"gui_check: {what} did not happen in {timeout:.0f} s; last state {state()}")


def sidebar() -> tuple[int, int]:
    geo = json.loads(GEOMETRY.read_text())
    view = next(a for a in geo["areas"] if a["type"] == "VIEW_3D")
    x, y, _, _ = view["regions"]["UI"]
    return x, y


def sidebar_bottom() -> tuple[int, int]:
    """The sidebar's bottom-left corner (offsets in ``AT_BOTTOM`` count up from it)."""
    geo = json.loads(GEOMETRY.read_text())
    view = next(a for a in geo["areas"] if a["type"] == "VIEW_3D")
    x, y, _, h = view["regions"]["UI"]
    return x, y + h


def scroll_to_end(origin: tuple[int, int]) -> None:
    """Bake and Save sit below the thumbnails: scroll the sidebar to its end, where the last panels
    have a fixed place above the region's bottom edge whatever the lines above them hold."""
    xdo("mousemove", str(origin[0] + 134), str(origin[1] + 400))
    time.sleep(0.2)
    xdo("click", "--repeat", "40", "--delay", "15", "5")
    time.sleep(0.8)


def loading_shots(s: dict) -> None:
    shot("02-loading")
    time.sleep(1.5)
    print(f"progress: {s.get('job')} then {state().get('job')}", flush=True)
    shot("02-loading-later")


def open_window() -> tuple[int, int]:
    """Wait for the window, close the splash, open the PG-T2M tab; returns the sidebar's corner."""
    wait("window", lambda s: "frame" in s and GEOMETRY.exists(), 60)
    time.sleep(1)
    xdo("mousemove", "800", "500")
    xdo("key", "Escape")  # the splash of a first start
    time.sleep(0.5)
    origin = sidebar()
    click("tab", origin)
    time.sleep(1)
    return origin


def missing() -> None:
    """Blender without numpy: the tab and the add-on's preferences say what is missing and how to
    get it."""
    open_window()
    shot("00-no-numpy")
    for x, y in ((82, 13), (135, 283)):  # Edit > Preferences...
        xdo("mousemove", str(x), str(y))
        time.sleep(0.3)
        xdo("click", "1")
        time.sleep(1.5)
    # without a window manager the new window opens partly off the screen: bring it in
    for window in subprocess.run(["xdotool", "search", "--name", "Preferences"], capture_output=True,
                                 text=True).stdout.split():
        xdo("windowmove", window, "200", "150")
    time.sleep(1)
    for x, y in ((240, 347), (388, 492)):  # Add-ons, then the PG-T2M row's expand arrow
        xdo("mousemove", str(x - 5), str(y))
        time.sleep(0.3)
        xdo("mousemove", str(x), str(y))
        time.sleep(0.3)
        xdo("click", "1")
        time.sleep(1.5)
    xdo("mousemove", "600", "500")
    xdo("click", "--repeat", "6", "--delay", "30", "5")  # down to the add-on's preferences
    time.sleep(1)
    shot("00-no-numpy-preferences")
    print("gui_check: missing-numpy shots done", flush=True)


def main() -> None:
    origin = open_window()
    shot("01-tab")
    click("prompt", origin)
    time.sleep(0.3)
    xdo("type", "--delay", "15", PROMPT)
    xdo("key", "Return")
    time.sleep(0.5)
    click("split", origin)
    wait("split", lambda s: len(s.get("sub_actions", [])) == 3 and s.get("job") is None
         and all(a["candidates"] for a in s["sub_actions"]), 180, during=loading_shots)
    time.sleep(1)
    shot("03-split")
    click("second_sub_action", origin)
    time.sleep(0.8)
    click("pick_third", origin)
    wait("pick", lambda s: s.get("sub_actions") and s["sub_actions"][1]["pick"] >= 0, 10)
    time.sleep(0.5)
    shot("04-pick")
    click("generate", origin)
    wait("generate", lambda s: s.get("result_id") and s.get("job") is None, 180,
         during=lambda s: shot("05-generating"))
    time.sleep(1)
    shot("05-generate")
    made = state()["result_id"]
    xdo("mousemove", "500", "450")
    xdo("key", "ctrl+z")  # undo Generate: the scene shows no generation (Bake greys out)
    wait("undo of generate", lambda s: s.get("result_id") == 0, 10)
    time.sleep(0.8)
    shot("05-undo-generate")
    xdo("key", "ctrl+shift+z")  # and redo brings the same motion back
    wait("redo of generate", lambda s: s.get("result_id") == made, 10)
    scroll_to_end(origin)
    shot("05-scrolled")
    xdo("mousemove", "500", "450")
    xdo("key", "Delete")  # the default Cube: the bake then makes a new SMPL armature
    time.sleep(0.5)
    click("bake", sidebar_bottom())
    wait("bake", lambda s: s.get("actions"), 60)
    time.sleep(1)
    shot("06-bake")
    xdo("mousemove", "500", "450")  # over the 3D view: the frame keys act on the scene
    xdo("key", "KP_Decimal")  # frame the new armature (View Selected)
    time.sleep(0.8)
    for frame, name in ((1, "07-frame-1"), (40, "08-frame-40"), (80, "09-frame-80")):
        xdo("key", "shift+Left")
        if frame > 1:
            xdo("key", "--repeat", str(frame - 1), "--delay", "20", "Right")
        wait(f"frame {frame}", lambda s, f=frame: s.get("frame") == f, 10)
        time.sleep(0.8)
        shot(name)
    scroll_to_end(origin)
    click("save_clip", sidebar_bottom())
    time.sleep(1.5)
    shot("10-save-clip")
    xdo("mousemove", "800", "500")  # keys go to the window under the pointer: the file browser
    xdo("key", "Return")  # the file browser's Save, with the name it offers
    saved = wait("save clip", lambda s: s.get("clip_path"), 20)["clip_path"]
    scroll_to_end(origin)
    click("bake_file", sidebar_bottom())
    time.sleep(1.5)
    shot("11-bake-clip-file-browser")
    xdo("mousemove", "800", "500")
    xdo("key", "Return")  # the browser opens on the clip saved last: bake it onto the selected rig
    wait("bake clip file", lambda s: len(s.get("actions", [])) == 2, 20)
    time.sleep(1)
    shot("12-bake-clip-file")
    print(f"baked the saved clip {saved}", flush=True)
    print("gui_check: done", flush=True)


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    {"main": main, "missing": missing}[sys.argv[2]]()
