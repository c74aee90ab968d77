"""What a clip's motion shows, in words its captions can carry: which leg kicks, which fist
punches, which hand waves, how many kicks, punches or steps.

The dataset labels name no side and no count ("kick", "punch"), so no model trained on them can
follow "kicks twice with the left leg". Each measure reads joint positions ``(F, 22, 3)`` at
20 fps, Z up, and the phrases it writes describe that motion; a mirrored copy's captions swap the
side (:func:`captions.mirror_text`), as its motion does.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..motion.clip import GENERATED_FPS
from ..motion.features import foot_contacts
from ..motion.skeleton import FOOT_JOINTS, JOINT_INDEX, SOLE_HEIGHT

_J = JOINT_INDEX
SIDES = ("left", "right")
KICK_RISE = 0.30  # m: an ankle this far above its lowest, well above a walking step's swing
PUNCH_REACH = 0.40  # m: a wrist this far ahead of the chest, on the ground plane
JUMP_CLEARANCE = 0.06  # m: both soles this far up
STEP_TRAVEL = 0.15  # m: a foot that lands this far from where it last stood has stepped
MIN_GAP_SECONDS = 0.35  # two kicks or punches of one limb are at least this far apart
NUMBER_WORDS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten")
TIMES = {1: "once", 2: "twice", 3: "three times", 4: "four times"}


@dataclass(frozen=True)
class Observed:
    """A limb action seen in a clip: ``side`` ("left", "right" or None where both limbs do it or
    it cannot be told) and ``count`` (0: none seen)."""

    side: str | None
    count: int


def _peaks(signal: np.ndarray, above: float, gap: int) -> int:
    """How many separate rises of ``signal (F,)`` over ``above`` there are, ``gap`` frames apart."""
    high = signal > above
    starts = np.flatnonzero(np.diff(np.r_[0, high.astype(np.int8)]) == 1)
    count, last = 0, -gap - 1
    for s in starts:
        if s - last > gap:
            count += 1
        last = s + int(np.argmax(~high[s:])) if (~high[s:]).any() else len(high)
    return count


def _per_side(signals: tuple[np.ndarray, np.ndarray], above: float) -> Observed:
    gap = round(MIN_GAP_SECONDS * GENERATED_FPS)
    counts = [_peaks(s, above, gap) for s in signals]
    if counts[0] and counts[1]:
        return Observed(None, sum(counts))
    if not any(counts):
        return Observed(None, 0)
    side = 0 if counts[0] else 1
    return Observed(SIDES[side], counts[side])


def _facing(p: np.ndarray) -> np.ndarray:
    """``(F, 2)`` unit forward direction on the ground, from the hips (left to right, turned)."""
    across = p[:, _J["right_hip"], :2] - p[:, _J["left_hip"], :2]
    fwd = np.stack([-across[:, 1], across[:, 0]], axis=-1)  # Z up, left +X, forward -Y at rest
    return fwd / np.maximum(np.linalg.norm(fwd, axis=-1, keepdims=True), 1e-6)


def kicks(p: np.ndarray) -> Observed:
    """Kicks: an ankle raised :data:`KICK_RISE` above its lowest in the clip."""
    return _per_side(ankle_rise(p), KICK_RISE)


def wrist_reach(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(F,)`` each wrist's distance ahead of the chest (left, right), along the way the hips face."""
    fwd = _facing(p)
    chest = p[:, _J["spine3"], :2]
    left, right = (np.einsum("fi,fi->f", p[:, _J[f"{s}_wrist"], :2] - chest, fwd) for s in SIDES)
    return left, right


def ankle_rise(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(F,)`` each ankle's height above its lowest in the clip (left, right)."""
    left, right = (a - a.min() for a in (p[:, _J[f"{s}_ankle"], 2] for s in SIDES))
    return left, right


def punches(p: np.ndarray) -> Observed:
    """Punches: a wrist thrust :data:`PUNCH_REACH` ahead of the chest."""
    return _per_side(wrist_reach(p), PUNCH_REACH)


def raised_hand(p: np.ndarray) -> str | None:
    """The hand held above its shoulder for longer (a wave, a raised hand); None where both are
    up alike or neither is."""
    up = [(p[:, _J[f"{s}_wrist"], 2] > p[:, _J[f"{s}_shoulder"], 2]).mean() for s in SIDES]
    if max(up) < 0.2 or min(up) > 0.5 * max(up):
        return None
    return SIDES[int(np.argmax(up))]


def steps(p: np.ndarray) -> int:
    """Footfalls: a foot coming down (ankle or toe in contact) where it did not stand before."""
    contact = foot_contacts(p)
    count = 0
    for side in (0, 1):
        down = contact[:, side] > 0.5
        down |= contact[:, side + 2] > 0.5
        starts = np.flatnonzero(np.diff(np.r_[0, down.astype(np.int8)]) == 1)
        where = p[:, _J[f"{SIDES[side]}_ankle"], :2]
        last = None
        for s in starts:
            if last is not None and np.linalg.norm(where[s] - where[last]) > STEP_TRAVEL:
                count += 1
            last = s
    return count


def jumps(p: np.ndarray) -> int:
    """Jumps: the whole body off the floor (the lowest sole :data:`JUMP_CLEARANCE` up) for a moment."""
    soles = (p[:, FOOT_JOINTS, 2] - SOLE_HEIGHT).min(axis=1)
    return _peaks(soles - max(soles.min(), 0.0), JUMP_CLEARANCE, round(0.2 * GENERATED_FPS))


def _times(n: int) -> str:
    return TIMES.get(n, f"{NUMBER_WORDS[n]} times" if n < len(NUMBER_WORDS) else "many times")


def _number(n: int, noun: str) -> str:
    word = NUMBER_WORDS[n] if n < len(NUMBER_WORDS) else "many"
    return f"a {noun}" if n == 1 else f"{word} {noun}{'es' if noun.endswith('ch') else 's'}"


_WALKS = (
    (re.compile(r"\b(walks|steps|moves) (backwards?|back)\b"), "back"),
    (re.compile(r"\b(walks|moves|steps)( sideways)? to the left\b"), "to the left"),
    (re.compile(r"\b(walks|moves|steps)( sideways)? to the right\b"), "to the right"),
    (re.compile(r"\bwalks (forward|straight)\b|\btakes a walk\b"), "forward"),
)
_WAVES = re.compile(r"\bwav(es|ing)\b|\braises?\b|\blifts?\b")


def observed_phrases(phrase: str, positions: np.ndarray, counts: bool = True) -> list[str]:
    """Verb phrases that say what ``positions (F, 22, 3)`` show about the action ``phrase`` names
    (its side and, with ``counts``, how many times), most specific first; empty where there is
    nothing to add (the side is already said, or the action has neither)."""
    if re.search(r"\b(left|right|both)\b|,| and | then ", phrase):  # a side said already, or more than one verb
        return []
    if re.search(r"\bkick", phrase):
        return _limb_phrases(kicks(positions), "kicks", "leg", "kick", counts)
    if re.search(r"\bpunch", phrase):
        return _limb_phrases(punches(positions), "punches", "fist", "punch", counts)
    if re.search(r"\bjumps\b", phrase) and counts:
        n = jumps(positions)
        return [f"jumps {_times(n)}", f"does {_number(n, 'jump')}"] if 1 <= n <= 10 else []
    if _WAVES.search(phrase):
        side = raised_hand(positions)
        verb = "raises" if re.match(r"(raises|lifts)\b", phrase) else "waves"
        return [f"{verb} the {side} hand", f"{phrase} with the {side} hand"] if side else []
    for pattern, way in _WALKS:
        if pattern.search(phrase):
            n = steps(positions)
            return [f"takes {_number(n, 'step')} {way}", f"walks {way}, taking {_number(n, 'step')}"] if counts and 1 <= n <= 10 else []
    return []


def _limb_phrases(seen: Observed, verb: str, limb: str, noun: str, counts: bool) -> list[str]:
    if not seen.count:
        return []
    side = f" with the {seen.side} {limb}" if seen.side else ""
    if not counts:
        return [f"{verb}{side}"] if side else []
    out = [f"{verb} {_times(seen.count)}{side}", f"{verb}{side}" if side else f"{verb} {_times(seen.count)}"]
    out.append(f"{'throws' if noun == 'punch' else 'does'} {_number(seen.count, noun)}{side}")
    return out
