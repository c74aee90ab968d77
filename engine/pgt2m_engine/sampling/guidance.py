"""Pose guidance by imputation (numpy; used inside the sampling loop, never by a sampler).

Each guide pose is placed at a frame of its sub-action's span. After every x0 prediction, the
rotation features around that frame are pulled towards the guide's (Lugmayr et al. 2022's
RePaint-style imputation done on the x0 estimate, as MDM does for in-betweening): at the frame
itself by ``strength``, at its neighbours by a Gaussian falloff, so the model fills in the motion
leading to and away from the pose. The last sampling step returns the x0 estimate, so with
``strength = 1`` the guide's pose is exactly the pose at its frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..features import ROTATION_FEATURES

FALLOFF_FRAMES = 3.0  # Gaussian sigma (frames) of the pull on the neighbouring frames
REACH = 4.0  # beyond this many sigmas the pull is left out (below 0.04 %)


@dataclass(frozen=True)
class PoseTarget:
    """A pose the motion must pass through: at ``frame``, the normalised feature ``values`` of
    ``columns`` (a guide pose: the 22 rotations as 6D, ``(132,)``; a keyed pose: the root height
    as well), pulled in with ``strength`` (1 = exactly there)."""

    frame: int
    values: np.ndarray
    columns: slice | np.ndarray = field(default_factory=lambda: ROTATION_FEATURES)
    strength: float = 1.0


def impute(x0: np.ndarray, targets: list[PoseTarget]) -> np.ndarray:
    """``x0 (1, N, 140)`` with its features blended towards ``targets``; the blend weight is a
    target's strength at its frame and falls off as a Gaussian around it.

    Where targets' pulls overlap, each frame follows the one pulling hardest there, so a keyed
    frame is exactly its key even with keys on every frame, and a guide pose's frame is the guide
    next to keyed frames; on a tie the later target wins (a key after a guide pose on the same
    frame). Targets on different columns are applied in the order they come (later ones win)."""
    out = x0.copy()
    frames = out[0]  # a view: (N, 140), so slice-then-columns indexing keeps its axes in order
    n = frames.shape[0]
    groups: list[list[PoseTarget]] = []
    for target in targets:
        if target.strength <= 0:
            continue
        if groups and _same_columns(groups[-1][0].columns, target.columns):
            groups[-1].append(target)
        else:
            groups.append([target])
    for group in groups:
        weight, winner = np.zeros(n), np.full(n, -1)
        for i, target in enumerate(group):
            lo, hi, w = _falloff(target.frame, n)
            w = target.strength * w
            better = w >= weight[lo:hi]
            weight[lo:hi][better], winner[lo:hi][better] = w[better], i
        hit = np.flatnonzero(winner >= 0)
        values = np.stack([t.values for t in group])[winner[hit]]
        w = weight[hit, None]
        cols = group[0].columns
        frames[hit[:, None], _column_index(cols)[None]] = (1 - w) * frames[hit][:, cols] + w * values
    return out.astype(x0.dtype)


def key_weights(frames: list[int], n_frames: int) -> np.ndarray:
    """``(n_frames,)``: 1 at each of ``frames``, falling off as the imputation's pull does."""
    out = np.zeros(n_frames)
    for f in frames:
        lo, hi, w = _falloff(f, n_frames)
        out[lo:hi] = np.maximum(out[lo:hi], w)
    return out


def _falloff(frame: int, n_frames: int) -> tuple[int, int, np.ndarray]:
    """The frames ``[lo, hi)`` a pull at ``frame`` reaches and its Gaussian weights there."""
    reach = int(np.ceil(REACH * FALLOFF_FRAMES))
    lo, hi = max(frame - reach, 0), min(frame + reach + 1, n_frames)
    return lo, hi, np.exp(-0.5 * ((np.arange(lo, hi) - frame) / FALLOFF_FRAMES) ** 2)


def _column_index(columns: slice | np.ndarray) -> np.ndarray:
    return np.arange(columns.start, columns.stop) if isinstance(columns, slice) else np.asarray(columns)


def _same_columns(a: slice | np.ndarray, b: slice | np.ndarray) -> bool:
    return np.array_equal(_column_index(a), _column_index(b))
