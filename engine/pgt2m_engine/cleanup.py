"""Foot contact cleanup for generated motion: planted feet stay put, no sole goes under the floor.

Diffusion output slides its feet while they should be planted and lets them sink into the ground
by a few centimetres. :func:`fix_feet` finds the frames where each foot joint (ankle, toe) is
planted (:func:`detect_contacts`), pins it to one spot for each contact, fades the pin in and out
at the contact's edges and moves the legs there with an analytic two-bone IK (eased near full
reach). A contact over which the generated foot drifts far (the model's contact channel can stay
on for seconds while the body shuffles round) is split into several pins, and the foot steps
from one to the next instead of sliding or being held metres behind the body. A foot under the
ground is lifted out of it as a whole (ankle and toe together, keeping its pitch: the data's
planted ankles sit a few centimetres above the rest pose's sole height, so forcing each joint
down to :data:`~pgt2m_engine.motion.skeleton.SOLE_HEIGHT` would tip the foot). Only
leg rotations change (and the root height where the body itself sits below the floor or a planted
foot is out of reach); the upper body and the pelvis orientation are left exactly as they were.

:func:`foot_skate` and :func:`penetration` measure the two artefacts (tests and quality probes).

Foot joints and contact arrays follow :data:`~pgt2m_engine.motion.skeleton.FOOT_JOINTS`: columns are
left ankle, right ankle, left toe, right toe; the ground is z = 0 (docs/clip-format.md).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .motion.clip import GENERATED_FPS, MotionClip
from .motion.features import CONTACT_HEIGHT, CONTACT_SPEED
from .motion.kinematics import forward_kinematics, velocity_changes
from .motion.rotations import qconj, qmul, qrot, quat_between
from .motion.skeleton import FOOT_JOINTS, JOINT_INDEX, NUM_JOINTS, PARENTS, SOLE_HEIGHT
from .motion.frames import ramp_max, runs
from .motion.pops import eased_rotations

# The model's contact channel is trusted up to this sole height: generated feet often hover a
# little while they slide, and such a foot is still planted (pinned where it hovers).
PREDICTED_CONTACT_HEIGHT = 0.10
# A sole within CONTACT_HEIGHT of the ground moving slower than this (m/s) is a planted foot that
# slides, whatever the contact channel says: generated feet slide at 0.3-1 m/s, while a real
# swing foot is that close to the ground only at lift-off and landing, moving faster.
SLIDING_SPEED = 1.0
# Contact flags flicker: gaps up to this many frames inside a contact are closed, and contacts
# shorter than MIN_CONTACT frames (a foot brushing the floor mid-swing) are dropped.
MAX_GAP = 2
MIN_CONTACT = 3
# One pin holds a joint over at most this much of its own travel (m, on the ground plane). The
# model's contact channel can stay on for seconds while a foot drifts (shuffling through a turn, a
# long bow): one pin at the median of such a contact would drag the leg out straight towards a
# spot metres away, so the contact is split into pins this far apart, and the foot steps from one
# to the next over STEP_FRAMES frames.
PIN_SPAN = 0.25
STEP_FRAMES = 4
# A foot moving between two pins is lifted on an arc this high per metre of the step, at most
# MAX_STEP_LIFT: it steps rather than slides.
STEP_LIFT, MAX_STEP_LIFT = 0.3, 0.06
# Pins fade in/out over this long before and after each contact, so the foot never jumps.
BLEND_SECONDS = 0.15
# Root height corrections (raising a sunken body, lowering for reach) ramp over this long.
ROOT_RAMP_SECONDS = 0.25
# The IK never stretches a leg beyond this fraction of its length (or the clip's own extension
# where that is larger): a fully straight knee has no defined bend plane and pops.
REACH = 0.995
# The hip-ankle distance eases into the reach limit over its last this fraction (soft IK).
SOFT_REACH = 0.04
# At most this much the pelvis is lowered so a planted foot can be reached.
MAX_PELVIS_DROP = 0.04
# Below this distance of the knee from the hip-ankle line (m), the bend plane is taken more and
# more from the thigh's forward direction rather than the noisy, nearly straight original.
POLE_BLEND = 0.02

# A leg the IK swings through a near-straight knee can snap between frames. Where a cleaned knee's
# velocity changes by POP_EXCESS m/s more than the raw one's did, the leg rotations and root
# height are eased towards their own average over POP_SMOOTH frames either side. (A pinned foot
# stopping is meant: the feet are not judged.)
POP_EXCESS = 2.5  # m/s: pinning a sliding foot itself changes a knee's velocity by up to 2.1 (tests' procedural walk)
POP_SMOOTH = 2

# (hip, knee, ankle, toe) joint indices of the left and right leg; leg i's ankle and toe are
# columns i and i + 2 of a contact array.
LEGS = tuple(
    tuple(JOINT_INDEX[f"{side}_{part}"] for part in ("hip", "knee", "ankle", "foot")) for side in ("left", "right")
)
KNEES = [knee for _, knee, _, _ in LEGS]
# joints other than the feet: they cannot be lifted by the legs, so the root is raised for them
BODY_JOINTS = np.setdiff1d(np.arange(NUM_JOINTS), FOOT_JOINTS)
_UP = np.array([0.0, 0.0, 1.0])
_FORWARD = np.array([0.0, -1.0, 0.0])


def detect_contacts(
    positions: np.ndarray, predicted: np.ndarray | None = None, fps: float = GENERATED_FPS
) -> np.ndarray:
    """Contact flags ``(F, 4)`` (bool) of the foot joints of ``positions (F, 22, 3)``.

    A joint is in contact where its sole is near the ground and it moves slowly (the rule the
    training labels used, :func:`pgt2m_engine.motion.features.foot_contacts`, in m/s so any ``fps``
    works), or, given the model's contact channel ``predicted (F, 4)`` (probabilities) and so
    generated motion, where the model says so (> 0.5) and the sole is within
    :data:`PREDICTED_CONTACT_HEIGHT` of the ground, or the sole is near the ground and slower than
    :data:`SLIDING_SPEED`: a generated foot that slides is still planted. Gaps of up to :data:`MAX_GAP` frames
    are then filled and contacts shorter than :data:`MIN_CONTACT` frames dropped.
    """
    feet = np.asarray(positions, dtype=np.float64)[:, FOOT_JOINTS]
    height = feet[..., 2] - SOLE_HEIGHT
    speed = np.zeros(height.shape)
    if len(feet) > 1:
        speed[1:] = np.linalg.norm(np.diff(feet, axis=0), axis=-1) * fps
        speed[0] = speed[1]
    contact = (height < CONTACT_HEIGHT) & (speed < (SLIDING_SPEED if predicted is not None else CONTACT_SPEED * GENERATED_FPS))
    if predicted is not None:
        contact |= (np.asarray(predicted) > 0.5) & (height < PREDICTED_CONTACT_HEIGHT)
    for k in range(contact.shape[1]):
        starts, stops = runs(contact[:, k])
        for stop, start in zip(stops[:-1], starts[1:]):
            if start - stop <= MAX_GAP:
                contact[stop:start, k] = True
    return _drop_short(contact)


def _drop_short(contacts: np.ndarray) -> np.ndarray:
    """``contacts (F, 4)`` without the contacts shorter than :data:`MIN_CONTACT` frames (in place)."""
    for k in range(contacts.shape[1]):
        for start, stop in zip(*runs(contacts[:, k])):
            if stop - start < MIN_CONTACT:
                contacts[start:stop, k] = False
    return contacts


def fix_feet(clip: MotionClip, contacts: np.ndarray | None = None) -> MotionClip:
    """The clip with planted feet pinned and no foot under the ground.

    Args:
        clip: the motion to clean.
        contacts: ``(F, 4)`` contact flags of the foot joints (e.g. :func:`detect_contacts` with
            the model's contact channel); detected from the clip's own positions when omitted.

    Returns:
        A new clip with the same metadata. Its forward kinematics hold each contact's ankle (and
        toe) at one spot (the contact's median position, the foot lifted out of the ground; a
        contact the foot drifts through is split into steps, :data:`PIN_SPAN`) and
        put every sole at or above z = 0. Only the hip, knee and ankle rotations change, and the
        root height where the body must be raised (joints other than the feet below the ground)
        or slightly lowered (a planted foot out of the leg's reach).
    """
    pos, glob = forward_kinematics(clip.rotations, clip.root_translation, clip.rest_offsets, PARENTS)
    F = clip.num_frames
    contacts = detect_contacts(pos, fps=clip.fps) if contacts is None else np.asarray(contacts, dtype=bool)
    if contacts.shape != (F, len(FOOT_JOINTS)):
        raise ValueError(f"contacts must have shape ({F}, {len(FOOT_JOINTS)}), got {contacts.shape}")
    ramp = max(1, round(ROOT_RAMP_SECONDS * clip.fps))

    # (1) a body below the floor cannot be fixed by bending legs: raise the root for those frames
    clearance = pos[:, BODY_JOINTS, 2].min(axis=1)
    raise_by = ramp_max(np.maximum(0.0, -clearance), ramp)
    raised = pos + raise_by[:, None, None] * _UP
    # (2) one pin per contact (or per piece of a drifting one), from the feet lifted out of the ground
    raised_feet = _lifted_feet(raised)
    contacts = _split_drifting(raised_feet, contacts)
    hold = _holds(contacts, max(1, round(BLEND_SECONDS * clip.fps)))
    foot_lengths = np.linalg.norm(clip.rest_offsets[[toe for *_, toe in LEGS]], axis=-1)
    pins = _pins(raised_feet, contacts, foot_lengths)
    # lower the pelvis a little where a pinned ankle is beyond the leg's reach, never so far that
    # the rest of the body goes under the floor
    drop = np.zeros(F)
    for leg in range(len(LEGS)):
        target = _ankle_target(raised_feet, pins, hold, leg, clip.rest_offsets)
        drop = np.maximum(drop, _reach_drop(raised[:, LEGS[leg][0]], target, _reach_limit(pos, leg, clip.rest_offsets)))
    offset = np.maximum(raise_by - ramp_max(drop, ramp), -clearance)

    shifted = pos + offset[:, None, None] * _UP
    feet = _lifted_feet(shifted)
    new = shifted.copy()
    rotations = clip.rotations.copy()
    for leg, (hip, knee, ankle, toe) in enumerate(LEGS):
        # (3) and (4): targets faded in and out around the contacts, reached by the leg
        target = _ankle_target(feet, pins, hold, leg, clip.rest_offsets)
        forward = qrot(glob[:, hip], np.broadcast_to(_FORWARD, (F, 3)))
        new[:, knee], new[:, ankle] = _two_bone(
            shifted[:, hip], shifted[:, knee], shifted[:, ankle], target, forward,
            _reach_limit(pos, leg, clip.rest_offsets),
            np.linalg.norm(clip.rest_offsets[knee]), np.linalg.norm(clip.rest_offsets[ankle]),
        )
        k = leg + 2
        foot = pos[:, toe] - pos[:, ankle]
        new[:, toe] = _place_toe(new[:, ankle], foot, pins[:, k], hold.joint(k), forward)
        # (5) rotations that carry the old leg onto the new joint positions
        _leg_rotations(rotations, glob, pos, new, leg)
    root = clip.root_translation.copy()
    root[:, 2] += offset
    blend = max(1, round(BLEND_SECONDS * clip.fps))
    # per leg: a foot joint planted, or its pin fading in or out
    held = np.stack([ramp_max((contacts[:, leg] | contacts[:, leg + 2]).astype(np.float64), blend) for leg in (0, 1)], axis=1)
    return _without_new_pops(replace(clip, rotations=rotations, root_translation=root), pos, held)


def fix_feet_cyclic(clip: MotionClip, contacts: np.ndarray, offset: np.ndarray, pad: int = 20) -> MotionClip:
    """:func:`fix_feet` for one cycle of a loop whose next cycle starts ``offset (3,)`` further on:
    cleaned with ``pad`` frames of the cycle before and after it, so a contact across the seam is
    one contact and the cycle's end still runs into its start."""
    n = clip.num_frames
    pad = min(pad, n - 1)
    shift = np.r_[np.asarray(offset, np.float64)[:2], 0.0]
    rot = np.concatenate([clip.rotations[n - pad :], clip.rotations, clip.rotations[:pad]])
    root = np.concatenate([clip.root_translation[n - pad :] - shift, clip.root_translation, clip.root_translation[:pad] + shift])
    flags = np.concatenate([contacts[n - pad :], contacts, contacts[:pad]])
    fixed = fix_feet(replace(clip, rotations=rot, root_translation=root), flags)
    return fixed.slice(pad, pad + n)


def foot_skate(positions: np.ndarray, contacts: np.ndarray, fps: float = GENERATED_FPS) -> float:
    """Mean horizontal speed (m/s) of the foot joints of ``positions (F, 22, 3)`` between
    consecutive frames that are both in contact (``contacts (F, 4)``); 0 without contacts."""
    feet = np.asarray(positions, dtype=np.float64)[:, FOOT_JOINTS, :2]
    speed = np.linalg.norm(np.diff(feet, axis=0), axis=-1) * fps
    c = np.asarray(contacts, dtype=bool)
    both = c[1:] & c[:-1]
    return float(speed[both].mean()) if both.any() else 0.0


def penetration(positions: np.ndarray) -> float:
    """Deepest point below the ground (m, >= 0) of ``positions (F, 22, 3)``: the soles of the
    foot joints and the centres of the other joints."""
    positions = np.asarray(positions, dtype=np.float64)
    soles = positions[:, FOOT_JOINTS, 2] - SOLE_HEIGHT
    return float(max(0.0, -soles.min(), -positions[:, BODY_JOINTS, 2].min()))


def _smoothstep(x: np.ndarray | float) -> np.ndarray | float:
    return x * x * (3.0 - 2.0 * x)


def _without_new_pops(clean: MotionClip, raw: np.ndarray, held: np.ndarray) -> MotionClip:
    """``clean`` with the knee pops the cleanup made, and ``raw (F, 22, 3)`` (the positions before
    it) did not have, eased out: on the frames where a leg is ``held (F, 2)`` (> 0: a foot
    joint planted or its pin fading), its hip, knee and ankle rotations averaged over ``POP_SMOOTH`` frames either side,
    blended in around each such frame (the root raised where that puts a sole into the floor).
    A swing leg is the model's own and is left as it is."""
    F = clean.num_frames
    if F < 3:
        return clean
    rot, root = clean.rotations.copy(), clean.root_translation.copy()
    ramp = max(1, round(ROOT_RAMP_SECONDS * clean.fps))
    for _ in range(3):  # easing one pop can leave a smaller one beside it
        now = forward_kinematics(rot, root, clean.rest_offsets, PARENTS)[0]
        excess = velocity_changes(now[:, KNEES], clean.fps) - velocity_changes(raw[:, KNEES], clean.fps)
        bad = np.r_[np.zeros((1, 2), bool), excess > POP_EXCESS, np.zeros((1, 2), bool)]
        if not bad.any():
            break
        for leg in np.flatnonzero(bad.any(axis=0)):
            joints = list(LEGS[leg][:3])
            weight = (ramp_max(bad[:, leg].astype(np.float64), POP_SMOOTH + 1) * (held[:, leg] > 0))[:, None, None]
            rot[:, joints] = eased_rotations(rot[:, joints], weight, POP_SMOOTH)
        # a sole the easing put into the floor lifts the body, eased in and out as in step (1)
        soles = forward_kinematics(rot, root, clean.rest_offsets, PARENTS)[0][:, FOOT_JOINTS, 2] - SOLE_HEIGHT
        root[:, 2] += ramp_max(np.maximum(0.0, -soles.min(axis=1)), ramp)
    return replace(clean, rotations=rot, root_translation=root)


def _lifted_feet(positions: np.ndarray) -> np.ndarray:
    """The foot joints ``(F, 4, 3)`` of ``positions (F, 22, 3)``, each foot (ankle and toe
    together, so it keeps its pitch) lifted just out of the ground where a sole is below it."""
    feet = positions[:, FOOT_JOINTS].copy()
    soles = feet[..., 2] - SOLE_HEIGHT
    for leg in range(len(LEGS)):
        feet[:, [leg, leg + 2], 2] += np.maximum(0.0, -np.minimum(soles[:, leg], soles[:, leg + 2]))[:, None]
    return feet


def _split_drifting(feet: np.ndarray, contacts: np.ndarray) -> np.ndarray:
    """``contacts (F, 4)`` with every contact over which a foot of ``feet (F, 4, 3)`` (its ankle
    or its toe) travels more than :data:`PIN_SPAN` split into pieces that travel less,
    :data:`STEP_FRAMES` frames apart: the foot steps between them as a whole, both joints at once.
    Pieces shorter than :data:`MIN_CONTACT` frames are dropped."""
    out = contacts.copy()
    for leg in range(len(LEGS)):
        joints = [leg, leg + 2]
        planted = contacts[:, joints].any(axis=1)
        for start, stop in zip(*runs(planted)):
            xy, first = feet[start:stop][:, joints, :2], 0
            while first < stop - start:  # one piece a pass: where it first travels too far, a step
                over = np.flatnonzero(np.linalg.norm(xy[first:] - xy[first], axis=-1).max(axis=-1) > PIN_SPAN)
                if not over.size:
                    break
                i = first + int(over[0])
                out[start + i : min(start + i + STEP_FRAMES, stop), joints] = False
                first = i + STEP_FRAMES
    return _drop_short(out)


@dataclass(frozen=True)
class _Holds:
    """How the contacts of ``(F, 4)`` foot joints hold them, per frame and joint ``(F, 4)``:
    ``prev`` and ``next`` the contact frames before and after (each the other where one is
    missing; the frame itself in contact), ``frac`` how far the pin's correction has gone from
    ``prev``'s to ``next``'s (eased), ``weight`` how much a contact holds (1 in contact, easing
    to 0 over the blend frames either side; 1 through a step, a gap too short to ease out and in)
    and ``lift`` the arc (0..1) a step's foot follows."""

    prev: np.ndarray
    next: np.ndarray
    frac: np.ndarray
    weight: np.ndarray
    lift: np.ndarray

    def joint(self, k: int) -> "_Holds":
        return _Holds(self.prev[:, k], self.next[:, k], self.frac[:, k], self.weight[:, k], self.lift[:, k])


def _holds(contacts: np.ndarray, blend: int) -> _Holds:
    """How ``contacts (F, 4)`` hold their joints, easing in and out over ``blend`` frames."""
    F = contacts.shape[0]
    idx = np.arange(F)[:, None]
    prev = np.maximum.accumulate(np.where(contacts, idx, -1), axis=0)
    nxt = np.minimum.accumulate(np.where(contacts, idx, F)[::-1], axis=0)[::-1]
    dist = np.minimum(np.where(prev >= 0, idx - prev, F + blend), np.where(nxt < F, nxt - idx, F + blend))
    weight = _smoothstep(np.clip(1.0 - dist / (blend + 1), 0.0, 1.0))
    both = (prev >= 0) & (nxt < F) & (nxt > prev)
    u = np.where(both, (idx - prev) / np.maximum(nxt - prev, 1), 0.0)
    frac = np.where(both, _smoothstep(u), (prev < 0).astype(float))
    # a gap too short for the hold to fade out and back in is a step from one pin to the next
    step = both & (nxt - prev <= 2 * (blend + 1))
    weight = np.where(step, 1.0, weight)
    lift = np.where(step, np.sin(np.pi * u), 0.0)
    prev, nxt = np.where(prev >= 0, prev, nxt), np.where(nxt < F, nxt, prev)
    return _Holds(np.clip(prev, 0, F - 1), np.clip(nxt, 0, F - 1), frac, weight, lift)


def _pins(feet: np.ndarray, contacts: np.ndarray, foot_lengths: np.ndarray) -> np.ndarray:
    """Where each foot joint is pinned ``(F, 4, 3)`` at the frames of its contacts: the median
    position over the contact in ``feet (F, 4, 3)`` (elsewhere ``feet`` itself). A toe
    planted while its ankle is sits ``foot_lengths (2,)`` (per leg) from the ankle's pin, so
    neither has to jump when the other lands or lifts."""
    pins = feet.copy()
    for k in range(feet.shape[1]):
        for start, stop in zip(*runs(contacts[:, k])):
            pins[start:stop, k] = np.median(feet[start:stop, k], axis=0)
    for leg, length in enumerate(foot_lengths):
        a, t = leg, leg + 2
        for start, stop in zip(*runs(contacts[:, t])):
            both = np.flatnonzero(contacts[start:stop, a])
            if both.size:
                anchor = pins[start + both[0], a]
                pins[start:stop, t] = anchor + length * _unit(pins[start:stop, t] - anchor)
    return pins


def _pinned(free: np.ndarray, pin: np.ndarray, hold: _Holds) -> np.ndarray:
    """A joint's path ``free (F, 3)`` held at ``pin (F, 3)`` (valid at contact frames) while in
    contact; around a contact its own path moved by the correction the contact needed at its edge,
    fading with the hold's weight, so the joint leaves (and approaches) the pinned spot at its own
    speed. Between two contacts the correction goes over from the one to the other, so a short
    step between two pins has no jump."""
    before, after = pin[hold.prev] - free[hold.prev], pin[hold.next] - free[hold.next]
    return free + hold.weight[:, None] * (before + hold.frac[:, None] * (after - before))


def _step_lift(pin: np.ndarray, hold: _Holds) -> np.ndarray:
    """How high ``(F,)`` a joint is lifted while it steps between two of its pins ``(F, 3)``."""
    stride = np.linalg.norm(pin[hold.next, :2] - pin[hold.prev, :2], axis=-1)
    return hold.lift * np.minimum(STEP_LIFT * stride, MAX_STEP_LIFT)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _ankle_target(feet: np.ndarray, pins: np.ndarray, hold: _Holds, leg: int, rest: np.ndarray) -> np.ndarray:
    """Where leg ``leg``'s ankle should go ``(F, 3)``: its path in ``feet (F, 4, 3)`` pinned by
    its contacts, then swung about the toe's target to the foot's length from it wherever the toe
    is planted (so the toe can stay, e.g. heel off), and fading out of that around the toe's
    contacts unless the ankle is planted itself (a landing heel is not dragged by a toe that is
    still coming down); never with the sole below the ground."""
    a, t = leg, leg + 2
    target = _pinned(feet[:, a], pins[:, a], hold.joint(a))
    toe = _pinned(feet[:, t], pins[:, t], hold.joint(t))
    weight = hold.weight
    pivot = toe + np.linalg.norm(rest[LEGS[leg][3]]) * _unit(target - toe)
    toe_planted = weight[:, t] >= 1.0
    swing = weight[:, t] * np.where(toe_planted, 1.0, 1.0 - weight[:, a])
    target = target + swing[:, None] * (pivot - target)
    # the foot steps as a whole (its toe follows the ankle), lifted once for either joint's step
    target[:, 2] += np.maximum(_step_lift(pins[:, a], hold.joint(a)), _step_lift(pins[:, t], hold.joint(t)))
    target[:, 2] = np.maximum(target[:, 2], SOLE_HEIGHT[a])
    return target


def _reach_limit(positions: np.ndarray, leg: int, rest: np.ndarray) -> np.ndarray:
    """Longest hip-ankle distance ``(F,)`` the IK may use: :data:`REACH` of the leg's length, or
    the clip's own extension where that is longer (so an untouched leg stays untouched)."""
    hip, knee, ankle, _ = LEGS[leg]
    own = np.linalg.norm(positions[:, ankle] - positions[:, hip], axis=-1)
    return np.maximum(REACH * (np.linalg.norm(rest[knee]) + np.linalg.norm(rest[ankle])), own)


def _reach_drop(hip: np.ndarray, target: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """How far ``(F,)`` the pelvis must come down (up to :data:`MAX_PELVIS_DROP`) for a hip
    ``(F, 3)`` to reach its ankle target ``(F, 3)`` within ``limit (F,)``."""
    horizontal = np.linalg.norm(target[:, :2] - hip[:, :2], axis=-1)
    room = np.sqrt(np.maximum(limit**2 - horizontal**2, 0.0))
    return np.clip(hip[:, 2] - target[:, 2] - room, 0.0, MAX_PELVIS_DROP)


def _two_bone(
    hip: np.ndarray,
    knee: np.ndarray,
    ankle: np.ndarray,
    target: np.ndarray,
    forward: np.ndarray,
    limit: np.ndarray,
    thigh: float,
    shin: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Analytic two-bone IK: new knee and ankle positions ``(F, 3)`` each.

    ``hip, knee, ankle`` are the leg's current joints, ``target`` the wanted ankle, all ``(F, 3)``;
    the hip-ankle distance is clamped to ``limit (F,)``. The knee stays in the leg's own bend
    plane (the side of the hip-ankle line it was on), turning towards ``forward (F, 3)`` (the
    thigh's front) as the original leg gets straight and its plane ill-defined.
    """
    reach = target - hip
    dist = np.linalg.norm(reach, axis=-1)
    axis = _unit(reach)
    own = np.linalg.norm(ankle - hip, axis=-1)
    dist = np.clip(_soft_limit(dist, limit, own), abs(thigh - shin) + 1e-6, thigh + shin)
    old_axis = _unit(ankle - hip)
    perp = (knee - hip) - np.sum((knee - hip) * old_axis, axis=-1, keepdims=True) * old_axis
    bent = np.linalg.norm(perp, axis=-1, keepdims=True)
    pole = perp + forward * np.maximum(POLE_BLEND - bent, 0.0)
    pole = _unit(pole - np.sum(pole * axis, axis=-1, keepdims=True) * axis)
    along = (thigh**2 - shin**2 + dist**2) / (2.0 * dist)
    out = np.sqrt(np.maximum(thigh**2 - along**2, 0.0))
    return hip + along[:, None] * axis + out[:, None] * pole, hip + dist[:, None] * axis


def _soft_limit(d: np.ndarray, limit: np.ndarray, own: np.ndarray) -> np.ndarray:
    """Hip-ankle distances ``d (F,)`` eased into ``limit (F,)`` over its last :data:`SOFT_REACH`
    (soft IK: a hard clamp straightens the knee in one frame when the target runs out of reach,
    and the knee pops); never below ``d`` up to the leg's own extension ``own (F,)``, so a leg
    left where it was stays exactly there."""
    soft = SOFT_REACH * limit
    start = np.maximum(limit - soft, own)
    return np.where(d <= start, d, start + soft * (1.0 - np.exp(-(d - start) / np.maximum(soft, 1e-9))))


def _place_toe(
    ankle: np.ndarray, foot: np.ndarray, pin: np.ndarray, hold: _Holds, forward: np.ndarray
) -> np.ndarray:
    """Toe positions ``(F, 3)`` for new ankles ``(F, 3)``: the old foot ``foot (F, 3)`` (toe
    minus ankle) keeps its world direction, turned towards the toe's pins (see :func:`_pinned`),
    and is swung up about the ankle where its sole would be below the ground (towards the toe's
    horizontal direction, or ``forward (F, 3)`` for a foot pointing straight down)."""
    length = np.linalg.norm(foot, axis=-1, keepdims=True)
    want = _pinned(ankle + foot, pin, hold)
    toe = ankle + length * _unit(want - ankle)
    low = toe[:, 2] < SOLE_HEIGHT[2]
    if np.any(low):
        down = SOLE_HEIGHT[2] - ankle[:, 2]
        flat = toe[:, :2] - ankle[:, :2]
        flat = np.where(np.linalg.norm(flat, axis=-1, keepdims=True) > 1e-9, flat, forward[:, :2])
        side = np.sqrt(np.maximum(length[:, 0] ** 2 - down**2, 0.0))
        lifted = np.concatenate([ankle[:, :2] + side[:, None] * _unit(flat), (ankle[:, 2] + down)[:, None]], axis=-1)
        toe = np.where(low[:, None], lifted, toe)
    return toe


def _leg_rotations(rotations: np.ndarray, glob: np.ndarray, old: np.ndarray, new: np.ndarray, leg: int) -> None:
    """Set leg ``leg``'s hip, knee and ankle rotations in ``rotations (F, 22, 4)`` so forward
    kinematics moves its joints from ``old`` to ``new`` positions ``(F, 22, 3)``.

    Each bone turns by the shortest arc from its old to its new direction, applied to its old
    world rotation: twists (thigh, shin, foot roll) carry over, and where a bone did not move its
    rotation comes out unchanged. ``glob (F, 22, 4)`` are the old world rotations.
    """
    hip, knee, ankle, toe = LEGS[leg]
    turn_thigh = quat_between(old[:, knee] - old[:, hip], new[:, knee] - new[:, hip])
    hip_world = qmul(turn_thigh, glob[:, hip])
    carried = qmul(turn_thigh, glob[:, knee])
    turn_shin = quat_between(qrot(turn_thigh, old[:, ankle] - old[:, knee]), new[:, ankle] - new[:, knee])
    knee_world = qmul(turn_shin, carried)
    ankle_world = qmul(quat_between(old[:, toe] - old[:, ankle], new[:, toe] - new[:, ankle]), glob[:, ankle])
    rotations[:, hip] = qmul(qconj(glob[:, PARENTS[hip]]), hip_world)
    rotations[:, knee] = qmul(qconj(hip_world), knee_world)
    rotations[:, ankle] = qmul(qconj(knee_world), ankle_world)
