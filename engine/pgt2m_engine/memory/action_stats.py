"""Action statistics: how far a sub-action turns the body and how long one performance of it
lasts, learned from the corpus.

Each training sub-sentence was said over frame spans, and the corpus knows what happened there.
A sub-action is read from the training sub-sentences nearest to it (within :data:`MARGIN` of the
best cosine, the phrasings of one action), pooling the spans they were said over:

- **Turns.** The denoiser learns *that* "turns left" turns, but not reliably how far: over a 5 s
  span it keeps turning, to 150-260 degrees, where every real clip of it turns about 90. If at
  least :data:`AGREE` of the pooled spans end within 45 degrees of one heading change, that is
  the sub-action's turn; if they disagree ("walks" is said of straight walks and of walks that
  turn) or are too few, the turn is left to the model. Sampling then steers each such
  sub-action's net heading change to it (``control.trajectory.steer_turns``).
- **Durations** (the duration model that lays a prompt's sub-actions out in time): the median
  length of one *performance* over the pooled spans. A kick clip kicks three times in 12 s and
  a turning clip turns round and back, so a span's length says little about one kick or one
  turn; :func:`performances` counts how often the body leaves its neutral pose for the action's
  peak. Moving on (a walk, a run) is one performance however long the span.

File ``pgt2m-action-stats/1`` (``.npz``): ``encoder_id``, ``text (N,)``, ``emb f16 (N, d)`` unit
embeddings of the training sub-sentences, and per span said over: ``occ_text i32 (M,)`` its
text, ``occ_turn f32 (M,)`` its net heading change (radians, counter-clockwise seen from above
positive), ``occ_seconds f32 (M,)`` its length per performance (s); optionally (files made since
corpus v2) ``clips (C,)`` the source clip ids, ``occ_clip i32 (M,)`` the span's clip and
``occ_lifted f16 (M,)`` how far (m) its capture stood above the floor (a platform, a bar), which
the coverage warning reports (:func:`backing`).
"""

from __future__ import annotations

import os
import zipfile
import zlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..assets import check_encoder_id
from ..atomic import atomic_path
from ..motion.clip_ops import facing_angle
from ..errors import Pgt2mError
from .coverage import LIFTED, UNKNOWN_BELOW, Backing

if TYPE_CHECKING:  # build time only: generation must not import the corpus builder
    from ..corpus.build import Corpus
    from ..text.encoder import TextEncoder

FORMAT_ID = "pgt2m-action-stats/1"
STATS_ASSET = "pose_memory/action_stats.npz"
MARGIN = 0.02  # texts this close to the best cosine are pooled (phrasings of one action)
AGREE = 0.8  # share of the pooled occurrences that must end within TOLERANCE of their median
TOLERANCE = np.pi / 4
MIN_OCCURRENCES = 4  # distinct spans: two clips and their mirrors
PEAK = 0.75  # a performance reaches this share of the span's farthest distance from neutral ...
REST = 0.40  # ... after falling below this share since the last one
MOVING_ON = 0.3  # m/s net ground speed: the span goes somewhere, one performance


class ActionStatsError(Pgt2mError, ValueError):
    """An action statistics file that is missing, malformed or made with another text encoder."""


@dataclass(frozen=True)
class ActionStats:
    """Training sub-sentences and what their spans did (see the module doc)."""

    encoder_id: str
    text: np.ndarray
    emb: np.ndarray
    occ_text: np.ndarray
    occ_turn: np.ndarray
    occ_seconds: np.ndarray
    clips: np.ndarray | None = None
    occ_clip: np.ndarray | None = None
    occ_lifted: np.ndarray | None = None

    def clusters(self, centres: np.ndarray) -> np.ndarray:
        """``(N,)`` each text's nearest of the pose memory's cluster ``centres (K, d)``."""
        return np.argmax(np.asarray(self.emb, np.float32) @ centres.T, axis=1)

    def backing(self, embeddings: np.ndarray, centres: np.ndarray, text_cluster: np.ndarray | None = None) -> list[Backing | None]:
        """What motion backs each unit embedding ``(k, d)``'s action: the spans of every training
        text in its pose-memory cluster (``centres (K, d)``: the phrasings of one action, where the
        few texts nearest to it would be one phrasing's few clips), their source clips and how
        high those were captured above the floor (None: a file made before these were recorded).
        ``text_cluster``: :meth:`clusters` of ``centres``, when the caller keeps it."""
        queries = np.atleast_2d(embeddings).astype(np.float32)
        if self.occ_clip is None:
            return [None] * len(queries)
        text_cluster = self.clusters(centres) if text_cluster is None else text_cluster
        out = []
        for query, (near, _) in zip(np.argmax(queries @ centres.T, axis=1), self._pooled(queries)):
            occ = np.isin(self.occ_text, np.flatnonzero(text_cluster == query))
            occ = occ if occ.any() else near
            clips = sorted({str(self.clips[c]) for c in self.occ_clip[occ]})
            lifted = self.occ_lifted[occ].astype(np.float32)
            out.append(Backing(clips, float(np.median(lifted)), float((lifted > LIFTED).mean())))
        return out

    def turn_of(self, embeddings: np.ndarray) -> list[float | None]:
        """Net heading change (radians) for each unit embedding ``(k, d)`` of a sub-action, None
        where the corpus does not agree on one or the text is unlike any it was trained on."""
        return [agreed_turn(self.occ_turn[occ].astype(np.float64)) if best >= UNKNOWN_BELOW else None
                for occ, best in self._pooled(embeddings)]

    def seconds_of(self, embeddings: np.ndarray) -> list[float]:
        """Typical seconds of one performance for each unit embedding ``(k, d)`` of a sub-action
        (of the nearest texts even where it is unlike any: a layout needs a length)."""
        return [float(np.median(self.occ_seconds[occ])) for occ, _ in self._pooled(embeddings)]

    def _pooled(self, embeddings: np.ndarray) -> list[tuple[np.ndarray, float]]:
        """Per embedding: the occurrences ``(m,)`` of the texts within :data:`MARGIN` of its best
        cosine, and that cosine."""
        sims = np.atleast_2d(embeddings).astype(np.float32) @ np.asarray(self.emb, np.float32).T
        return [(np.isin(self.occ_text, np.flatnonzero(row >= row.max() - MARGIN)), float(row.max())) for row in sims]


def agreed_turn(turns: np.ndarray) -> float | None:
    """The heading change ``turns (M,)`` (radians) agree on, or None: the median of the occurrences
    within :data:`TOLERANCE` of their median, when at least :data:`AGREE` of them are. Taken on
    the line, not the circle: a mirrored corpus pairs every turn of 160 degrees left with one
    right, and those do not agree on a direction, even though they end facing nearly the same way."""
    if len(turns) < MIN_OCCURRENCES:
        return None
    close = np.abs(turns - np.median(turns)) < TOLERANCE
    return float(np.median(turns[close])) if close.mean() >= AGREE else None


def performances(distance: np.ndarray, ground: np.ndarray, fps: float) -> int:
    """How many times a span performs its action: rises of its ``distance (F,)`` from neutral to
    :data:`PEAK` of its maximum after falling below :data:`REST`; one for a span whose root
    ``ground (F, 2)`` moves on at :data:`MOVING_ON` m/s or more."""
    if np.linalg.norm(ground[-1] - ground[0]) * fps / max(len(ground) - 1, 1) >= MOVING_ON:
        return 1
    high, low = PEAK * distance.max(), REST * distance.max()
    count, armed = 0, True
    for d in distance:
        if armed and d >= high:
            count, armed = count + 1, False
        elif d < low:
            armed = True
    return max(count, 1)


def build_action_stats(corpus: Corpus, encoder: TextEncoder) -> ActionStats:
    """The action statistics of the corpus's training split: every sub-sentence the pose memory
    is built from, with the net heading change and the length per performance of each span it
    was said over (once per span, however many of the sample's captions say it)."""
    from .build import collect_sub_sentences
    from .sources import distance_from_neutral

    occ = collect_sub_sentences(corpus, "train")
    if not occ:
        raise ActionStatsError(f"{corpus.folder}: no training captions to measure (an empty training split)")
    texts = sorted(occ)
    measured: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, float]] = {}
    occ_text, occ_turn, occ_seconds, occ_clip, occ_lifted = [], [], [], [], []
    clip_ids = {c: i for i, c in enumerate(corpus.clip_ids())}
    for t, text in enumerate(texts):
        for o in dict.fromkeys(occ[text]):  # Occurrence is frozen: equal spans of one sample count once
            if o.sample not in measured:
                clip = corpus.materialize(corpus.samples[o.sample])
                measured[o.sample] = (np.unwrap(facing_angle(clip.positions())), distance_from_neutral(corpus, o.sample, clip.rotations),
                                      clip.root_translation[:, :2], clip.fps)
            heading, distance, ground, fps = measured[o.sample]
            occ_text.append(t)
            occ_turn.append(heading[o.stop - 1] - heading[o.start])
            count = performances(distance[o.start : o.stop], ground[o.start : o.stop], fps)
            occ_seconds.append((o.stop - o.start) / fps / count)
            seg = _segment_of(corpus.samples[o.sample], o.start, o.stop)
            occ_clip.append(clip_ids[seg["clip"]])
            occ_lifted.append(float(corpus.lifted(seg["clip"], seg["start"], seg["stop"]).max(initial=0.0)))
    emb = np.concatenate([encoder.encode(texts[i : i + 256]) for i in range(0, len(texts), 256)])
    return ActionStats(encoder.encoder_id, np.array(texts), emb.astype(np.float16), np.array(occ_text, np.int32),
                       np.array(occ_turn, np.float32), np.array(occ_seconds, np.float32), np.array(list(clip_ids)),
                       np.array(occ_clip, np.int32), np.array(occ_lifted, np.float16))


def _segment_of(sample: dict, start: int, stop: int) -> dict:
    """The source segment a sample's sub-action span ``start:stop`` was cut from (a chained
    sample's k-th span is its k-th segment)."""
    spans = [list(sa["span"]) for sa in sample["sub_actions"]]
    k = spans.index([start, stop]) if [start, stop] in spans else 0
    return sample["segments"][k] if len(sample["segments"]) == len(spans) else sample["segments"][0]


def save_action_stats(model: ActionStats, path: str | os.PathLike) -> Path:
    """Write atomically; returns the path."""
    path = Path(path)
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, format=np.array(FORMAT_ID), encoder_id=np.array(model.encoder_id),
                                text=np.asarray(model.text, dtype=str), emb=model.emb.astype(np.float16),
                                occ_text=model.occ_text.astype(np.int32), occ_turn=model.occ_turn.astype(np.float32),
                                occ_seconds=model.occ_seconds.astype(np.float32),
                                **({} if model.occ_clip is None else {"clips": np.asarray(model.clips, dtype=str),
                                   "occ_clip": model.occ_clip.astype(np.int32), "occ_lifted": model.occ_lifted.astype(np.float16)}))
    return path


def load_action_stats(path: str | os.PathLike, encoder_id: str | None = None) -> ActionStats:
    """Read and check an action statistics file; refuse one made with another encoder than ``encoder_id``."""
    where = str(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            if "format" not in npz.files or str(npz["format"]) != FORMAT_ID:
                raise ActionStatsError(f"{where}: not an action statistics file ({FORMAT_ID})")
            backing = [npz[k] for k in ("clips", "occ_clip", "occ_lifted")] if "occ_clip" in npz.files else [None] * 3
            model = ActionStats(str(npz["encoder_id"]), npz["text"], npz["emb"], npz["occ_text"], npz["occ_turn"], npz["occ_seconds"], *backing)
    except FileNotFoundError:
        raise ActionStatsError(f"{where}: no such action statistics file") from None
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, zlib.error) as exc:
        if isinstance(exc, ActionStatsError):
            raise
        raise ActionStatsError(f"{where}: corrupted or not an action statistics .npz ({exc.__class__.__name__})") from None
    n = len(model.text)
    fits = (model.text.ndim == 1 and n > 0 and model.emb.ndim == 2 and model.emb.shape[0] == n
            and np.issubdtype(model.emb.dtype, np.floating) and model.occ_text.ndim == 1
            and np.issubdtype(model.occ_text.dtype, np.integer) and np.issubdtype(model.occ_turn.dtype, np.floating)
            and model.occ_text.shape == model.occ_turn.shape == model.occ_seconds.shape
            and np.issubdtype(model.occ_seconds.dtype, np.floating)
            and bool(np.all(np.isfinite(model.occ_seconds) & (model.occ_seconds > 0)))
            and len(model.occ_text) > 0 and 0 <= model.occ_text.min() <= model.occ_text.max() < n
            and np.bincount(model.occ_text, minlength=n).min() > 0  # every text was said somewhere
            and (model.occ_clip is None or (model.clips.ndim == 1 and model.occ_clip.shape == model.occ_lifted.shape == model.occ_text.shape
                                            and np.issubdtype(model.occ_clip.dtype, np.integer)
                                            and np.issubdtype(model.occ_lifted.dtype, np.floating)
                                            and 0 <= model.occ_clip.min() <= model.occ_clip.max() < len(model.clips)
                                            and bool(np.isfinite(model.occ_lifted).all()))))
    if not fits:
        raise ActionStatsError(f"{where}: arrays do not fit together ({n} texts, emb {model.emb.shape}, "
                               f"{len(model.occ_text)} occurrences)")
    if encoder_id is not None:
        check_encoder_id(model.encoder_id, where, encoder_id)
    return replace(model, emb=model.emb.astype(np.float32))  # stored as float16; widened once, not at every lookup
