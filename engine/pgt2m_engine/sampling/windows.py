"""Overlapping windows over a motion longer than the model's context (numpy; used by the sampling
loop, never by a sampler).

The denoiser sees at most ``max_frames`` frames. A longer motion is covered by windows that
overlap by ``overlap`` frames; at every sampling step each window's x0 prediction is made (all in
one batch) and the predictions are averaged where windows overlap, with weights that ramp
linearly across the overlap (MultiDiffusion, Bar-Tal et al. 2023, eq. 3-5, on x0 instead of
noise). The sampler then steps the whole motion at once, so neighbouring windows agree where they
meet and the result is one continuous motion; time and memory grow linearly with its length.

The motion features are heading- and position-invariant (``features.py``), so a window needs
nothing of where the motion is when it starts. A *looping* motion is covered circularly: frame
indices wrap, so some window always sees the last frames followed by the first, and the motion
runs from its end into its start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEFAULT_OVERLAP = 50  # frames (2.5 s at 20 fps) two neighbouring windows share


@dataclass(frozen=True)
class Window:
    """Frames one denoiser call sees: ``frames (W,)`` indices into the motion (in order; they wrap
    for a loop) and ``weights (W,)``, how much its prediction counts at each of them."""

    frames: np.ndarray
    weights: np.ndarray


def _ramp(length: int, ramp: int, fade_in: bool, fade_out: bool) -> np.ndarray:
    """``(length,)`` weights rising linearly over ``ramp`` frames at the faded ends (never 0)."""
    i = np.arange(length, dtype=np.float64)
    w = np.ones(length)
    if ramp > 0:
        if fade_in:
            w = np.minimum(w, (i + 1) / (ramp + 1))
        if fade_out:
            w = np.minimum(w, (length - i) / (ramp + 1))
    return w


def plan_windows(n_frames: int, max_frames: int, overlap: int = DEFAULT_OVERLAP, loop: bool = False) -> list[Window]:
    """Windows covering ``n_frames``: one window when the motion fits (two half-shifted ones for a
    loop, so its seam lies inside one of them), else as few windows of ``max_frames`` as cover it
    with at least ``overlap`` frames shared by neighbours."""
    if n_frames < 1 or max_frames < 2 or not 0 <= overlap < max_frames:
        raise ValueError(f"cannot cover {n_frames} frames with windows of {max_frames} overlapping by {overlap}")
    if loop:
        if n_frames <= max_frames:
            # the whole loop twice, the second turned by half a cycle: ramps over half the motion
            half = n_frames // 2
            base = np.arange(n_frames)
            return [Window(base, _ramp(n_frames, half, True, True)),
                    Window((base + half) % n_frames, _ramp(n_frames, half, True, True))]
        count = int(np.ceil(n_frames / (max_frames - overlap)))
        starts = np.round(np.arange(count) * n_frames / count).astype(int)
        return [Window((s + np.arange(max_frames)) % n_frames, _ramp(max_frames, overlap, True, True)) for s in starts]
    if n_frames <= max_frames:
        return [Window(np.arange(n_frames), np.ones(n_frames))]
    count = int(np.ceil((n_frames - overlap) / (max_frames - overlap)))
    starts = np.round(np.linspace(0, n_frames - max_frames, count)).astype(int)
    return [Window(s + np.arange(max_frames), _ramp(max_frames, overlap, s > 0, s + max_frames < n_frames)) for s in starts]


def blend(predictions: np.ndarray, windows: list[Window], n_frames: int) -> np.ndarray:
    """The per-frame weighted average ``(n_frames, D)`` of window predictions ``(K, W, D)``."""
    out = np.zeros((n_frames, predictions.shape[-1]), np.float64)
    total = np.zeros(n_frames)
    for pred, window in zip(predictions, windows):
        np.add.at(out, window.frames, pred * window.weights[:, None])
        np.add.at(total, window.frames, window.weights)
    return (out / total[:, None]).astype(predictions.dtype)
