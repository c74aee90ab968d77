"""``pgt2m memory build``: the pose memory from the corpus's training split (paper sec. 3.3).

Every training caption is split into sub-sentences; each sub-sentence is tied to the frame span
of its sub-action (multi-action samples record one span per sub-action; a multi-action caption
that splits into a different number of parts than the sample has sub-actions is left out, since
its texts cannot be tied to frames). Unique sub-sentences are embedded and clustered with k-means; per cluster ``m_t`` texts
are kept at random and ``m_p`` poses drawn per text from a :class:`PoseSource`.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from ..motion.clip import GENERATED_FPS
from ..corpus.build import Corpus
from tqdm import tqdm
from ..text.encoder import TextEncoder
from ..text.split import split_prompts
from .sources import DatasetKeyframes, Occurrence, PoseSource
from .store import PoseMemory


@dataclass(frozen=True)
class MemoryConfig:
    """Builder settings. The paper used k=2048, m_t=16, m_p=12 on HumanML3D's ~44k captions.
    Our training split has 1,654 unique sub-sentences (25 Bandai actions and ~30 CMU ones in
    many phrasings and 19 styles): k=128 gives clusters of 2-37 texts (median 12) that keep
    an action and mostly a style together; m_t=16 keeps nearly every text of a cluster and
    m_p=12 as in the paper, 17,580 poses in all."""

    k: int = 128
    m_t: int = 16
    m_p: int = 12
    seed: int = 0
    split: str = "train"


def collect_sub_sentences(corpus: Corpus, split: str) -> dict[str, list[Occurrence]]:
    """Unique sub-sentence text -> where it occurs, over all captions of ``split``."""
    samples = [(i, s) for i, s in enumerate(corpus.samples) if s["split"] == split]
    captions = [(i, c) for i, s in samples for c in s["captions"]]
    parts = split_prompts([c for _, c in captions])
    out: dict[str, list[Occurrence]] = {}
    for (i, _), subs in zip(captions, parts):
        spans = [sa["span"] for sa in corpus.samples[i]["sub_actions"]]
        for k, sub in enumerate(subs):
            if len(spans) == 1:  # a single-action clip: every sub-sentence describes all of it
                a, b = spans[0]
            elif len(subs) == len(spans):
                a, b = spans[k]
            else:  # cannot tell which part of a chained sample this text describes
                continue
            out.setdefault(sub.text, []).append(Occurrence(i, a, b))
    return out


def build_memory(corpus: Corpus, encoder: TextEncoder, config: MemoryConfig = MemoryConfig(), source: PoseSource | None = None) -> tuple[PoseMemory, dict]:
    """Build the memory; returns it and build stats."""
    from sklearn.cluster import KMeans  # build-time only (the 'train' extra)

    t0 = time.monotonic()
    rng = np.random.default_rng(config.seed)
    occ = collect_sub_sentences(corpus, config.split)
    texts = sorted(occ)
    chunks = range(0, len(texts), 256)
    emb = np.concatenate([encoder.encode(texts[i : i + 256]) for i in tqdm(chunks, desc="embedding sub-sentences", disable=None)])
    k = min(config.k, len(texts))
    km = KMeans(n_clusters=k, n_init=4, random_state=config.seed).fit(emb)
    centres = km.cluster_centers_ / np.linalg.norm(km.cluster_centers_, axis=1, keepdims=True)
    labels = km.labels_
    source = source or DatasetKeyframes(corpus)
    key_idx, poses, pose_key, prov, clips, phases, heights = [], [], [], [], [], [], []
    for c in tqdm(range(k), total=k, desc="drawing poses", disable=None):
        members = np.flatnonzero(labels == c)
        chosen = rng.choice(members, size=min(config.m_t, len(members)), replace=False)
        for t in chosen:
            values = source.poses_for(texts[t], occ[texts[t]], config.m_p, rng)
            if not values:
                continue
            key_idx.append(t)
            for v in values:
                poses.append(v.pose)
                pose_key.append(len(key_idx) - 1)
                prov.append(v.provenance)
                clips.append(v.clip)
                phases.append(v.phase)
                heights.append(v.height)
    key_idx = np.array(key_idx)
    memory = PoseMemory(
        encoder_id=encoder.encoder_id,
        centres=centres.astype(np.float32),
        key_emb=emb[key_idx],
        key_text=np.array([texts[i] for i in key_idx]),
        key_cluster=labels[key_idx].astype(np.int64),
        poses=np.array(poses, dtype=np.float32),
        pose_key=np.array(pose_key, dtype=np.int64),
        pose_source=np.array(prov),
        pose_clip=np.array(clips),
        pose_phase=np.array(phases, dtype=np.float32),
        pose_height=np.array(heights, dtype=np.float32),
        cluster_seconds=cluster_seconds(labels, [occ[t] for t in texts], k),
        config={**asdict(config), "k": k, "corpus": str(corpus.folder), "pose_source": type(source).__name__},
    )
    sizes = np.bincount(labels, minlength=k)
    stats = {
        "unique_sub_sentences": len(texts),
        "occurrences": sum(len(v) for v in occ.values()),
        "k": k,
        "texts": len(key_idx),
        "poses": len(poses),
        "cluster_size_min_median_max": [int(sizes.min()), int(np.median(sizes)), int(sizes.max())],
        "build_seconds": round(time.monotonic() - t0, 1),
    }
    return memory, stats


def cluster_seconds(labels: np.ndarray, occurrences: list[list[Occurrence]], k: int, fps: float = GENERATED_FPS) -> np.ndarray:
    """The duration model: median length (s) ``(k,)`` of the sub-action spans each cluster's texts
    were said over. A whole single-action clip counts once per text, as a chained segment does."""
    lengths: list[list[float]] = [[] for _ in range(k)]
    for c, occ in zip(labels, occurrences):
        lengths[c].extend((o.stop - o.start) / fps for o in occ)
    return np.array([np.median(x) for x in lengths], dtype=np.float32)
