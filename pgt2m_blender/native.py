"""Native libraries the engine loads that must not bind to Blender's own symbols.

srsly (spaCy's JSON library) ships a C extension, ``srsly.ujson``, that exports generic names
such as ``encode``. A Blender linked against ffmpeg with codec2 (Debian's and other distributions'
builds) already has libcodec2's ``encode`` in the global symbol scope, so srsly's calls land in
the codec and Blender crashes the first time spaCy writes JSON (loading its model: Split).
Loading that one extension with ``RTLD_DEEPBIND`` makes it resolve its own symbols first.
``scripts/gui_check.sh`` lists every exported symbol of the bundled extensions that Blender's
loaded libraries also define: the others are C++ template copies, identical by definition.
"""

import os
import sys

ISOLATED = ("srsly.ujson",)  # extensions whose exported names clash with common C libraries


def isolate_clashing_symbols() -> None:
    """Import the modules of ``ISOLATED`` with ``RTLD_DEEPBIND`` (Linux/glibc only; elsewhere
    symbols do not interpose this way). Call on the main thread before anything imports spaCy:
    the flag is process-wide while it is set."""
    deepbind = getattr(os, "RTLD_DEEPBIND", 0)
    if not deepbind or any(name in sys.modules for name in ISOLATED):
        return
    flags = sys.getdlopenflags()
    sys.setdlopenflags(flags | deepbind)
    try:
        for name in ISOLATED:
            try:
                __import__(name)
            except ImportError:
                pass  # spaCy is optional: the rule-based splitter needs none of it
    finally:
        sys.setdlopenflags(flags)
