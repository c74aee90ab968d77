"""Could it pass for motion capture? Four physical measures of a motion, the same for real and
generated clips (docs/realism.md).

Positions are joint positions ``(F, 22, 3)`` in metres, Z up, the floor at z = 0; ``fps`` their
frame rate. The measures:

- foot skating: the share of contact frames (a toe joint within 5 cm of the floor on two frames
  in a row) whose toe moves faster than 0.25 m/s along the ground;
- pops: the 99.9th percentile and the largest of every joint's frame-to-frame velocity change
  (m/s), over all joints and frames;
- frame-0 feet: how far the lower sole is above the floor at frame 0 (m);
- floating: the longest run (s) with the body's lowest point 0.3 m or more above the floor.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..motion.kinematics import velocity_changes
from ..motion.skeleton import FOOT_JOINTS, JOINT_INDEX, SOLE_HEIGHT
from ..motion.frames import runs
from ..motion.support import clearance

TOES = np.array([JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]])
CONTACT_HEIGHT = 0.05  # m
SKATE_SPEED = 0.25  # m/s
POP_PERCENTILE = 99.9
FLOAT_HEIGHT = 0.3  # m


def toe_skating(positions: np.ndarray, fps: float) -> tuple[int, int]:
    """(sliding, contact) frame counts of the two toes: a corpus's share is the ratio of sums."""
    toes = positions[:, TOES]
    low = toes[..., 2] < CONTACT_HEIGHT
    contact = low[1:] & low[:-1]
    speed = np.linalg.norm(np.diff(toes[..., :2], axis=0), axis=-1) * fps
    return int((contact & (speed > SKATE_SPEED)).sum()), int(contact.sum())


def frame0_feet(positions: np.ndarray) -> float:
    """Height (m) of the lower sole above the floor at frame 0."""
    return float((positions[0, FOOT_JOINTS, 2] - SOLE_HEIGHT).min())


def longest_float(positions: np.ndarray, fps: float) -> float:
    """The longest run (s) of frames whose lowest point is :data:`FLOAT_HEIGHT` or more up."""
    starts, stops = runs(clearance(positions) >= FLOAT_HEIGHT)
    return float((stops - starts).max() / fps) if len(starts) else 0.0


@dataclass(frozen=True)
class PhysicsReport:
    """The measures over a set of clips: ``skating`` (share), ``pop_p999`` and ``pop_max`` (m/s),
    ``frame0_over_3cm`` and ``floating_over_0_6s`` (clips), ``clips``."""

    skating: float
    pop_p999: float
    pop_max: float
    frame0_over_3cm: int
    floating_over_0_6s: int
    clips: int

    def as_dict(self) -> dict:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def physics_report(clips: list[tuple[np.ndarray, float]]) -> PhysicsReport:
    """:class:`PhysicsReport` of ``(positions, fps)`` pairs."""
    if not clips:
        raise ValueError("no clips to measure")
    slide = contact = 0
    changes, f0, floating = [], 0, 0
    for pos, fps in clips:
        s, c = toe_skating(pos, fps)
        slide, contact = slide + s, contact + c
        if len(pos) > 2:
            changes.append(velocity_changes(pos, fps).ravel())
        f0 += frame0_feet(pos) > 0.03
        floating += longest_float(pos, fps) > 0.6
    flat = np.concatenate(changes) if changes else np.zeros(1)
    return PhysicsReport(slide / max(contact, 1), float(np.percentile(flat, POP_PERCENTILE)), float(flat.max()),
                         int(f0), int(floating), len(clips))
