"""Does the model know this sub-action? The nearest text it was trained on, and a warning when
that is far.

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


@dataclass(frozen=True)
class Coverage:
    """The nearest training text of one sub-action and its cosine similarity."""

    sub_action: str
    nearest: str
    similarity: float

    @property
    def known(self) -> bool:
        return self.similarity >= UNKNOWN_BELOW

    def warning(self) -> str:
        return f"'{self.sub_action}' is not in the training data; nearest: '{self.nearest}' (similarity {self.similarity:.2f})"


def nearest_known(memory: PoseMemory, texts: list[str], embeddings: np.ndarray) -> list[Coverage]:
    """For unit ``embeddings (n, d)`` of ``texts``, the nearest key text of ``memory``."""
    sims = np.atleast_2d(embeddings).astype(np.float32) @ memory.key_emb.astype(np.float32).T
    best = sims.argmax(axis=1)
    return [Coverage(t, str(memory.key_text[b]), float(s[b])) for t, b, s in zip(texts, best, sims)]
