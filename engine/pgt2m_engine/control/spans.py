"""Which frames each sub-action owns (paper sec. 3.4, made per frame): the layout of a clip's
sub-actions in time, and the per-frame weights that give every frame its sub-action's condition.

Training takes the spans the corpus records for its chained samples; generation lays them out
from the duration model (each sub-action's typical length, from the pose memory) or the user's
durations. Simultaneous sub-actions ("walks while waving") share their governor's frames.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import Pgt2mError


class SpanError(Pgt2mError, ValueError):
    """Durations or spans that cannot be laid out."""


def layout_spans(durations: Sequence[float], simultaneous_with: Sequence[int | None], n_frames: int) -> list[tuple[int, int]]:
    """Frame spans ``[start, stop)`` of sub-actions over ``n_frames``.

    The sequential sub-actions (``simultaneous_with[i] is None``) share the frames in proportion
    to ``durations``, in order, and cover them all; sub-action ``i`` with ``simultaneous_with[i]
    = j`` gets sub-action ``j``'s span.
    """
    if len(durations) != len(simultaneous_with) or not len(durations):
        raise SpanError(f"{len(durations)} durations for {len(simultaneous_with)} sub-actions")
    d = np.asarray(durations, dtype=np.float64)
    if not np.all(np.isfinite(d) & (d > 0)):
        raise SpanError(f"durations must be positive seconds, got {', '.join(f'{x:g}' for x in d)}")
    seq = [i for i, j in enumerate(simultaneous_with) if j is None]
    if len(seq) > n_frames:
        raise SpanError(f"{len(seq)} sequential sub-actions do not fit in {n_frames} frames")
    edges = np.round(np.concatenate([[0.0], np.cumsum(d[seq])]) / d[seq].sum() * n_frames).astype(int)
    k = np.arange(len(edges))
    edges = np.minimum(np.maximum.accumulate(np.maximum(edges, k)), n_frames - k[::-1])  # every span >= 1 frame
    spans: list[tuple[int, int] | None] = [None] * len(durations)
    for k, i in enumerate(seq):
        spans[i] = (int(edges[k]), int(edges[k + 1]))
    for i, j in enumerate(simultaneous_with):
        while j is not None and spans[j] is None:  # a chain of "while"s ends at a sequential one
            j = simultaneous_with[j]
        if spans[i] is None:
            spans[i] = spans[j] if j is not None else (0, n_frames)
    return spans  # type: ignore[return-value]


def frame_weights(spans: Sequence[tuple[int, int]], n_frames: int, slots: int) -> np.ndarray:
    """``(n_frames, slots)`` float32: row ``f`` averages the conditions of the sub-actions whose
    span holds frame ``f``; sub-actions past ``slots`` are left out, frames no span covers get
    zeros (padding)."""
    w = np.zeros((n_frames, slots), np.float32)
    for k, (a, b) in enumerate(spans[:slots]):
        w[max(a, 0) : max(min(b, n_frames), 0), k] = 1.0
    total = w.sum(axis=1, keepdims=True)
    return np.divide(w, total, out=np.zeros_like(w), where=total > 0)
