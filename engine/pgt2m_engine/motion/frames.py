"""Per-frame helpers shared by the motion core, cleanup and evaluation."""

from __future__ import annotations

import numpy as np


def runs(flags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and stops (exclusive) of the runs of True in ``flags (F,)``."""
    d = np.diff(np.concatenate([[0], np.asarray(flags).astype(np.int8), [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def moving_average(x: np.ndarray, half: int) -> np.ndarray:
    """``x (F, ...)`` averaged over ``half`` frames either side (the end frames repeated past the ends)."""
    pad = np.concatenate([np.repeat(x[:1], half, axis=0), x, np.repeat(x[-1:], half, axis=0)])
    c = np.cumsum(np.concatenate([np.zeros_like(x[:1]), pad]), axis=0)
    return (c[2 * half + 1 :] - c[: -2 * half - 1]) / (2 * half + 1)


def ramp_max(x: np.ndarray, frames: int) -> np.ndarray:
    """``x (F,)`` (>= 0) spread ``frames`` frames either way with smoothstep falloff, as a maximum:
    never below ``x`` itself, and eased in and out around every rise."""
    out = x.copy()
    for s in range(1, min(frames, len(x) - 1) + 1):
        u = 1.0 - s / (frames + 1)
        w = u * u * (3.0 - 2.0 * u)
        out[s:] = np.maximum(out[s:], w * x[:-s])
        out[:-s] = np.maximum(out[:-s], w * x[s:])
    return out
