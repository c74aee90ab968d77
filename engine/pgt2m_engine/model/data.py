"""Training batches: normalised motion features, caption embeddings and retrieved guide poses.

Preparation (features of every sample, embeddings of every caption and sub-sentence) is cached
next to the corpus, keyed by the corpus build, the encoder and the pose memory, since it takes
minutes. Guides are drawn afresh for every batch (the paper's random selection), excluding
poses from the sample's own source clips.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..corpus.build import Corpus
from ..features import encode
from ..memory.retrieve import Retriever
from ..progress import progress
from ..text.encoder import TextEncoder
from ..text.split import split_prompts
from ..guide_slots import interleave_guides


CLIP_SIGMA = 12.0


def normalise(features: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``(..., 140)`` raw features -> standardised, clipped at ``CLIP_SIGMA``: a few glitch frames
    (heading flips of a lying body, retarget spikes) sit hundreds of stds out, and clipping keeps
    them from dominating the squared loss."""
    return np.clip((features - mean) / std, -CLIP_SIGMA, CLIP_SIGMA)


@dataclass
class TrainSet:
    """One split, ready for batching. ``features[i] (F_i, 140)`` normalised; ``captions[i]``:
    caption ids of sample ``i``; ``caption_subs[c]``: sub-sentence ids of caption ``c``."""

    features: list[np.ndarray]
    captions: list[list[int]]
    caption_emb: np.ndarray
    caption_subs: list[list[int]]
    sub_emb: np.ndarray
    clips: list[set[str]]


def prepare(corpus: Corpus, split: str, encoder: TextEncoder, memory_sha: str, mean: np.ndarray, std: np.ndarray) -> TrainSet:
    """Build (or load from the cache) the :class:`TrainSet` of ``split``."""
    build = (corpus.folder / "build.json").read_bytes()
    key = hashlib.sha1(build + encoder.encoder_id.encode() + memory_sha.encode() + split.encode()).hexdigest()[:12]
    cache = corpus.folder / f"train-{split}-{key}.npz"
    samples = [s for s in corpus.samples if s["split"] == split]
    if cache.is_file():
        with np.load(cache, allow_pickle=False) as z:
            flat, offsets = z["features"], z["offsets"]
            meta = json.loads(str(z["meta"]))
            cap_emb, sub_emb = z["caption_emb"], z["sub_emb"]
    else:
        feats = [encode(corpus.materialize(s)) for s in progress(samples, len(samples), f"features ({split})")]
        flat = np.concatenate(feats)
        offsets = np.concatenate([[0], np.cumsum([len(f) for f in feats])])
        texts = sorted({c for s in samples for c in s["captions"]})
        tid = {t: i for i, t in enumerate(texts)}
        subs = split_prompts(texts)
        sub_texts = sorted({x.text for parts in subs for x in parts})
        sid = {t: i for i, t in enumerate(sub_texts)}
        cap_emb = _embed(encoder, texts, "caption embeddings")
        sub_emb = _embed(encoder, sub_texts, "sub-sentence embeddings")
        meta = {
            "captions": [[tid[c] for c in s["captions"]] for s in samples],
            "caption_subs": [[sid[x.text] for x in parts] for parts in subs],
        }
        with atomic_path(cache, suffix=".npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, features=flat, offsets=offsets, meta=np.array(json.dumps(meta)), caption_emb=cap_emb, sub_emb=sub_emb)
    flat = normalise(flat, mean, std)
    return TrainSet(
        features=[flat[offsets[i] : offsets[i + 1]].astype(np.float32) for i in range(len(samples))],
        captions=meta["captions"], caption_emb=cap_emb.astype(np.float32), caption_subs=meta["caption_subs"],
        sub_emb=sub_emb.astype(np.float32), clips=[{seg["clip"] for seg in s["segments"]} for s in samples],
    )


def _embed(encoder: TextEncoder, texts: list[str], label: str) -> np.ndarray:
    chunks = range(0, len(texts), 256)
    return np.concatenate([encoder.encode(texts[i : i + 256]) for i in progress(chunks, len(chunks), label)])


@dataclass
class Batch:
    """``x0 (B, N, 140)``, ``pad (B, N)`` True on padding, ``text (B, 384)``, ``poses (B, S, 132)``."""

    x0: np.ndarray
    pad: np.ndarray
    text: np.ndarray
    poses: np.ndarray


def make_batch(
    data: TrainSet, idx: np.ndarray, rng: np.random.Generator, retriever: Retriever | None, *, max_frames: int,
    slots: int, split_text: bool = True, random_selection: bool = True, exclude_own: bool = True,
) -> Batch:
    """Crop, pad and condition samples ``idx``; ``retriever`` None gives zero guides (no-pose)."""
    crops = []
    for i in idx:
        f = data.features[i]
        start = int(rng.integers(0, len(f) - max_frames + 1)) if len(f) > max_frames else 0
        crops.append(f[start : start + max_frames])
    n = max(len(c) for c in crops)
    x0 = np.zeros((len(idx), n, crops[0].shape[1]), np.float32)
    pad = np.ones((len(idx), n), bool)
    for b, c in enumerate(crops):
        x0[b, : len(c)] = c
        pad[b, : len(c)] = False
    caps = [data.captions[i][int(rng.integers(len(data.captions[i])))] for i in idx]
    text = data.caption_emb[caps]
    poses = np.zeros((len(idx), slots, 132), np.float32)
    if retriever is not None:
        for b, (i, c) in enumerate(zip(idx, caps)):
            queries = data.sub_emb[data.caption_subs[c]] if split_text and data.caption_subs[c] else text[b : b + 1]
            guides = retriever.draw(queries, rng, exclude_clips=data.clips[i] if exclude_own else None, fixed=not random_selection)
            poses[b] = [guides[k].pose for k in interleave_guides(len(guides), slots)]
    return Batch(x0, pad, text, poses)
