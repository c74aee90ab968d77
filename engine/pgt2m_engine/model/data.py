"""Training batches: normalised motion features, caption embeddings and retrieved guide poses.

Preparation (features of every sample, embeddings of every caption and sub-sentence) is cached
next to the corpus, keyed by the corpus build, the encoder and the pose memory, since it takes
minutes. The features are a plain ``.npy`` file that training memory-maps and normalises crop by
crop, so each process (and DataLoader worker) holds only the pages it reads, not a copy of the
corpus. Guides are drawn afresh for every batch (the paper's random selection), excluding poses
from the sample's own source clips.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..corpus.build import Corpus
from ..errors import Pgt2mError
from ..motion.features import ROTATION_FEATURES, encode
from ..memory.retrieve import Retriever
from tqdm import tqdm
from ..text.encoder import TextEncoder
from ..text.split import split_prompts
from ..control.spans import frame_weights, layout_spans


CLIP_SIGMA = 12.0
PREPARE_VERSION = b"3"  # bump when the cached arrays change (3: features in their own .npy)


def normalise(features: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``(..., 140)`` raw features -> standardised, clipped at ``CLIP_SIGMA``: a few glitch frames
    (heading flips of a lying body, retarget spikes) sit hundreds of stds out, and clipping keeps
    them from dominating the squared loss."""
    return np.clip((features - mean) / std, -CLIP_SIGMA, CLIP_SIGMA)


class Features:
    """The normalised features ``(F_i, 140)`` of each sample ``i``, read on demand from one
    (memory-mapped) ``flat (sum F_i, 140)`` raw array split at ``offsets``."""

    def __init__(self, flat: np.ndarray, offsets: np.ndarray, mean: np.ndarray, std: np.ndarray):
        self.flat, self.offsets, self.mean, self.std = flat, offsets, mean, std
        self.lengths = np.diff(offsets)

    def __len__(self) -> int:
        return len(self.lengths)

    def __getitem__(self, i: int) -> np.ndarray:
        return self.crop(i, 0, int(self.lengths[i]))

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    @property
    def dim(self) -> int:
        return self.flat.shape[1]

    def crop(self, i: int, start: int, stop: int) -> np.ndarray:
        """Frames ``start:stop`` of sample ``i``, normalised."""
        a = int(self.offsets[i])
        stop = min(stop, int(self.lengths[i]))
        return normalise(self.flat[a + start : a + stop], self.mean, self.std).astype(np.float32)


@dataclass
class TrainSet:
    """One split, ready for batching. ``features[i] (F_i, 140)`` normalised; ``captions[i]``:
    caption ids of sample ``i``; ``caption_subs[c]``: sub-sentence ids of caption ``c`` and
    ``caption_during[c]`` for each the sub-sentence it happens during (or None);
    ``spans[i]``: the frame spans of sample ``i``'s recorded sub-actions."""

    features: Features
    captions: list[list[int]]
    caption_emb: np.ndarray
    caption_subs: list[list[int]]
    caption_during: list[list[int | None]]
    sub_emb: np.ndarray
    clips: list[set[str]]
    spans: list[list[tuple[int, int]]]
    rotation_mean: np.ndarray  # (132,) what un-normalises a frame's rotations into a pose
    rotation_std: np.ndarray


def prepare(corpus: Corpus, split: str, encoder: TextEncoder, memory_sha: str, mean: np.ndarray, std: np.ndarray) -> TrainSet:
    """Build (or load from the cache) the :class:`TrainSet` of ``split``."""
    build = (corpus.folder / "build.json").read_bytes()
    key = hashlib.sha1(build + encoder.encoder_id.encode() + memory_sha.encode() + split.encode() + PREPARE_VERSION).hexdigest()[:12]
    cache = corpus.folder / f"train-{split}-{key}.npz"
    flat_path = cache.with_suffix(".features.npy")
    samples = [s for s in corpus.samples if s["split"] == split]
    if not samples:
        raise Pgt2mError(f"{corpus.folder}: the {split} split has no samples (too few clips: "
                         "splits are 80/10/10 by clip, so a library needs about ten or more)")
    if not (cache.is_file() and flat_path.is_file()):
        _write_cache(corpus, samples, encoder, cache, flat_path)
    with np.load(cache, allow_pickle=False) as z:
        offsets, meta = z["offsets"], json.loads(str(z["meta"]))
        cap_emb, sub_emb = z["caption_emb"], z["sub_emb"]
    return TrainSet(
        features=Features(np.load(flat_path, mmap_mode="r"), offsets, mean, std),
        captions=meta["captions"], caption_emb=cap_emb.astype(np.float32), caption_subs=meta["caption_subs"],
        caption_during=meta["caption_during"], sub_emb=sub_emb.astype(np.float32),
        clips=[{seg["clip"] for seg in s["segments"]} for s in samples],
        spans=[[tuple(sa["span"]) for sa in s["sub_actions"]] for s in samples],
        rotation_mean=mean[ROTATION_FEATURES].astype(np.float32), rotation_std=std[ROTATION_FEATURES].astype(np.float32),
    )


def has_split(corpus: Corpus, split: str) -> bool:
    """Whether ``split`` has any sample (a small library's val split can be empty)."""
    return any(s["split"] == split for s in corpus.samples)


def _write_cache(corpus: Corpus, samples: list[dict], encoder: TextEncoder, cache: Path, flat_path: Path) -> None:
    """Features, caption and sub-sentence embeddings of ``samples`` (the slow part: minutes)."""
    feats = [encode(corpus.materialize(s)) for s in tqdm(samples, total=len(samples), desc="features", disable=None)]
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
        "caption_during": [[x.simultaneous_with for x in parts] for parts in subs],
    }
    with atomic_path(flat_path, suffix=".npy") as tmp:
        np.save(tmp, np.concatenate(feats).astype(np.float32))
    with atomic_path(cache, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, offsets=offsets, meta=np.array(json.dumps(meta)), caption_emb=cap_emb, sub_emb=sub_emb)


def _embed(encoder: TextEncoder, texts: list[str], label: str) -> np.ndarray:
    chunks = range(0, len(texts), 256)
    return np.concatenate([encoder.encode(texts[i : i + 256]) for i in tqdm(chunks, total=len(chunks), desc=label, disable=None)])


@dataclass
class Batch:
    """``x0 (B, N, 140)``, ``pad (B, N)`` True on padding, ``text (B, 384)`` the caption,
    ``sub_text (B, S, 384)`` and ``poses (B, S, 132)`` per sub-action, ``frame_sub (B, N, S)``
    each frame's weights over the sub-actions."""

    x0: np.ndarray
    pad: np.ndarray
    text: np.ndarray
    sub_text: np.ndarray
    poses: np.ndarray
    frame_sub: np.ndarray


def caption_spans(recorded: list[tuple[int, int]], during: list[int | None], n_frames: int) -> list[tuple[int, int]]:
    """Frame spans of a caption's sub-sentences. The sequential ones take the sample's recorded
    sub-action spans in order when their counts agree; a single-action sample's sub-sentences all
    describe the whole clip; otherwise (a chained phrase that itself splits in two) the recorded
    span boundaries cannot be matched, and the frames are shared out evenly in order."""
    n_seq = sum(j is None for j in during)
    if len(recorded) == 1:
        return [recorded[0]] * len(during)
    if n_seq == len(recorded):
        seq = iter(recorded)
        spans = [next(seq) if j is None else None for j in during]
        return [s if s is not None else spans[_governor(during, i)] for i, s in enumerate(spans)]
    return layout_spans([1.0] * len(during), during, n_frames)


def _governor(during: list[int | None], i: int) -> int:
    j = during[i]
    while during[j] is not None:
        j = during[j]
    return j


def make_batch(
    data: TrainSet, idx: np.ndarray, rng: np.random.Generator, retriever: Retriever | None, *, max_frames: int,
    slots: int, split_text: bool = True, random_selection: bool = True, exclude_own: bool = True, own_pose: float = 0.0,
) -> Batch:
    """Crop, pad and condition samples ``idx``; ``retriever`` None gives zero guides (no-pose).
    ``split_text`` False conditions every frame on the whole caption (the no-split ablation).
    ``own_pose``: the share of sub-actions whose guide is a frame of their own span in the crop
    (as a picked pose is at generation), so the model learns to follow a pose, not only the text."""
    b_n = len(idx)
    lengths = data.features.lengths
    starts = []
    for i in idx:
        n = int(lengths[i])
        starts.append(int(rng.integers(0, n - max_frames + 1)) if n > max_frames else 0)
    n = max(min(int(lengths[i]), max_frames) for i in idx)
    x0 = np.zeros((b_n, n, data.features.dim), np.float32)
    pad = np.ones((b_n, n), bool)
    sub_text = np.zeros((b_n, slots, data.caption_emb.shape[1]), np.float32)
    poses = np.zeros((b_n, slots, 132), np.float32)
    frame_sub = np.zeros((b_n, n, slots), np.float32)
    caps = [data.captions[i][int(rng.integers(len(data.captions[i])))] for i in idx]
    text = data.caption_emb[caps]
    for b, (i, c, start) in enumerate(zip(idx, caps, starts)):
        length = int(lengths[i])
        crop = data.features.crop(i, start, start + max_frames)
        x0[b, : len(crop)] = crop
        pad[b, : len(crop)] = False
        subs, during = data.caption_subs[c], data.caption_during[c]
        if split_text and subs:
            queries = data.sub_emb[subs]
            spans = caption_spans(data.spans[i], during, length)
        else:
            queries, spans = text[b : b + 1], [(0, length)]
        k = min(len(queries), slots)
        sub_text[b, :k] = queries[:k]
        frame_sub[b, : len(crop)] = frame_weights([(a - start, z - start) for a, z in spans], len(crop), slots)
        if retriever is not None:
            guides = retriever.draw(queries[:k], rng, exclude_clips=data.clips[i] if exclude_own else None, fixed=not random_selection)
            poses[b, :k] = [g.pose for g in guides]
            for j, (a, z) in enumerate(spans[:k]):
                a, z = max(a - start, 0), min(z - start, len(crop))
                if z > a and rng.random() < own_pose:
                    poses[b, j] = crop[int(rng.integers(a, z)), ROTATION_FEATURES] * data.rotation_std + data.rotation_mean
    return Batch(x0, pad, text, sub_text, poses, frame_sub)
