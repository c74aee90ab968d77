"""The shipped default pose memory in ``assets/`` and a retriever over it plus the user's poses."""

from __future__ import annotations

import os
from pathlib import Path

from ..assets import assets_dir, current_encoder_id, verify_file
from .overlay import read_user_poses, user_poses_path
from .retrieve import Retriever
from .store import PoseMemory, load_memory

MEMORY_ASSET = "pose_memory/memory.npz"


def load_default_memory() -> PoseMemory:
    """The shipped memory, checked against its sha256 in the manifest and the shipped encoder."""
    return load_memory(verify_file(MEMORY_ASSET), encoder_id=current_encoder_id())


def open_retriever(memory_path: str | os.PathLike | None = None, user_path: str | os.PathLike | None = None) -> Retriever:
    """A retriever over a memory (default: the shipped one) and the user's overlay (a damaged
    overlay is skipped with a warning)."""
    encoder_id = current_encoder_id()
    memory = load_default_memory() if memory_path is None else load_memory(memory_path, encoder_id=encoder_id)
    user = read_user_poses(Path(user_path) if user_path else user_poses_path(), encoder_id)
    return Retriever(memory, user)


def default_memory_path() -> Path:
    return assets_dir() / MEMORY_ASSET
