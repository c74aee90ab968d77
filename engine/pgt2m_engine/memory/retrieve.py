"""Retrieval from the pose memory (paper section 3.4): nearest cluster, then a pose drawn from
the whole cluster pool (``m_t x m_p`` poses, plus the user's own poses for that cluster).

Draws use a seeded generator, so the same prompt and seed give the same guides. Unlike the
paper's uniform draw, poses are weighted towards the cluster's key texts closest to the query
(softmax of cosine / ``TEMPERATURE``): sentence embeddings cluster strongly by style words, so a
cluster can hold "waves the left hand" next to "waves the right hand", and a uniform draw would
often guide the wrong arm. Variety within near-equal texts is kept. The cosine alone still gives
"raises the left hand" a third of the draws for "raises the right hand" (:mod:`..text.sides`),
so when the query names a side, poses filed under the other side are left out. A user's pick
(a pose id) overrides the draw. For training, poses taken from the sample's own source clip can
be excluded, so the model learns to use a guide as a prior for the action rather than to copy
the exact target pose (which it could not get at generation time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..text.sides import SIDES, side_named
from .overlay import UserPoses
from .store import PoseMemory, PoseMemoryError


@dataclass(frozen=True)
class Guide:
    """One retrieved guide pose.

    ``pose_id``: index into the memory's poses, or ``len(memory.poses) + i`` for user pose ``i``.
    ``source``: ``"memory"`` or ``"user"`` (the clip file's ``guides`` entry, docs/clip-format.md); ``provenance``:
    where the pose came from (clip and frame, image, user); ``text``: the key text it was filed
    under; ``similarity``: cosine of the query to the cluster centre.
    """

    cluster: int
    pose_id: int
    source: str
    provenance: str
    text: str
    similarity: float
    pose: np.ndarray

    def as_record(self) -> dict:
        """The clip file's ``guides`` entry."""
        return {"cluster": self.cluster, "pose": self.pose_id, "source": self.source, "provenance": self.provenance}


TEMPERATURE = 0.01  # 'left hand' vs 'right hand' differ by ~0.02 in cosine


class Retriever:
    """Queries a :class:`PoseMemory` (and optionally a user overlay) with text embeddings."""

    def __init__(self, memory: PoseMemory, user: UserPoses | None = None):
        self.memory = memory
        self.user = user
        n_mem = len(memory.poses)
        self._user_cluster = self.nearest_clusters(user.embeddings)[0][:, 0] if user is not None and len(user) else np.zeros(0, int)
        self._pools = [
            np.concatenate([memory.cluster_poses(c), n_mem + np.flatnonzero(self._user_cluster == c)]).astype(np.int64)
            for c in range(memory.k)
        ]
        key_emb = memory.key_emb[memory.pose_key].astype(np.float32)
        self._pose_key_emb = key_emb if user is None or not len(user) else np.concatenate([key_emb, user.embeddings])
        # the side each pose's text names ("" for none), to keep a query's side (see _same_side)
        key_side = np.array([side_named(str(t)) or "" for t in memory.key_text], dtype="U5")
        user_side = np.array([side_named(t) or "" for t in user.texts] if user is not None else [], dtype="U5")
        self._pose_side = np.concatenate([key_side[memory.pose_key], user_side])

    def nearest_clusters(self, embeddings: np.ndarray, top: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Cluster ids and cosine similarities ``(n, top)`` for unit embeddings ``(n, d)``."""
        emb = np.atleast_2d(np.asarray(embeddings, dtype=np.float32))
        if emb.shape[1] != self.memory.centres.shape[1]:
            raise PoseMemoryError(f"query embeddings have {emb.shape[1]} dims, the memory {self.memory.centres.shape[1]}")
        sims = emb @ self.memory.centres.T
        ids = np.argsort(-sims, axis=1)[:, :top]
        return ids, np.take_along_axis(sims, ids, axis=1)

    def guide(self, pose_id: int, cluster: int | None = None, similarity: float = 1.0) -> Guide:
        """The guide for a pose id (a user's pick)."""
        n_mem = len(self.memory.poses)
        if pose_id < 0:
            raise PoseMemoryError(f"pose id {pose_id} is negative")
        if pose_id < n_mem:
            key = int(self.memory.pose_key[pose_id])
            return Guide(
                cluster=int(self.memory.key_cluster[key]) if cluster is None else cluster, pose_id=int(pose_id),
                source="memory", provenance=str(self.memory.pose_source[pose_id]), text=str(self.memory.key_text[key]),
                similarity=similarity, pose=self.memory.poses[pose_id].astype(np.float32),
            )
        i = pose_id - n_mem
        if self.user is None or not 0 <= i < len(self.user):
            raise PoseMemoryError(f"pose id {pose_id} is not in the memory ({n_mem} poses) or the user's poses")
        return Guide(
            cluster=int(self._user_cluster[i]) if cluster is None else cluster, pose_id=int(pose_id),
            source="image" if self.user.sources[i].startswith("image:") else "user",
            provenance=self.user.sources[i], text=self.user.texts[i], similarity=similarity, pose=self.user.poses[i],
        )

    def phase(self, pose_id: int) -> float:
        """Where in its sub-action a pose was taken (0..1); a user's pose sits at the middle."""
        return float(self.memory.pose_phase[pose_id]) if 0 <= pose_id < len(self.memory.poses) else 0.5

    def height(self, pose_id: int) -> float:
        """The root height (m) a pose was taken at; NaN where unknown (a user's pose, an older memory)."""
        heights = self.memory.pose_height
        return float(heights[pose_id]) if heights is not None and 0 <= pose_id < len(heights) else float("nan")

    def draw(
        self, embeddings: np.ndarray, rng: np.random.Generator, exclude_clips: set[str] | None = None, fixed: bool = False,
        texts: list[str] | None = None,
    ) -> list[Guide]:
        """One guide per query embedding ``(n, d)``: a random pose of its nearest cluster.

        ``exclude_clips``: poses from these source clips are skipped (falling back to the next
        nearest cluster if none is left). ``fixed``: always the cluster's first pose (of the
        text's side; the paper's "no random selection" ablation). ``texts``: the queries' texts,
        whose sides (left, right) the poses must not contradict.
        """
        queries = np.atleast_2d(np.asarray(embeddings, dtype=np.float32))
        ids, sims = self.nearest_clusters(queries, top=min(4, self.memory.k))
        out = []
        for emb, row, srow, text in zip(queries, ids, sims, texts or [""] * len(queries), strict=True):
            for c, s in zip(row, srow):
                pool = self._same_side(self._pools[c], text)
                if exclude_clips:
                    pool = pool[~np.isin(self._clip_of(pool), list(exclude_clips))]
                if len(pool):
                    pid = int(pool[0] if fixed else rng.choice(pool, p=self._weights(pool, emb)))
                    out.append(self.guide(pid, int(c), float(s)))
                    break
            else:
                c = int(row[0])
                out.append(self.guide(int(self._pools[c][0]), c, float(srow[0])))
        return out

    def candidates(self, embedding: np.ndarray, rng: np.random.Generator, top_clusters: int = 3, per_cluster: int = 6,
                   text: str = "") -> list[list[Guide]]:
        """For the add-on: the ``top_clusters`` best clusters, ``per_cluster`` distinct poses each
        (none filed under the other side than ``text`` names, where the cluster has others)."""
        ids, sims = self.nearest_clusters(embedding, top=min(top_clusters, self.memory.k))
        out = []
        for c, s in zip(ids[0], sims[0]):
            pool = self._same_side(self._pools[c], text)
            pick = rng.choice(pool, size=min(per_cluster, len(pool)), replace=False, p=self._weights(pool, np.ravel(embedding)))
            out.append([self.guide(int(p), int(c), float(s)) for p in pick])
        return out

    def _same_side(self, pool: np.ndarray, text: str) -> np.ndarray:
        """``pool`` without the poses filed under the other side than ``text`` names, unless that
        leaves none."""
        side = side_named(text)
        if side is None:
            return pool
        keep = pool[self._pose_side[pool] != SIDES[1 - SIDES.index(side)]]
        return keep if len(keep) else pool

    def _weights(self, pool: np.ndarray, query: np.ndarray) -> np.ndarray:
        """Draw probabilities over ``pool`` favouring key texts close to ``query (d,)``."""
        logits = (self._pose_key_emb[pool] @ query) / TEMPERATURE
        w = np.exp(logits - logits.max())
        return w / w.sum()

    def _clip_of(self, pool: np.ndarray) -> np.ndarray:
        n_mem = len(self.memory.poses)
        clips = np.full(len(pool), "", dtype=object)
        mem = pool < n_mem
        clips[mem] = self.memory.pose_clip[pool[mem]]
        return clips.astype(str)
