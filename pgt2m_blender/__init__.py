"""PG-T2M for Blender: text to motion in the 3D view's sidebar (tab "PG-T2M").

Installed as an extension, the zip carries the engine (its source, beside this file), its run-time
wheels and the assets; run from a checkout (tests, development), the engine and assets are the
repository's.
Nothing here imports bpy at module level, so the add-on's plain-Python parts (``bone_space``,
``state``) import and test without Blender.
"""

import importlib.abc
import importlib.util
import sys
from pathlib import Path

BUNDLED_ASSETS = Path(__file__).resolve().parent / "assets"
BUNDLED_ENGINE = Path(__file__).resolve().parent / "pgt2m_engine"


class _BundledEngine(importlib.abc.MetaPathFinder):
    """Inside the extension the engine is a folder beside this file; it is imported under its own
    top-level name, ``pgt2m_engine``, which the add-on and the engine itself use. Only that one
    name is resolved here (its submodules follow its ``__path__``): sys.path stays as Blender
    set it, and one copy of each module exists."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "pgt2m_engine":
            return None
        return importlib.util.spec_from_file_location(fullname, BUNDLED_ENGINE / "__init__.py",
                                                      submodule_search_locations=[str(BUNDLED_ENGINE)])


if (BUNDLED_ENGINE / "__init__.py").is_file():
    # an add-on reload brings a new finder class: drop the old one, and find the bundled engine
    # before any other install of it
    sys.meta_path[:] = [f for f in sys.meta_path if type(f).__name__ != "_BundledEngine"]
    sys.meta_path.insert(0, _BundledEngine())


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
