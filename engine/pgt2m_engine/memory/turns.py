"""The turn model: how far a sub-action turns the body, learned from the corpus.

The denoiser learns *that* "turns left" turns, but not reliably how far: over a 5 s span it keeps
turning, to 150-260 degrees, where every real clip of it turns about 90. The corpus knows the
answer: each training sub-sentence was said over frame spans whose net heading change can be
measured. A sub-action's turn is read from the training sub-sentences nearest to it (within
:data:`MARGIN` of the best cosine): if at least :data:`AGREE` of their occurrences end within
45 degrees of one heading change, that is its turn; if they disagree ("walks" is said of
straight walks and of walks that turn) or are too few, the turn is left to the model. Sampling
then steers each such sub-action's net heading change to it (``constraints.steer_turns``).

File ``pgt2m-turn-model/1`` (``.npz``): ``encoder_id``, ``text (N,)``, ``emb f16 (N, d)`` unit
embeddings of the training sub-sentences, ``occ_text i32 (M,)`` and ``occ_turn f32 (M,)`` each
occurrence's text and net heading change (radians, counter-clockwise seen from above positive).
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
from ..clip_ops import facing_angle
from ..errors import Pgt2mError
from .coverage import UNKNOWN_BELOW

if TYPE_CHECKING:  # build time only: generation must not import the corpus builder
    from ..corpus.build import Corpus
    from ..text.encoder import TextEncoder

FORMAT_ID = "pgt2m-turn-model/1"
TURNS_ASSET = "pose_memory/turns.npz"
MARGIN = 0.02  # texts this close to the best cosine are pooled (phrasings of one action)
AGREE = 0.8  # share of the pooled occurrences that must end within TOLERANCE of their median
TOLERANCE = np.pi / 4
MIN_OCCURRENCES = 4  # distinct spans: two clips and their mirrors


class TurnModelError(Pgt2mError, ValueError):
    """A turn model file that is missing, malformed or made with another text encoder."""


@dataclass(frozen=True)
class TurnModel:
    """Training sub-sentences and the net turns of their occurrences (see the module doc)."""

    encoder_id: str
    text: np.ndarray
    emb: np.ndarray
    occ_text: np.ndarray
    occ_turn: np.ndarray

    def turn_of(self, embeddings: np.ndarray) -> list[float | None]:
        """Net heading change (radians) for each unit embedding ``(k, d)`` of a sub-action, None
        where the corpus does not agree on one or the text is unlike any it was trained on."""
        sims = np.atleast_2d(embeddings).astype(np.float32) @ np.asarray(self.emb, np.float32).T
        out: list[float | None] = []
        for row in sims:
            best = row.max()
            if best < UNKNOWN_BELOW:
                out.append(None)
                continue
            turns = self.occ_turn[np.isin(self.occ_text, np.flatnonzero(row >= best - MARGIN))].astype(np.float64)
            out.append(agreed_turn(turns))
        return out


def agreed_turn(turns: np.ndarray) -> float | None:
    """The heading change ``turns (M,)`` (radians) agree on, or None: the median of the occurrences
    within :data:`TOLERANCE` of their median, when at least :data:`AGREE` of them are. Taken on
    the line, not the circle: a mirrored corpus pairs every turn of 160 degrees left with one
    right, and those do not agree on a direction, even though they end facing nearly the same way."""
    if len(turns) < MIN_OCCURRENCES:
        return None
    close = np.abs(turns - np.median(turns)) < TOLERANCE
    return float(np.median(turns[close])) if close.mean() >= AGREE else None


def build_turn_model(corpus: Corpus, encoder: TextEncoder) -> TurnModel:
    """The turn model of the corpus's training split: every sub-sentence the pose memory is built
    from, with the net heading change of each span it was said over (once per span, however many
    of the sample's captions say it)."""
    from .build import collect_sub_sentences

    occ = collect_sub_sentences(corpus, "train")
    texts = sorted(occ)
    headings: dict[int, np.ndarray] = {}
    occ_text, occ_turn = [], []
    for t, text in enumerate(texts):
        for o in dict.fromkeys(occ[text]):  # Occurrence is frozen: equal spans of one sample count once
            if o.sample not in headings:
                headings[o.sample] = np.unwrap(facing_angle(corpus.materialize(corpus.samples[o.sample]).positions()))
            h = headings[o.sample]
            occ_text.append(t)
            occ_turn.append(h[o.stop - 1] - h[o.start])
    emb = np.concatenate([encoder.encode(texts[i : i + 256]) for i in range(0, len(texts), 256)])
    return TurnModel(encoder.encoder_id, np.array(texts), emb.astype(np.float16),
                     np.array(occ_text, np.int32), np.array(occ_turn, np.float32))


def save_turn_model(model: TurnModel, path: str | os.PathLike) -> Path:
    """Write atomically; returns the path."""
    path = Path(path)
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, format=np.array(FORMAT_ID), encoder_id=np.array(model.encoder_id),
                                text=np.asarray(model.text, dtype=str), emb=model.emb.astype(np.float16),
                                occ_text=model.occ_text.astype(np.int32), occ_turn=model.occ_turn.astype(np.float32))
    return path


def load_turn_model(path: str | os.PathLike, encoder_id: str | None = None) -> TurnModel:
    """Read and check a turn model file; refuse one made with another encoder than ``encoder_id``."""
    where = str(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            if "format" not in npz.files or str(npz["format"]) != FORMAT_ID:
                raise TurnModelError(f"{where}: not a turn model ({FORMAT_ID})")
            model = TurnModel(str(npz["encoder_id"]), npz["text"], npz["emb"], npz["occ_text"], npz["occ_turn"])
    except FileNotFoundError:
        raise TurnModelError(f"{where}: no such turn model file") from None
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, zlib.error) as exc:
        if isinstance(exc, TurnModelError):
            raise
        raise TurnModelError(f"{where}: corrupted or not a turn model .npz ({exc.__class__.__name__})") from None
    n = len(model.text)
    fits = (model.text.ndim == 1 and n > 0 and model.emb.ndim == 2 and model.emb.shape[0] == n
            and np.issubdtype(model.emb.dtype, np.floating) and model.occ_text.ndim == 1
            and np.issubdtype(model.occ_text.dtype, np.integer) and np.issubdtype(model.occ_turn.dtype, np.floating)
            and model.occ_text.shape == model.occ_turn.shape
            and (len(model.occ_text) == 0 or 0 <= model.occ_text.min() <= model.occ_text.max() < n))
    if not fits:
        raise TurnModelError(f"{where}: arrays do not fit together ({n} texts, emb {model.emb.shape}, "
                             f"{len(model.occ_text)} occurrences)")
    if encoder_id is not None:
        check_encoder_id(model.encoder_id, where, encoder_id)
    return replace(model, emb=model.emb.astype(np.float32))  # stored as float16; widened once, not at every lookup
