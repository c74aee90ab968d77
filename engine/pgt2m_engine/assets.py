"""Shipped binary assets (encoder, pose memory, weights) and their manifest, ``assets/manifest.json``.

The manifest records, per file under the assets folder, its sha256, size, the exact command that
made it, its source and licence (``files``), and which encoder ids are current (``encoders``).
Each producing script updates only its own entries, so scripts never clobber one another.
Everything computed from an encoder stores the encoder's id; loading it under another encoder is
refused by :func:`check_encoder_id`.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from pathlib import Path
from typing import Any, Iterator

from . import places
from .atomic import write_text
from .errors import Pgt2mError

MANIFEST_NAME = "manifest.json"
SECTIONS = ("files", "encoders")
MODEL_DIR = "model"  # the exported motion model's folder under assets/


def assets_dir() -> Path:
    """The assets folder: ``$PGT2M_ASSETS``, else the host's (the add-on's bundled ones), else
    ``assets/`` at the repository root (:mod:`places`)."""
    return places.folder("assets")


def read_manifest(root: Path | None = None) -> dict[str, dict[str, Any]]:
    """The manifest as ``{"files": {rel: entry}, "encoders": {role: entry}}``; raise if unreadable."""
    path = (root or assets_dir()) / MANIFEST_NAME
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise Pgt2mError(f"asset manifest not found: {path} (the pgt2m wheel carries no model: set PGT2M_ASSETS to a "
                         "model folder made by 'pgt2m export-model', or install from a checkout with 'make demo')") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise Pgt2mError(f"asset manifest {path} is unreadable: {exc}") from None
    if not isinstance(data, dict) or not all(isinstance(data.get(s, {}), dict) for s in SECTIONS):
        raise Pgt2mError(f"asset manifest {path} is malformed")
    return {s: data.get(s, {}) for s in SECTIONS}


def sha256_file(path: Path) -> str:
    """Hex sha256 of a file, read in 1 MiB chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def verify_file(rel: str, root: Path | None = None) -> Path:
    """Return the absolute path of asset ``rel`` after checking its size and sha256 against the manifest.

    Raises Pgt2mError if the entry or the file is missing or the file differs from what was recorded.
    """
    root = root or assets_dir()
    entry = read_manifest(root)["files"].get(rel)
    if entry is None:
        raise Pgt2mError(f"asset {rel} is not listed in {root / MANIFEST_NAME}")
    path = root / rel
    if not path.is_file():
        raise Pgt2mError(f"asset file missing: {path} (reinstall, or rerun: {entry.get('made_by', '?')})")
    # The size check is free and catches truncated copies before hashing.
    if path.stat().st_size != entry.get("bytes") or sha256_file(path) != entry.get("sha256"):
        raise Pgt2mError(f"asset file {path} does not match its sha256 in the manifest (corrupt or replaced)")
    return path


@contextlib.contextmanager
def _manifest_lock(root: Path) -> Iterator[None]:
    """Serialise read-modify-write of the manifest between processes (POSIX; locks the folder itself)."""
    try:
        import fcntl
    except ImportError:  # Windows: users' machines, which never write the manifest
        yield
        return
    root.mkdir(parents=True, exist_ok=True)
    fd = os.open(root, os.O_RDONLY)  # the manifest is replaced by rename, so lock something stable
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def update_manifest(section: str, key: str, entry: dict[str, Any], root: Path | None = None) -> None:
    """Set ``manifest[section][key] = entry``, keeping every other entry; the write is atomic."""
    if section not in SECTIONS:
        raise ValueError(f"unknown manifest section {section!r}")
    root = root or assets_dir()
    with _manifest_lock(root):
        path = root / MANIFEST_NAME
        manifest = read_manifest(root) if path.exists() else {s: {} for s in SECTIONS}
        manifest[section][key] = entry
        manifest[section] = dict(sorted(manifest[section].items()))  # stable diffs
        write_text(path, json.dumps(manifest, indent=2, ensure_ascii=False) + "\n")


def encoder_id_for(name: str, sha256: str) -> str:
    """An encoder id, ``name@<first 12 hex of the model file's sha256>``: changes with any new export."""
    return f"{name}@{sha256[:12]}"


def current_encoder_id(role: str = "text", root: Path | None = None) -> str:
    """The id of the encoder the manifest ships for ``role``."""
    entry = read_manifest(root)["encoders"].get(role)
    if entry is None:
        raise Pgt2mError(f"no {role} encoder listed in the asset manifest")
    return entry["id"]


def check_encoder_id(found: str, where: str, expected: str | None = None) -> None:
    """Refuse data made by another encoder.

    ``found`` is the id stored with the data, ``where`` names the data for the message (e.g. a path),
    ``expected`` defaults to the current text encoder's id.
    """
    expected = expected if expected is not None else current_encoder_id()
    if found != expected:
        raise Pgt2mError(
            f"{where} was computed with text encoder {found!r} but this install uses {expected!r}; rebuild it"
        )
