"""Constraints on a generated motion's root (numpy): keyed positions and headings, a ground path,
a loop that closes. Pure functions over *denormalised* feature vectors ``(N, 140)``
(``features.py``), applied to every x0 estimate inside the sampling loop, so the denoiser sees,
and adapts the body to, a trajectory that meets them; after the last step they hold exactly.

The features store the root as velocities in the body's heading frame, so a trajectory is
integrated (:func:`trajectory`), corrected in the world, and turned back into velocities
(:func:`with_trajectory`). Corrections are spread evenly over the frames between two keys
(a constant velocity offset), and the motion before the first key is moved rigidly: a key fixes
where the motion is, not how it starts. Body poses at keyed frames are imposed by imputation
(``sampling/guidance.py``), not here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import Pgt2mError
from ..motion.features import CONTACT_FEATURES
from ..motion.rotations import wrap_angle

START_HEADING = -np.pi / 2  # decode's frame 0 faces -Y (docs/clip-format.md)
TANGENT_SPAN = 0.25  # m: a path's direction is taken over +-this much arc length (ignores sway)
STANDING_SHARE = 0.8  # walking has both feet down on ~20 % of its frames, standing on nearly all


class ConstraintError(Pgt2mError, ValueError):
    """Constraints that cannot be used: the message names the key, the path or the option."""


@dataclass(frozen=True)
class RootKey:
    """Where the root is at ``frame``: ``xy (2,)`` world ground position and/or ``heading``
    (radians, as :func:`~pgt2m_engine.motion.clip_ops.facing_angle`); None leaves it free."""

    frame: int
    xy: np.ndarray | None = None
    heading: float | None = None


@dataclass(frozen=True)
class Placement:
    """Where decoding starts: frame 0's root ground position ``xy (2,)`` and heading."""

    xy: np.ndarray
    heading: float


def trajectory(features: np.ndarray, start: Placement | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Integrated root path ``(N, 2)`` and heading ``(N,)`` of features ``(N, 140)``."""
    start = start or Placement(np.zeros(2), START_HEADING)
    h = start.heading + np.concatenate([[0.0], np.cumsum(features[:-1, 3])])
    vel = _to_world(features[:, 1:3], h)
    pos = start.xy + np.concatenate([np.zeros((1, 2)), np.cumsum(vel[:-1], axis=0)])
    return pos, h


def _to_world(local: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Ground velocities ``(N, 2)`` (left, forward) in the heading frame -> world (x, y)."""
    a = np.pi / 2 + heading  # decode: to_world = yaw(pi/2 + heading), local vector (left, -forward)
    c, s = np.cos(a), np.sin(a)
    x, y = local[:, 0], -local[:, 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def _to_local(world: np.ndarray, heading: np.ndarray) -> np.ndarray:
    a = -(np.pi / 2 + heading)
    c, s = np.cos(a), np.sin(a)
    x = c * world[:, 0] - s * world[:, 1]
    y = s * world[:, 0] + c * world[:, 1]
    return np.stack([x, -y], axis=-1)


def with_trajectory(features: np.ndarray, pos: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """``features`` with their root velocities and heading changes recomputed so they integrate to
    ``pos (N, 2)`` and ``heading (N,)`` (the last frame repeats the step before it)."""
    f = features.copy()
    if len(pos) < 2:
        return f
    nxt_pos = np.concatenate([pos[1:], [2 * pos[-1] - pos[-2]]])
    nxt_h = np.concatenate([heading[1:], [2 * heading[-1] - heading[-2]]])
    f[:, 1:3] = _to_local(nxt_pos - pos, heading)
    f[:, 3] = nxt_h - heading
    return f


def fit_root(features: np.ndarray, keys: list[RootKey]) -> tuple[np.ndarray, Placement]:
    """Features whose root meets every key exactly, and where decoding must start.

    Heading errors, then position errors, are interpolated linearly between keyed frames (held
    before the first and after the last), so the correction is a constant turn rate and velocity
    offset between two keys."""
    n = len(features)
    frames = np.arange(n)
    pos, h = trajectory(features)
    hk = sorted((k for k in keys if k.heading is not None), key=lambda k: k.frame)
    if hk:
        err = np.unwrap(wrap_angle([k.heading - h[k.frame] for k in hk]))
        h = h + np.interp(frames, [k.frame for k in hk], err)
    # the body's own velocities, turned with the corrected headings
    vel = _to_world(features[:, 1:3], h)
    pos = np.concatenate([np.zeros((1, 2)), np.cumsum(vel[:-1], axis=0)])
    pk = sorted((k for k in keys if k.xy is not None), key=lambda k: k.frame)
    if pk:
        err = np.array([np.asarray(k.xy, np.float64) - pos[k.frame] for k in pk])
        at = [k.frame for k in pk]
        pos = pos + np.stack([np.interp(frames, at, err[:, 0]), np.interp(frames, at, err[:, 1])], axis=-1)
    return with_trajectory(features, pos, h), Placement(pos[0].copy(), float(h[0]))


CIRCLE_MIN_TRAVEL = 0.5  # m: a circling span covering less turns on the spot, evenly over its frames


@dataclass(frozen=True)
class TurnTarget:
    """A sub-action's net heading change: from frame ``start`` to frame ``stop - 1`` the body
    turns by ``turn`` radians (counter-clockwise seen from above positive); ``circling``: at a
    rate in proportion to the ground it covers, so its path is a circle (or arc)."""

    start: int
    stop: int
    turn: float
    circling: bool = False


def steer_turns(features: np.ndarray, targets: list[TurnTarget], strength: float = 1.0) -> np.ndarray:
    """Features whose heading changes over each target's span add up to its turn (by ``strength``:
    1 = exactly), the difference spread evenly over the span's frames, so the model's own turning
    keeps its shape and the path curves with the heading. A circling target's heading instead
    changes with the distance each frame covers (constant curvature: the model wanders off a
    circle it was never shown; in place, evenly). Later targets win where spans overlap."""
    f = features.copy()
    for t in targets:
        if t.stop - t.start < 2:
            continue
        rate = f[t.start : t.stop - 1, 3]
        step = np.linalg.norm(f[t.start : t.stop - 1, 1:3], axis=-1)
        if t.circling and step.sum() > CIRCLE_MIN_TRAVEL:
            rate += strength * (t.turn * step / step.sum() - rate)
        else:
            rate += strength * (t.turn - rate.sum()) / len(rate)
    return f


def close_loop(features: np.ndarray) -> np.ndarray:
    """Features of a loop whose heading returns to its start after the last frame: the cycle's
    net turn is spread evenly over its frames, so repeating it does not spiral. A cycle that
    stands (both feet planted on :data:`STANDING_SHARE` of its frames) does not travel either:
    planted feet under a drifting root would have to slide or be pinned against it."""
    f = features.copy()
    f[:, 3] -= f[:, 3].mean()
    if (features[:, CONTACT_FEATURES] > 0.5).all(axis=1).mean() >= STANDING_SHARE:
        f[:, 1:3] -= f[:, 1:3].mean(axis=0)
    return f


@dataclass(frozen=True)
class GroundPath:
    """A path on the ground: ``points (M, 2)`` world x, y (M >= 2, metres) and optional ``times
    (M,)`` seconds (increasing) at which the root passes them."""

    points: np.ndarray
    times: np.ndarray | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.points, np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or not np.all(np.isfinite(p)):
            raise ConstraintError(f"a path is a list of [x, y] points, got an array of shape {p.shape}")
        keep = _distinct(p)
        if keep.sum() < 2:
            raise ConstraintError(f"a path needs at least two distinct points, got {keep.sum()}")
        if self.times is not None:
            t = np.asarray(self.times, np.float64)
            if t.shape != (len(p),) or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0) or t[0] < 0:
                raise ConstraintError("path times must be one per point, increasing, from 0 s")
            object.__setattr__(self, "times", t[keep])
        object.__setattr__(self, "points", p[keep])

    @property
    def lengths(self) -> np.ndarray:
        """Arc length ``(M,)`` at each point."""
        return _arc_lengths(self.points)

    def at(self, s: np.ndarray) -> np.ndarray:
        """Points ``(N, 2)`` at arc lengths ``s (N,)``; past either end the path goes on straight."""
        return _along(self.points, self.lengths, s)


def _along(points: np.ndarray, cum: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points of the polyline ``points (M, 2)`` with arc lengths ``cum (M,)`` at ``s (N,)``,
    extended straight past both ends."""
    out = np.stack([np.interp(s, cum, points[:, 0]), np.interp(s, cum, points[:, 1])], axis=-1)
    for mask, base, d, over in ((s < 0, points[0], points[1] - points[0], s),
                                (s > cum[-1], points[-1], points[-1] - points[-2], s - cum[-1])):
        if np.any(mask):
            out[mask] = base + over[mask, None] * d / np.linalg.norm(d)
    return out


def _distinct(points: np.ndarray) -> np.ndarray:
    """``(M,)`` mask of the points that differ from the one before (a standing root repeats)."""
    return np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-6])


def _arc_lengths(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def _tangent(points: np.ndarray, cum: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Direction angle ``(N,)`` of a polyline at arc lengths ``s``, over +-TANGENT_SPAN."""
    d = _along(points, cum, s + TANGENT_SPAN) - _along(points, cum, s - TANGENT_SPAN)
    return np.arctan2(d[:, 1], d[:, 0])


def follow_path(features: np.ndarray, path: GroundPath, fps: float) -> tuple[np.ndarray, Placement, float]:
    """Features whose root runs along ``path``, and where decoding starts; also how far (m) the
    motion runs past the path's end (0 when it fits).

    Without times the root covers the path at the motion's own speed (the text decides walk or
    run): frame ``t`` is at the arc length the generated root has travelled by then. With times
    it passes each point at its time. The body keeps its facing relative to its direction of
    travel (walking backwards stays backwards): the heading turns by the angle between the path's
    direction and the generated trajectory's, both taken at the same arc length."""
    n = len(features)
    gen_pos, gen_h = trajectory(features)
    s_gen = _arc_lengths(gen_pos)
    cum = path.lengths
    s = s_gen if path.times is None else np.interp(np.arange(n) / fps, path.times, cum)
    pos = path.at(s)
    if s_gen[-1] > 2 * TANGENT_SPAN:
        moving = _distinct(gen_pos)
        turn = _tangent(path.points, cum, s) - _tangent(gen_pos[moving], s_gen[moving], s_gen)
    else:  # the motion stays in place: face along the path where it starts
        turn = _tangent(path.points, cum, s[:1]) - gen_h[0] + np.zeros(n)
    h = gen_h + np.unwrap(wrap_angle(turn))
    return with_trajectory(features, pos, h), Placement(pos[0].copy(), float(h[0])), float(max(s[-1] - cum[-1], 0.0))
