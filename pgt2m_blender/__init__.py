"""PG-T2M for Blender: text to motion in the 3D view's sidebar (tab "PG-T2M").

Installed as an extension, the zip carries the engine (as a wheel), its run-time wheels and the
assets; run from a checkout (tests, development), the engine and assets are the repository's.
Nothing here imports bpy at module level, so the add-on's plain-Python parts (``resample``,
``state``) import and test without Blender.
"""

import os
from pathlib import Path

_BUNDLED_ASSETS = Path(__file__).resolve().parent / "assets"


def register() -> None:
    # The engine finds its assets beside its own source by default; inside the extension they
    # sit beside this file. An explicit PGT2M_ASSETS (a user's own model) still wins.
    if (_BUNDLED_ASSETS / "manifest.json").is_file():
        os.environ.setdefault("PGT2M_ASSETS", str(_BUNDLED_ASSETS))
    from . import operators, panel, preferences, properties

    preferences.register()
    properties.register()
    operators.register()
    panel.register()


def unregister() -> None:
    from . import operators, panel, preferences, previews, properties

    panel.unregister()
    operators.unregister()
    properties.unregister()
    preferences.unregister()
    previews.clear()
