"""PG-T2M for Blender: text to motion in the 3D view's sidebar (tab "PG-T2M").

Installed as an extension, the zip carries the engine (as a wheel), its run-time wheels and the
assets; run from a checkout (tests, development), the engine and assets are the repository's.
Nothing here imports bpy at module level, so the add-on's plain-Python parts (``resample``,
``state``) import and test without Blender.
"""

from pathlib import Path

BUNDLED_ASSETS = Path(__file__).resolve().parent / "assets"


SUPPORTED = "Blender 4.2 LTS or later (tested on 4.2, 4.5, 5.0, 5.2 and 5.3)"


def register() -> None:
    import bpy

    if bpy.app.version < (4, 2, 0):
        raise RuntimeError(f"PG-T2M needs {SUPPORTED}; this is Blender {bpy.app.version_string}")
    from . import missing

    if absent := missing.missing_modules():
        missing.register(absent)  # a Blender without numpy: say why and how to fix it, nothing else
        return
    from . import native

    native.isolate_clashing_symbols()
    from pgt2m_engine import places

    # The engine finds its assets beside its own source by default; inside the extension they
    # sit beside this file (an explicit PGT2M_ASSETS, a user's own model, still wins). The
    # user's own guide poses live in Blender's user folder for this extension.
    places.use("assets", BUNDLED_ASSETS if (BUNDLED_ASSETS / "manifest.json").is_file() else None)
    places.use("user", _extension_user_folder())
    from . import mapping, operators, panel, preferences, properties

    preferences.register()
    properties.register()
    operators.register()
    panel.register()
    mapping.register()


def _extension_user_folder() -> str | None:
    """``bpy.utils.extension_path_user`` when installed as an extension; None when run from a
    checkout (tests, development), where the engine's own default applies."""
    import bpy

    if not __package__.startswith("bl_ext."):
        return None
    return bpy.utils.extension_path_user(__package__, create=True)


def unregister() -> None:
    from . import missing

    if missing.registered():
        missing.unregister()
        return
    from . import mapping, operators, panel, preferences, previews, properties

    mapping.unregister()
    panel.unregister()
    operators.unregister()
    properties.unregister()
    preferences.unregister()
    previews.clear()
