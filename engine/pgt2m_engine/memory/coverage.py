"""Does the model know this sub-action? The nearest text it was trained on, and a warning when
that is far or when little motion backs it.

The pose memory's key texts are the training split's sub-sentences, so the cosine of a
sub-action's embedding to its nearest key says how close the prompt is to anything the model
saw. ``UNKNOWN_BELOW`` is calibrated on held-out captions (``pgt2m eval coverage``): 99.5 % of the
val/test splits' sub-sentences, all of actions the corpus has, lie above it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .store import PoseMemory

UNKNOWN_BELOW = 0.70  # held-out sub-sentences: 0.5th percentile 0.706, 1st 0.752 (docs/model.md)
THIN_CLIPS = 3  # this few source clips behind an action: the motion is a copy of little, and rough
LIFTED = 0.3  # m: a span captured this far above the floor stood on something (a platform, a bar)
SHOW_CLIPS = 3  # clip ids named in a warning


@dataclass(frozen=True)
class Backing:
    """The training motion behind a sub-action's nearest texts (``ActionStats.backing``): its
    distinct source ``clips``, the median height ``lifted`` (m) its spans were captured at above
    the floor, and the share of spans ``raised`` more than :data:`LIFTED` (on a support)."""

    clips: list[str]
    lifted: float
    raised: float

    def describe(self) -> str:
        n = len(self.clips)
        names = ", ".join(self.clips[:SHOW_CLIPS]) + (", ..." if n > SHOW_CLIPS else "")
        out = f"{n} training clip{'s' if n != 1 else ''} ({names})"
        if self.raised >= 0.5:
            out += (f", {'all' if self.raised == 1 else 'most'} captured up on a support about {self.lifted:.1f} m "
                    "above the floor (lowered onto the floor here)")
        return out

    @property
    def thin(self) -> bool:
        return len(self.clips) <= THIN_CLIPS or self.raised >= 0.5


@dataclass(frozen=True)
class Coverage:
    """The nearest training text of one sub-action and its cosine similarity."""

    sub_action: str
    nearest: str
    similarity: float

    @property
    def known(self) -> bool:
        return self.similarity >= UNKNOWN_BELOW

    def warning(self, backing: Backing | None = None) -> str | None:
        """One line for a sub-action far from the training data or thinly backed by it (None:
        neither); ``backing`` says what motion stands behind its nearest texts."""
        if not self.known:
            behind = f", from {backing.describe()}" if backing is not None else ""
            return f"'{self.sub_action}' is not in the training data; nearest: '{self.nearest}' (similarity {self.similarity:.2f}){behind}"
        if backing is not None and backing.thin:
            return f"'{self.sub_action}': only {backing.describe()} in the training data; expect a rough motion"
        return None


def nearest_known(memory: PoseMemory, texts: list[str], embeddings: np.ndarray) -> list[Coverage]:
    """For unit ``embeddings (n, d)`` of ``texts``, the nearest key text of ``memory``."""
    sims = np.atleast_2d(embeddings).astype(np.float32) @ memory.key_emb.astype(np.float32).T
    best = sims.argmax(axis=1)
    return [Coverage(t, str(memory.key_text[b]), float(s[b])) for t, b, s in zip(texts, best, sims)]
