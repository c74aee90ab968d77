"""The pose memory file: one versioned ``.npz`` (format ``pgt2m-pose-memory/2``).

Keys are sub-sentence embeddings grouped into k clusters; values are guide poses, ``m_p`` per
key text, so a cluster holds ``m_t x m_p`` poses (paper eq. 4). Arrays:

=================  ==================  ===================================================
``format``         str                 ``pgt2m-pose-memory/2``
``encoder_id``     str                 the text encoder every embedding here came from
``config``         str (JSON)          builder settings (k, m_t, m_p, seed, corpus, ...)
``centres``        f32 (k, d_t)        unit cluster centres
``key_emb``        f16 (N_t, d_t)      key sub-sentence embeddings
``key_text``       str (N_t,)          their texts
``key_cluster``    i32 (N_t,)          cluster of each key
``poses``          f16 (N_p, 132)      pose values (:mod:`pose`)
``pose_key``       i32 (N_p,)          key text each pose belongs to
``pose_source``    str (N_p,)          provenance, e.g. ``bandai/...@frame`` or ``image:...``
``pose_clip``      str (N_p,)          source clip id (``""`` if none), for training exclusion
``pose_phase``     f16 (N_p,)          where in its sub-action the pose was taken (0..1)
``cluster_seconds`` f32 (k,)           typical duration of a cluster's sub-actions (s)
``pose_height``    f16 (N_p,)          optional: root height (m) at the pose's source frame
=================  ==================  ===================================================

``pose_phase`` places a guide pose inside its sub-action's frames at generation, and
``cluster_seconds`` divides a clip among its sub-actions where no action statistics (the
durations per performance, :mod:`.action_stats`) came with the model.
``pose_height`` (NaN, or absent in memories built before it, where unknown) places a guide pose
at the height it was taken at: a crouch is a crouch, not a stoop over straight legs.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..assets import check_encoder_id
from ..atomic import atomic_path
from ..errors import Pgt2mError
from .pose import POSE_DIM

FORMAT_ID = "pgt2m-pose-memory/2"
MAX_POSE_HEIGHT = 100.0  # m: any real root height, and far inside float16's range
OLD_FORMAT_ID = "pgt2m-pose-memory/1"


class PoseMemoryError(Pgt2mError, ValueError):
    """A pose memory (or user overlay) that is malformed or does not fit."""


@dataclass
class PoseMemory:
    """Pose memory arrays (see the module doc for shapes); cluster -> poses is derived."""

    encoder_id: str
    centres: np.ndarray
    key_emb: np.ndarray
    key_text: np.ndarray
    key_cluster: np.ndarray
    poses: np.ndarray
    pose_key: np.ndarray
    pose_source: np.ndarray
    pose_clip: np.ndarray
    pose_phase: np.ndarray
    cluster_seconds: np.ndarray
    pose_height: np.ndarray | None = None
    config: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.validate("pose memory")
        cluster_of_pose = self.key_cluster[self.pose_key]
        order = np.argsort(cluster_of_pose, kind="stable")
        counts = np.bincount(cluster_of_pose, minlength=self.k)
        self._cluster_poses = np.split(order, np.cumsum(counts)[:-1])

    @property
    def k(self) -> int:
        return int(self.centres.shape[0])

    def cluster_poses(self, cluster: int) -> np.ndarray:
        """Indices of all poses of a cluster (the ``m_t x m_p`` pool)."""
        return self._cluster_poses[cluster]

    def validate(self, where: str) -> None:
        k, d = self.centres.shape if self.centres.ndim == 2 else (0, 0)
        checks = [
            (self.centres.ndim == 2 and k > 0, f"'centres' must be (k, d), got {self.centres.shape}"),
            (self.key_emb.ndim == 2 and self.key_emb.shape[1] == d, f"'key_emb' must be (N_t, {d}), got {self.key_emb.shape}"),
            (self.key_text.shape == self.key_emb.shape[:1], "'key_text' must have one text per key"),
            (self.key_cluster.shape == self.key_emb.shape[:1], "'key_cluster' must have one cluster per key"),
            (self.poses.ndim == 2 and self.poses.shape[1] == POSE_DIM, f"'poses' must be (N_p, {POSE_DIM}), got {self.poses.shape}"),
            (self.pose_key.shape == self.poses.shape[:1], "'pose_key' must have one key per pose"),
            (self.pose_source.shape == self.poses.shape[:1] and self.pose_clip.shape == self.poses.shape[:1], "provenance must have one entry per pose"),
            (self.pose_phase.shape == self.poses.shape[:1], "'pose_phase' must have one entry per pose"),
            (self.cluster_seconds.shape == (k,), f"'cluster_seconds' must be ({k},), got {self.cluster_seconds.shape}"),
        ]
        if self.pose_height is not None:
            checks.append((self.pose_height.shape == self.poses.shape[:1], "'pose_height' must have one entry per pose"))
        for ok, msg in checks:
            if not ok:
                raise PoseMemoryError(f"{where}: {msg}")
        heights = None if self.pose_height is None else self.pose_height.astype(np.float32)
        if heights is not None and not (np.isnan(heights) | (np.abs(heights) <= MAX_POSE_HEIGHT)).all():
            raise PoseMemoryError(f"{where}: 'pose_height' must be heights within ±{MAX_POSE_HEIGHT:g} m "
                                  "(NaN marks an unknown one)")
        if len(self.key_cluster) and (self.key_cluster.min() < 0 or self.key_cluster.max() >= k):
            raise PoseMemoryError(f"{where}: 'key_cluster' has ids outside 0..{k - 1}")
        if len(self.pose_key) and (self.pose_key.min() < 0 or self.pose_key.max() >= len(self.key_text)):
            raise PoseMemoryError(f"{where}: 'pose_key' points outside the keys")
        empty = np.setdiff1d(np.arange(k), self.key_cluster[self.pose_key])
        if len(empty):
            raise PoseMemoryError(f"{where}: {len(empty)} empty cluster(s), e.g. {int(empty[0])}: every cluster needs poses")
        if not np.all(np.isfinite(self.poses.astype(np.float32))):
            raise PoseMemoryError(f"{where}: 'poses' contain NaN or infinite values")
        phase = self.pose_phase.astype(np.float32)
        if not np.all((phase >= 0) & (phase <= 1)):
            raise PoseMemoryError(f"{where}: 'pose_phase' must lie in 0..1")
        secs = self.cluster_seconds.astype(np.float32)
        if not np.all(np.isfinite(secs) & (secs > 0)):
            raise PoseMemoryError(f"{where}: 'cluster_seconds' must be positive")


def save_memory(memory: PoseMemory, path: str | os.PathLike) -> Path:
    """Write atomically; returns the path."""
    path = Path(path)
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(
                fh,
                format=np.array(FORMAT_ID),
                encoder_id=np.array(memory.encoder_id),
                config=np.array(json.dumps(memory.config)),
                centres=memory.centres.astype(np.float32),
                key_emb=memory.key_emb.astype(np.float16),
                key_text=np.asarray(memory.key_text, dtype=str),
                key_cluster=memory.key_cluster.astype(np.int32),
                poses=memory.poses.astype(np.float16),
                pose_key=memory.pose_key.astype(np.int32),
                pose_source=np.asarray(memory.pose_source, dtype=str),
                pose_clip=np.asarray(memory.pose_clip, dtype=str),
                pose_phase=memory.pose_phase.astype(np.float16),
                cluster_seconds=memory.cluster_seconds.astype(np.float32),
                **({} if memory.pose_height is None else {"pose_height": memory.pose_height.astype(np.float16)}),
            )
    return path


_KEYS = ("format", "encoder_id", "config", "centres", "key_emb", "key_text", "key_cluster", "poses", "pose_key", "pose_source", "pose_clip",
         "pose_phase", "cluster_seconds")
_OPTIONAL_KEYS = ("pose_height",)


def load_memory(path: str | os.PathLike, encoder_id: str | None = None) -> PoseMemory:
    """Read and check a memory file; refuse one made with another encoder than ``encoder_id``."""
    where = str(path)
    if not Path(path).is_file():
        raise PoseMemoryError(f"{where}: no such pose memory file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            missing = [k for k in _KEYS if k not in npz.files]
            if missing and "format" in npz.files and str(npz["format"]) == OLD_FORMAT_ID:
                raise PoseMemoryError(f"{where}: an old pose memory ({OLD_FORMAT_ID}: no pose phases or durations); "
                                      "rebuild it with 'pgt2m memory build'")
            if missing:
                raise PoseMemoryError(f"{where}: not a pose memory (missing {missing})")
            data = {k: npz[k] for k in _KEYS + _OPTIONAL_KEYS if k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, zlib.error, NotImplementedError, RuntimeError) as exc:
        if isinstance(exc, PoseMemoryError):
            raise
        raise PoseMemoryError(f"{where}: corrupted, truncated or not a pose memory .npz ({exc.__class__.__name__})") from None
    if str(data["format"]) != FORMAT_ID:
        raise PoseMemoryError(f"{where}: format {str(data['format'])!r}, expected {FORMAT_ID!r}")
    if encoder_id is not None:
        check_encoder_id(str(data["encoder_id"]), f"pose memory {where}", encoder_id)
    try:
        config = json.loads(str(data["config"]))
        if not isinstance(config, dict):
            raise ValueError("'config' is not a JSON object")
        return _memory_from_arrays(data, config)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, PoseMemoryError):
            raise
        raise PoseMemoryError(f"{where}: a key has the wrong type or value ({exc})") from None


def _memory_from_arrays(data: dict[str, np.ndarray], config: dict) -> PoseMemory:
    return PoseMemory(
        encoder_id=str(data["encoder_id"]),
        centres=data["centres"].astype(np.float32),
        key_emb=data["key_emb"],
        key_text=data["key_text"],
        key_cluster=data["key_cluster"].astype(np.int64),
        poses=data["poses"],
        pose_key=data["pose_key"].astype(np.int64),
        pose_source=data["pose_source"],
        pose_clip=data["pose_clip"],
        pose_phase=data["pose_phase"],
        cluster_seconds=data["cluster_seconds"].astype(np.float32),
        pose_height=data["pose_height"].astype(np.float32) if "pose_height" in data else None,
        config=config,
    )
