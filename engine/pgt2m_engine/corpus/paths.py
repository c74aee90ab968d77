"""Where the shared real data is and where derived data is cached (never inside the repo)."""

from __future__ import annotations

import os
import tarfile
from pathlib import Path

from .. import places
from ..errors import Pgt2mError

REPO_ROOT = Path(__file__).resolve().parents[3]
ARCHIVES = ("bandai-namco-bvh.tar.xz", "cmu-iclone-bvh.tar.xz")


def shared_data_dir() -> Path:
    """``$PGT2M_SHARED_DATA``, else ``../shared/data`` beside the repository."""
    env = os.environ.get("PGT2M_SHARED_DATA")
    return Path(env) if env else REPO_ROOT.parent / "shared" / "data"


def cache_dir() -> Path:
    """``$PGT2M_CACHE``, else the platform's user cache folder (:mod:`places`)."""
    return places.folder("cache")


def require_shared_data(data_dir: Path | None = None) -> Path:
    """The shared data folder, or a one-line error saying it is missing."""
    d = Path(data_dir) if data_dir else shared_data_dir()
    missing = [a for a in ARCHIVES if not (d / a).is_file()]
    if missing:
        raise Pgt2mError(f"{d}: shared data not found (missing {', '.join(missing)}); set PGT2M_SHARED_DATA or put ../shared/data beside the repository")
    return d


def unpacked_raw(data_dir: Path | None = None, cache: Path | None = None) -> Path:
    """Unpack the BVH archives into ``cache/raw`` once (a stamp per archive records its size
    and mtime, so a changed archive is unpacked again) and return that folder."""
    d = require_shared_data(data_dir)
    raw = (Path(cache) if cache else cache_dir()) / "raw"
    raw.mkdir(parents=True, exist_ok=True)
    for name in ARCHIVES:
        src = d / name
        stamp = raw / f".{name}.done"
        sig = f"{src.stat().st_size} {int(src.stat().st_mtime)}"
        if stamp.is_file() and stamp.read_text() == sig:
            continue
        with tarfile.open(src, "r:xz") as tar:
            tar.extractall(raw, filter="data")
        stamp.write_text(sig)
    return raw
