"""Turns a sub-action's own words state: "turns around", "turns 45 degrees to the right".

The turn model (:mod:`~pgt2m_engine.memory.turns`) knows how far the corpus's actions turn, but
only for what the corpus holds: its one "turns around" clip turns round and back (13 degrees net),
and it holds no stated angles at all. An animator who writes "turns around" or "turns 45 degrees
left" has said the angle, so the words decide, ahead of the turn model.

A stated turn needs a turning verb (turn, rotate, pivot, swivel, spin) followed, through words
that can only describe the turn itself ("to the", "slowly", "all the way", ...), by an amount:
``around``/``round`` (half a turn), ``half``, ``quarter``, ``full``/``360``, ``N degrees``, or for a
spin ``once``/``twice``/``N times``. Any other word in between ("turns the head to the left")
ends the search: the words then describe something else turning, and the models decide. A
direction (left, right, clockwise, counterclockwise) signs the angle; without one the turn may
go either way, and the seed picks which.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .split_rules import verb_lemma

TURN_VERBS = frozenset({"turn", "rotate", "pivot", "swivel", "spin"})
# degrees of one of each amount word; "around" on its own is the everyday half turn
AMOUNTS = {"around": 180.0, "round": 180.0, "half": 180.0, "halfway": 180.0, "quarter": 90.0, "full": 360.0}
SPIN_COUNTS = {"once": 1, "twice": 2, "thrice": 3}
NUMBER_WORDS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "ninety": 90, "forty-five": 45}
DIRECTIONS = {"left": 1.0, "right": -1.0, "counterclockwise": 1.0, "anticlockwise": 1.0, "clockwise": -1.0,
              "counter-clockwise": 1.0, "anti-clockwise": 1.0}
# words that only describe how the body turns, so the amount and direction may come after them
FILLER = frozenset("""
a an the to towards toward its his her their itself himself herself themselves oneself body whole
all way about by of in on and turn rotation circle degree degrees times time face facing
""".split())
MAX_DEGREES = 3600.0  # ten full turns: more is no turn a clip of at most a minute can show
_WORD_RE = re.compile(r"[a-z]+(?:-[a-z]+)*|\d+(?:\.\d+)?")


@dataclass(frozen=True)
class StatedTurn:
    """The net turn a sub-action's words state: ``degrees`` counter-clockwise seen from above
    positive, or its size alone when ``either_way`` (no direction was said)."""

    degrees: float
    either_way: bool


def stated_turn(text: str) -> StatedTurn | None:
    """The turn ``text`` (one sub-action) states, or None where it states no amount."""
    words = _WORD_RE.findall(text.lower())
    for i, word in enumerate(words):
        lemma = verb_lemma(word, typos=False)
        if lemma in TURN_VERBS:
            found = _amount_after(words[i + 1 :], spin=lemma == "spin")
            if found is not None:
                return found
    return None


def _amount_after(words: list[str], spin: bool) -> StatedTurn | None:
    """The amount and direction in the words after a turning verb, up to the first word that
    cannot describe the turn."""
    degrees, sign, number = None, None, None
    for word in words:
        value = float(word) if word[0].isdigit() else NUMBER_WORDS.get(word)
        if value is not None:
            number = value
        elif word in DIRECTIONS:
            sign = DIRECTIONS[word] if sign is None else sign
        elif word in ("degree", "degrees") and number is not None:
            degrees = number
        elif spin and (word in SPIN_COUNTS or (word in ("times", "time") and number is not None)):
            degrees = 360.0 * (SPIN_COUNTS.get(word) or number)
        elif word in AMOUNTS:
            degrees = max(degrees or 0.0, AMOUNTS[word])  # "half way around" is one half turn
        elif word not in FILLER and not word.endswith("ly"):
            break
    if degrees is None or not 0 < degrees <= MAX_DEGREES:
        return None
    return StatedTurn(degrees if sign is None else sign * degrees, sign is None)
