"""What holds the body up: the floor, a seat, or a jump's own momentum for a moment.

Motion captured on a support above the floor (CMU's playground: a platform, a bar) keeps the body
at that height once the support is gone: a seated pose 1.4 m in the air. Here every frame is held
by something a scene has:

- the floor, under the lowest part of the body (soles, knees, hands, pelvis);
- a seat of a given height, under the pelvis, while the body sits: the pelvis is well behind
  the feet (no balance over them) with the thighs near horizontal;
- nothing, for a jump: airborne at most :data:`MAX_AIRBORNE_SECONDS` between a take-off and a
  landing the clip shows.

Every other frame off the floor is lowered onto it. The drop follows the body's own clearance,
which is continuous, so it jumps by no more than the 3 cm a body may hover at the ends of a
lowered run; the seat's share is eased in and out with how seated the body is.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import defaults
from .clip import MotionClip
from .frames import runs
from .skeleton import FOOT_JOINTS, JOINT_INDEX, NUM_JOINTS, SOLE_HEIGHT

MAX_AIRBORNE_SECONDS = 0.6  # a 0.44 m rise of the body's centre: a high jump from standing
TOUCH = 0.03  # m: a lowest point this close to the floor is on it
EDGE_TOUCH = 0.01  # m: a clip's first frame this far up has no take-off in the clip to explain it
EDGE_EASE_SECONDS = 0.5  # the drop at the first frame eases out over this long
PELVIS_ABOVE_SEAT = 0.10  # m: the pelvis joint above the surface a person sits on (SMPL's hip centre)
# a body sits where its pelvis is this far behind the feet (m, on the ground) with its thighs
# within these angles of horizontal and its torso within these of vertical (degrees); fully
# seated at the second value of each (a body lying down or in a plank has a level torso)
_BEHIND = (0.12, 0.25)
_THIGH = (55.0, 35.0)
_TORSO = (60.0, 40.0)

_J = JOINT_INDEX
_OTHER_JOINTS = np.setdiff1d(np.arange(NUM_JOINTS), FOOT_JOINTS)


def clearance(positions: np.ndarray) -> np.ndarray:
    """``(F,)`` height (m) of the body's lowest point above z = 0, from joint positions
    ``(F, 22, 3)``: the soles under the foot joints, the joint centres elsewhere."""
    soles = positions[:, FOOT_JOINTS, 2] - SOLE_HEIGHT
    return np.minimum(soles.min(axis=1), positions[:, _OTHER_JOINTS, 2].min(axis=1))


def unsupported(lowest: np.ndarray, fps: float) -> np.ndarray:
    """``(F,)`` True on frames off the floor that no jump explains: runs of ``lowest (F,)`` above
    :data:`TOUCH` longer than :data:`MAX_AIRBORNE_SECONDS`, or without the take-off or the
    landing in the clip (a run at its first or last frame)."""
    out = np.zeros(len(lowest), bool)
    for a, b in zip(*runs(lowest > TOUCH)):
        if b - a > MAX_AIRBORNE_SECONDS * fps or a == 0 or b == len(lowest):
            out[a:b] = True
    return out


def _start_drop(lowest: np.ndarray, fps: float) -> np.ndarray:
    """``(F,)`` the drop that puts a clip's first frame within :data:`EDGE_TOUCH` of the floor (a
    take-off before frame 0 is not in the clip): its clearance there, eased out over
    :data:`EDGE_EASE_SECONDS`, never more than a frame's own clearance."""
    if lowest[0] <= EDGE_TOUCH:
        return np.zeros(len(lowest))
    ease = 1.0 - _smoothstep(np.arange(len(lowest)) / max(EDGE_EASE_SECONDS * fps, 1.0), 0.0, 1.0)
    return np.minimum(lowest[0] * ease, np.maximum(lowest, 0.0))


def _smoothstep(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def seatedness(positions: np.ndarray) -> np.ndarray:
    """``(F,)`` in [0, 1]: how much the body sits (1: pelvis behind the feet, thighs level, torso
    upright) from ``positions (F, 22, 3)``; a squat keeps its pelvis over its feet and a body lying
    down keeps its torso level: both score 0."""
    ankles = positions[:, [_J["left_ankle"], _J["right_ankle"]]].mean(axis=1)
    pelvis = positions[:, _J["pelvis"]]
    hips = positions[:, [_J["left_hip"], _J["right_hip"]]]
    knees = positions[:, [_J["left_knee"], _J["right_knee"]]]
    # "behind": along the direction the knees point from the hips, on the ground
    forward = (knees - hips)[..., :2].mean(axis=1)
    forward /= np.maximum(np.linalg.norm(forward, axis=-1, keepdims=True), 1e-6)
    behind = np.einsum("fi,fi->f", (ankles - pelvis)[:, :2], forward)
    thigh = knees - hips
    pitch = np.degrees(np.arcsin(np.clip(-thigh[..., 2] / np.maximum(np.linalg.norm(thigh, axis=-1), 1e-6), -1, 1))).max(axis=1)
    torso = positions[:, _J["spine3"]] - pelvis
    lean = np.degrees(np.arccos(np.clip(torso[:, 2] / np.maximum(np.linalg.norm(torso, axis=-1), 1e-6), -1, 1)))
    return _smoothstep(behind, *_BEHIND) * _smoothstep(-pitch, -_THIGH[0], -_THIGH[1]) * _smoothstep(-lean, -_TORSO[0], -_TORSO[1])


def support_drop(positions: np.ndarray, fps: float, seat_height: float | None = defaults.SEAT_HEIGHT) -> np.ndarray:
    """``(F,)`` how far (m) to lower the root at each frame of ``positions (F, 22, 3)`` (negative:
    raise it) so the body is held: unsupported frames onto the floor, seated ones with the pelvis
    :data:`PELVIS_ABOVE_SEAT` over a seat at ``seat_height`` (None: no seat, the floor holds
    everything) where the legs let it go that low."""
    lowest = clearance(positions)
    drop = np.maximum(np.where(unsupported(lowest, fps), lowest, 0.0), _start_drop(lowest, fps))
    if seat_height is not None:
        sits = seatedness(positions)
        to_seat = np.minimum(positions[:, _J["pelvis"], 2] - PELVIS_ABOVE_SEAT - seat_height, np.maximum(lowest, 0.0))
        drop = (1.0 - sits) * drop + sits * to_seat
    return drop


def supported(clip: MotionClip, seat_height: float | None = defaults.SEAT_HEIGHT) -> MotionClip:
    """``clip`` moved up or down frame by frame so every frame is held (:func:`support_drop`)."""
    drop = support_drop(clip.positions(), clip.fps, seat_height)
    if not drop.any():
        return clip
    root = clip.root_translation.copy()
    root[:, 2] -= drop
    return replace(clip, root_translation=root)


def grounded_start(clip: MotionClip) -> MotionClip:
    """``clip`` with its first frame on the floor (within :data:`EDGE_TOUCH`), the drop eased out
    over :data:`EDGE_EASE_SECONDS`: an imported take whose first frame floats above the floor its
    other frames stand on (or below it: raised the same way)."""
    lowest = clearance(clip.positions())
    drop = _start_drop(lowest, clip.fps) - _start_drop(-lowest, clip.fps)
    if not drop.any():
        return clip
    root = clip.root_translation.copy()
    root[:, 2] -= drop
    return replace(clip, root_translation=root)

