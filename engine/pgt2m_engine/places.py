"""Where the engine reads and writes outside its own files: the assets, the cache of derived data
and the user's own files (guide poses).

Each place is, in order: its environment variable; else the folder the host program set with
:func:`use` (the Blender add-on: its bundled assets and Blender's user folder for extensions, so
it never writes ``os.environ``); else the default: the repository's ``assets/``, and the
platform's user cache and config folders (platformdirs: ``~/.cache/pgt2m`` and ``~/.config/pgt2m``
on Linux, where earlier versions kept them too).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator

import platformdirs

ENV = {"assets": "PGT2M_ASSETS", "cache": "PGT2M_CACHE", "user": "PGT2M_USER_DIR"}
_host: dict[str, Path] = {}


def use(place: str, folder: str | os.PathLike | None) -> None:
    """Set (or with None clear) the host's folder for ``place`` ("assets", "cache", "user")."""
    if place not in ENV:
        raise ValueError(f"unknown place {place!r}; one of {', '.join(ENV)}")
    if folder is None:
        _host.pop(place, None)
    else:
        _host[place] = Path(folder)


@contextlib.contextmanager
def using(place: str, folder: str | os.PathLike | None) -> Iterator[None]:
    """:func:`use` for the length of a block (a command's ``--model``), then the previous
    host folder again."""
    before = _host.get(place)
    use(place, folder)
    try:
        yield
    finally:
        use(place, before)


def folder(place: str) -> Path:
    """The folder of ``place`` (see the module doc for the order)."""
    env = os.environ.get(ENV[place])
    if env:
        return Path(env)
    if place in _host:
        return _host[place]
    if place == "assets":
        return Path(__file__).resolve().parents[2] / "assets"
    if place == "cache":
        return Path(platformdirs.user_cache_dir("pgt2m", appauthor=False))
    return Path(platformdirs.user_config_dir("pgt2m", appauthor=False))
