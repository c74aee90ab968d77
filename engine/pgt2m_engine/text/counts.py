"""How many times a sub-action says it is done: "kicks twice", "waves three times", "takes three
steps forward", "does two jumps".

A count of steps ("three steps", "a step") says how far a walk goes: the sub-action lasts as
long as the corpus's spans captioned with that many steps, and the body stands still after it.
Any other count ("twice", "N times", "N kicks") repeats one performance: the sub-action lasts
that many performances, with its guide pose imposed once in each.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .stated_turns import TIMES, UNITS

MAX_COUNT = 12  # more is no count a clip of a few seconds can show
_STEP_NOUNS = frozenset({"step", "steps", "pace", "paces", "stride", "strides"})
# nouns a repeated performance is counted in: "three kicks", "two jumps"
_PERFORMANCE_NOUNS = frozenset("""
kick kicks punch punches jump jumps hop hops wave waves bow bows clap claps squat squats jab jabs
lunge lunges spin spins
""".split())
_WORD = re.compile(r"[a-z]+|\d+")
# counts of turning are the turn's own (text/stated_turns.py): "turns around twice" is 720 degrees
_TURNING = re.compile(r"\b(turns?|turning|spins?|spinning|rotates?|rotating|circles?|circling)\b")


@dataclass(frozen=True)
class StatedCount:
    """``times`` said of the sub-action; ``of_steps``: a count of steps (a walk's length), not of
    performances."""

    times: int
    of_steps: bool


def stated_count(text: str) -> StatedCount | None:
    """The count sub-action ``text`` states, or None (none, one, more than :data:`MAX_COUNT`, or a
    count of turns)."""
    words = _WORD.findall(text.lower())
    for i, word in enumerate(words):
        after = words[i + 1] if i + 1 < len(words) else ""
        if word in TIMES:
            n, of_steps = TIMES[word], False
        elif (word in UNITS or word.isdigit() or word == "a") and after in _STEP_NOUNS:
            n, of_steps = (1 if word == "a" else _number(word)), True
        elif (word in UNITS or word.isdigit()) and (after in ("times", "time") or after in _PERFORMANCE_NOUNS):
            n, of_steps = _number(word), False
        else:
            continue
        if of_steps:
            return StatedCount(n, True) if 1 <= n <= MAX_COUNT else None
        if _TURNING.search(" ".join(words)):
            return None
        return StatedCount(n, False) if 2 <= n <= MAX_COUNT else None
    return None


def _number(word: str) -> int:
    return int(word) if word.isdigit() else UNITS[word]
