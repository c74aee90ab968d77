"""Where pose values come from.

The paper gets a sub-sentence's poses by generating images with Stable Diffusion and running a
pose extractor (PyMAF-X) on them; neither can run here. A :class:`PoseSource` gives poses for a
key text, so that route can plug in later (a local text-to-image pipeline plus a pose
extractor) without touching the builder. Shipped sources: dataset keyframes (the default) and
photos (:mod:`images`, via ``pgt2m memory add-images``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..corpus.build import Corpus
from .pose import encode_pose


@dataclass(frozen=True)
class Occurrence:
    """Where a sub-sentence was said: a corpus sample and the frame span of that sub-action."""

    sample: int
    start: int
    stop: int


@dataclass(frozen=True)
class PoseValue:
    pose: np.ndarray  # (132,)
    provenance: str  # e.g. "bandai/dataset-1_kick_normal_001#m@57"
    clip: str  # the source clip id, "" if none


class PoseSource(Protocol):
    def poses_for(self, text: str, occurrences: list[Occurrence], count: int, rng: np.random.Generator) -> list[PoseValue]:
        """Up to ``count`` poses for the key ``text`` said at ``occurrences``."""


class DatasetKeyframes:
    """Poses sampled from the frames a text describes (only its own sub-action's span in
    multi-action samples), skipping the outer 15 % of the span where the previous or next
    action blends in."""

    MARGIN = 0.15

    def __init__(self, corpus: Corpus):
        self.corpus = corpus
        self._cache: dict[int, np.ndarray] = {}

    def _rotations(self, sample: int) -> np.ndarray:
        if sample not in self._cache:
            if len(self._cache) > 512:
                self._cache.clear()
            self._cache[sample] = self.corpus.materialize(self.corpus.samples[sample]).rotations
        return self._cache[sample]

    def poses_for(self, text: str, occurrences: list[Occurrence], count: int, rng: np.random.Generator) -> list[PoseValue]:
        out = []
        for _ in range(count):
            occ = occurrences[int(rng.integers(len(occurrences)))]
            margin = int((occ.stop - occ.start) * self.MARGIN)
            lo, hi = occ.start + margin, max(occ.start + margin + 1, occ.stop - margin)
            frame = int(rng.integers(lo, hi))
            sample = self.corpus.samples[occ.sample]
            seg = _segment_at(sample, frame)
            clip_frame = seg["start"] + frame - _span_start(sample, seg)
            tag = "#m" if sample["mirror"] else ""
            out.append(PoseValue(encode_pose(self._rotations(occ.sample)[frame]), f"{seg['clip']}{tag}@{clip_frame}", seg["clip"]))
        return out


def _segment_at(sample: dict, frame: int) -> dict:
    for seg, sa in zip(sample["segments"], sample["sub_actions"]):
        if frame < sa["span"][1]:
            return seg
    return sample["segments"][-1]


def _span_start(sample: dict, seg: dict) -> int:
    return sample["sub_actions"][sample["segments"].index(seg)]["span"][0] if len(sample["segments"]) > 1 else 0
