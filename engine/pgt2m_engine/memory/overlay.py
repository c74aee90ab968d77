"""The user's own guide poses: an overlay file beside (never inside) the shipped memory.

The add-on's "use current pose" and ``pgt2m memory add-images`` file a pose under a
sub-sentence here; retrieval puts each user pose into the cluster nearest its text. A damaged
overlay never stops the shipped memory from loading: it is skipped with a warning.
"""

from __future__ import annotations

import os
import warnings
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import places
from ..atomic import atomic_path
from ..errors import Pgt2mError
from ..limits import npz_arrays, npz_members
from .pose import POSE_DIM
from .store import PoseMemoryError

FORMAT_ID = "pgt2m-user-poses/1"
OVERLAY_KEYS = ("format", "encoder_id", "texts", "embeddings", "poses", "sources")


def user_poses_path() -> Path:
    """``$PGT2M_USER_POSES``, else ``user_poses.npz`` in the user folder (:mod:`places`)."""
    env = os.environ.get("PGT2M_USER_POSES")
    return Path(env) if env else places.folder("user") / "user_poses.npz"


@dataclass
class UserPoses:
    """``n`` user poses: texts, unit embeddings ``(n, d)``, poses ``(n, 132)``, sources."""

    encoder_id: str
    texts: list[str]
    embeddings: np.ndarray
    poses: np.ndarray
    sources: list[str]

    def __len__(self) -> int:
        return len(self.texts)


def read_user_poses(path: str | os.PathLike, encoder_id: str) -> UserPoses | None:
    """The overlay at ``path``; ``None`` (with a warning) if absent-but-damaged or made with
    another encoder; ``None`` silently if there is no file."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        # through the reader gate: a damaged or hostile file cannot inflate past the npz limits
        npz = npz_arrays(path, npz_members(path, OVERLAY_KEYS, "user poses file"))
        if str(npz["format"]) != FORMAT_ID:
            raise ValueError(f"format {str(npz['format'])!r}")
        if str(npz["encoder_id"]) != encoder_id:
            raise ValueError(f"made with encoder {str(npz['encoder_id'])!r}, not {encoder_id!r}")
        out = UserPoses(encoder_id, [str(t) for t in npz["texts"]], npz["embeddings"].astype(np.float32),
                        npz["poses"].astype(np.float32), [str(s) for s in npz["sources"]])
        n = len(out.texts)
        if out.poses.shape != (n, POSE_DIM) or out.embeddings.shape[0] != n or len(out.sources) != n:
            raise ValueError("arrays of inconsistent shapes")
        if not np.all(np.isfinite(out.poses)):
            raise ValueError("poses contain NaN")
        return out
    except (Pgt2mError, OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError, zlib.error, NotImplementedError,
            RuntimeError) as exc:
        warnings.warn(f"{path}: user poses skipped ({exc})", stacklevel=2)
        return None


def add_user_pose(path: str | os.PathLike, text: str, embedding: np.ndarray, pose: np.ndarray, source: str, encoder_id: str) -> int:
    """File ``pose (132,)`` under ``text`` (with its unit ``embedding (d,)``); returns its index.

    A damaged existing overlay is not overwritten: that raises, so nothing of the user's is lost.
    """
    pose = np.asarray(pose, dtype=np.float32)
    if pose.shape != (POSE_DIM,) or not np.all(np.isfinite(pose)):
        raise PoseMemoryError(f"a pose must be {POSE_DIM} finite numbers, got shape {pose.shape}")
    path = Path(path)
    if path.is_file():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            current = read_user_poses(path, encoder_id)
        if current is None:
            raise PoseMemoryError(f"{path}: existing user poses are damaged or from another encoder; move the file away first")
    else:
        current = UserPoses(encoder_id, [], np.zeros((0, len(embedding)), np.float32), np.zeros((0, POSE_DIM), np.float32), [])
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(
                fh, format=np.array(FORMAT_ID), encoder_id=np.array(encoder_id),
                texts=np.array(current.texts + [text], dtype=str),
                embeddings=np.concatenate([current.embeddings, np.asarray(embedding, np.float32)[None]]),
                poses=np.concatenate([current.poses, pose[None]]), sources=np.array(current.sources + [source], dtype=str),
            )
    return len(current)
