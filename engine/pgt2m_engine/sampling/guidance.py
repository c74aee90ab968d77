"""Pose guidance by imputation (numpy; used inside the sampling loop, never by a sampler).

Each guide pose is placed at a frame of its sub-action's span. After every x0 prediction, the
rotation features around that frame are moved towards the guide's (Lugmayr et al. 2022's
RePaint-style imputation done on the x0 estimate, as MDM does for in-betweening): the frame
itself by ``strength`` of its difference from the guide, its neighbours by the same difference
times a Gaussian falloff. That is a displacement, as in motion warping (Witkin & Popovic 1995):
the neighbours keep the motion's own velocities, offset smoothly, where pulling each of them
towards the guide's pose would freeze them there and snap back after. The last sampling step
returns the x0 estimate, so with ``strength = 1`` the guide's pose is exactly the pose at its
frame.
"""

from __future__ import annotations

from collections.abc import Set as AbstractSet
from dataclasses import dataclass, field

import numpy as np

from ..motion.features import ROTATION_FEATURES

FALLOFF_FRAMES = 3.0  # Gaussian sigma (frames) of the pull on the neighbouring frames
REACH = 4.0  # beyond this many sigmas the pull is left out (below 0.04 %)
GUIDE_GAP = 8  # frames: guide poses no closer than this to each other or to a keyed pose


@dataclass(frozen=True)
class PoseTarget:
    """A pose the motion must pass through: at ``frame``, the normalised feature ``values`` of
    ``columns`` (a guide pose: the 22 rotations as 6D, ``(132,)``; a keyed pose: the root height
    as well), pulled in with ``strength`` (1 = exactly there) over ``falloff`` frames around
    (a body settling into a posture takes longer than one passing through a pose)."""

    frame: int
    values: np.ndarray
    columns: slice | np.ndarray = field(default_factory=lambda: ROTATION_FEATURES)
    strength: float = 1.0
    falloff: float = FALLOFF_FRAMES  # Gaussian sigma (frames) of its pull on the frames around


def impute(x0: np.ndarray, targets: list[PoseTarget]) -> np.ndarray:
    """``x0 (1, N, 140)`` displaced towards ``targets``: each frame by its nearby targets'
    differences from their own frames, weighted by strength and a Gaussian falloff.

    Where targets' reaches overlap, the displacement blends theirs with weights of strength² x
    falloff / squared distance (Shepard's inverse distance weighting, so a weak target has a small
    say), so it changes smoothly from one target to the next and each target's own frame takes its
    own (by its strength: a keyed frame is exactly its key even with keys on every frame); on one
    frame the later target wins (a key after a guide pose on the same frame). The blend is faded
    out by how likely any target is to reach the frame, ``1 - prod(1 - strength x falloff)``: one
    target's own falloff, but between targets two frames apart (a held posture) the full
    displacement, where fading by each target's falloff left every other frame short of the pose
    (a seated foot shaking by 9 cm at 10 Hz). Targets on different columns are applied in the
    order they come."""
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
        cols = _column_index(group[0].columns)
        reaches = [_falloff(t.frame, n, t.falloff) for t in group]
        hit = np.unique(np.concatenate([np.arange(lo, hi) for lo, hi, _ in reaches]))  # the frames any target moves
        at = np.full(n, -1)
        at[hit] = np.arange(len(hit))
        before = frames[hit[:, None], cols[None]].astype(np.float64)
        shift, share, missed = np.zeros_like(before), np.zeros(len(hit)), np.ones(len(hit))
        own = {at[t.frame]: t for t in group}  # on one frame, the later target
        for target, (lo, hi, g) in zip(group, reaches):
            rows = slice(at[lo], at[lo] + hi - lo)  # a reach is a run of consecutive frames, so of rows
            dist2 = (np.arange(lo, hi) - target.frame) ** 2.0
            dist2[target.frame - lo] = np.inf  # its own frame is set below, not blended
            weight = target.strength**2 * g / dist2  # a weak target's raw difference must not outvote a strong one
            shift[rows] += weight[:, None] * (target.values - before[at[target.frame]])
            share[rows] += weight
            missed[rows] *= 1.0 - target.strength * g
        moved = share > 0
        shift[moved] *= ((1.0 - missed[moved]) / share[moved])[:, None]
        for row, target in own.items():  # a target's own frame: its strength of its own difference, the rest the others'
            shift[row] = target.strength * (target.values - before[row]) + (1 - target.strength) * shift[row]
        frames[hit[:, None], cols[None]] = before + shift
    return out.astype(x0.dtype)


def key_weights(frames: list[int], n_frames: int) -> np.ndarray:
    """``(n_frames,)``: 1 at each of ``frames``, falling off as the imputation's pull does."""
    out = np.zeros(n_frames)
    for f in frames:
        lo, hi, w = _falloff(f, n_frames)
        out[lo:hi] = np.maximum(out[lo:hi], w)
    return out


def _falloff(frame: int, n_frames: int, sigma: float = FALLOFF_FRAMES) -> tuple[int, int, np.ndarray]:
    """The frames ``[lo, hi)`` a pull at ``frame`` reaches and its Gaussian weights there."""
    reach = int(np.ceil(REACH * sigma))
    lo, hi = max(frame - reach, 0), min(frame + reach + 1, n_frames)
    return lo, hi, np.exp(-0.5 * ((np.arange(lo, hi) - frame) / sigma) ** 2)


def _column_index(columns: slice | np.ndarray) -> np.ndarray:
    return np.arange(columns.start, columns.stop) if isinstance(columns, slice) else np.asarray(columns)


def _same_columns(a: slice | np.ndarray, b: slice | np.ndarray) -> bool:
    return np.array_equal(_column_index(a), _column_index(b))


def phase_frames(spans: list[tuple[int, int]], phases: list[float], times: list[int]) -> tuple[list[int], list[int]]:
    """Where each imposition of a guide pose goes: its sub-action, and the frame at the pose's
    ``phases[i]`` (0..1) within the k-th of ``times[i]`` equal parts of the span ``[a, b)``."""
    owners, frames = [], []
    for i, ((a, b), phase, n) in enumerate(zip(spans, phases, times)):
        owners += [i] * n
        frames += [a + int(round((k + phase) / n * (b - a - 1))) for k in range(n)]
    return owners, frames


def spread_frames(frames: list[int], spans: list[tuple[int, int]], taken: list[int], gap: int,
                  first: AbstractSet[int] = frozenset()) -> list[int | None]:
    """Guide frames at least ``gap`` frames from each other and from ``taken`` (keyed poses'):
    each guide's ``frames[i]``, else the nearest frame of its span ``[a, b)`` that far from the
    rest, else None (its sub-action has no room: the guide is left to condition the denoiser
    without being imputed). Two poses imputed closer than that would have the body jump from one
    to the other (sub-actions done at once share a span). The guides in ``first`` (the user's
    picks) are placed before the others."""
    placed: list[int] = list(taken)
    out: list[int | None] = [None] * len(frames)
    for i in sorted(range(len(frames)), key=lambda i: i not in first):
        (a, b), f = spans[i], frames[i]
        options = np.arange(a, b)
        if placed:
            options = options[np.abs(options[:, None] - np.array(placed)[None]).min(axis=1) >= gap]
        if len(options):
            out[i] = int(options[np.abs(options - f).argmin()])
            placed.append(out[i])
    return out


HOLD_EVERY = 2  # frames between the targets that hold a posture


def held_frames(guide_frames: list[int | None], spans: list[tuple[int, int]], holds: list[bool], taken: list[int],
                gap: int) -> list[tuple[int, int]]:
    """``(sub-action, frame)`` pairs that keep a posture: for each sub-action that ``holds`` one
    (:func:`~pgt2m_engine.text.postures.holds_posture`) and has a guide frame, every
    :data:`HOLD_EVERY`-th frame after it to the end of its span, clear of ``taken`` (keyed
    frames) by ``gap``."""
    out = []
    for i, (f, (_, b), hold) in enumerate(zip(guide_frames, spans, holds)):
        if hold and f is not None:
            out += [(i, t) for t in _every_other(f + HOLD_EVERY, b, taken, gap)]
    return out


def still_frames(spans: list[tuple[int, int]], still: list[bool], taken: list[int], gap: int) -> list[int]:
    """The frames that hold a body still: every :data:`HOLD_EVERY`-th frame of each sub-action
    that stands ``still``, clear of ``taken`` (keyed frames) by ``gap``."""
    return [t for (a, b), s in zip(spans, still) if s for t in _every_other(a, b, taken, gap)]


def _every_other(start: int, stop: int, taken: list[int], gap: int) -> list[int]:
    """Every :data:`HOLD_EVERY`-th frame of ``[start, stop)`` at least ``gap`` from each of ``taken``."""
    return [t for t in range(start, stop, HOLD_EVERY) if all(abs(t - k) >= gap for k in taken)]
