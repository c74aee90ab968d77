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

from ..motion.clip_ops import mirror
from ..corpus.build import Corpus
from ..motion.kinematics import forward_kinematics
from ..motion.skeleton import PARENTS, REST_OFFSETS
from .pose import encode_pose, face_forward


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
    phase: float = 0.5  # where in its sub-action's span the pose was taken (0 start .. 1 end)
    height: float = float("nan")  # root height (m) at the source frame, NaN where unknown


class PoseSource(Protocol):
    def poses_for(self, text: str, occurrences: list[Occurrence], count: int, rng: np.random.Generator) -> list[PoseValue]:
        """Up to ``count`` poses for the key ``text`` said at ``occurrences``."""


class DatasetKeyframes:
    """Characteristic poses of the frames a text describes (only its own sub-action's span in
    multi-action samples, skipping the outer 15 % where the previous or next action blends in).

    A random frame of a clip is often its neutral standing start, which tells the model nothing
    about "bows" or "raises the right hand". So each frame is scored by how far its body pose
    (heading-free joint positions, root fixed) is from the neutral pose the source clip starts
    in, and poses are drawn from the frames at least ``PEAK`` of the span's farthest: the deep
    bow, the raised arm, the stride of a walk. A share of the frames would not do: a kick clip
    kicks three times in 12 s, and its most distant quarter is mostly the guard held between
    kicks, with both feet down.
    """

    MARGIN = 0.15
    PEAK = 0.75

    def __init__(self, corpus: Corpus):
        self.corpus = corpus
        self._cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _sample(self, sample: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rotations ``(F, 22, 4)`` of a sample, each frame's distance ``(F,)`` (m) from its
        segment's neutral start, and its root heights ``(F,)`` (m)."""
        if sample not in self._cache:
            if len(self._cache) > 512:
                self._cache.clear()
            clip = self.corpus.materialize(self.corpus.samples[sample])
            dist = distance_from_neutral(self.corpus, sample, clip.rotations)
            self._cache[sample] = (clip.rotations, dist, clip.root_translation[:, 2])
        return self._cache[sample]

    def poses_for(self, text: str, occurrences: list[Occurrence], count: int, rng: np.random.Generator) -> list[PoseValue]:
        out = []
        for _ in range(count):
            occ = occurrences[int(rng.integers(len(occurrences)))]
            rot, dist, height = self._sample(occ.sample)
            margin = int((occ.stop - occ.start) * self.MARGIN)
            lo, hi = occ.start + margin, max(occ.start + margin + 1, occ.stop - margin)
            frames = np.arange(lo, hi)
            top = frames[dist[lo:hi] >= self.PEAK * dist[lo:hi].max()]
            frame = int(rng.choice(top))
            sample = self.corpus.samples[occ.sample]
            seg = _segment_at(sample, frame)
            clip_frame = seg["start"] + frame - _span_start(sample, seg)
            tag = "#m" if sample["mirror"] else ""
            phase = (frame - occ.start) / max(occ.stop - occ.start - 1, 1)
            out.append(PoseValue(encode_pose(rot[frame]), f"{seg['clip']}{tag}@{clip_frame}", seg["clip"], phase, float(height[frame])))
        return out


def distance_from_neutral(corpus: Corpus, sample: int, rotations: np.ndarray) -> np.ndarray:
    """Each frame's mean joint distance ``(F,)`` (m) of a sample's body pose (rotations ``(F, 22,
    4)``, heading-free, root fixed) from the neutral pose its segment's source clip starts in."""
    s = corpus.samples[sample]
    dist = np.zeros(len(rotations))
    for seg, sa in zip(s["segments"], s["sub_actions"]):
        a, b = (sa["span"] if len(s["segments"]) > 1 else (0, len(rotations)))
        start = corpus.clip(seg["clip"], 0, 1)
        neutral = (mirror(start) if s["mirror"] else start).rotations
        dist[a:b] = np.linalg.norm(body_shape(rotations[a:b]) - body_shape(neutral), axis=-1).mean(axis=-1)
    return dist


def body_shape(rotations: np.ndarray) -> np.ndarray:
    """Joint positions ``(F, 22, 3)`` of local rotations ``(F, 22, 4)`` with the heading removed
    and the pelvis fixed: the body's pose alone, comparable across frames and clips."""
    rot = face_forward(rotations)
    pos, _ = forward_kinematics(rot, np.zeros((len(rot), 3)), REST_OFFSETS, PARENTS)
    return pos


def _segment_at(sample: dict, frame: int) -> dict:
    for seg, sa in zip(sample["segments"], sample["sub_actions"]):
        if frame < sa["span"][1]:
            return seg
    return sample["segments"][-1]


def _span_start(sample: dict, seg: dict) -> int:
    return sample["sub_actions"][sample["segments"].index(seg)]["span"][0] if len(sample["segments"]) > 1 else 0
