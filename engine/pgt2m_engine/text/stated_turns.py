"""Turns a sub-action's own words state: "turns around", "turns 45 degrees to the right".

The action statistics (:mod:`~pgt2m_engine.memory.action_stats`) know how far the corpus's
actions turn, but only for what the corpus holds: its one "turns around" clip turns round and back (13 degrees net),
and it holds no stated angles at all. An animator who writes "turns around" or "turns 45 degrees
left" has said the angle, so the words decide, ahead of the statistics.

A stated turn needs a turning verb (turn, rotate, pivot, swivel, spin) or "does/makes a ..."
followed, through words that can only describe the turn itself ("to the", "slowly", "all the
way", ...), by an amount: ``around``/``round`` (half a turn), ``half``, ``quarter``, ``full``,
``N degrees`` (``N°``, ``N deg``), a bare multiple of 45 ("turns 180", "does a 180"), times
``once``/``twice``/``N times`` (of the amount, or of a full turn for a spin). Any other word or a
punctuation mark ends the search: "turns the head to the left" states nothing, nor does "turns
left around the corner" ("around" with an object is a place). A direction (left, right,
clockwise, counterclockwise) signs the angle, unless a noun follows it ("pivots on the left
foot"); without one the turn may go either way, and the seed picks which.

Moving "in a circle" turns once round whatever the verb ("walks in a circle", "jogs around in
circles", "runs in two big circles clockwise"), where only words about the body's own way of
moving come between the verb and the circle: "moves the arms in circles" turns the arms.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .split_rules import verb_lemma

TURN_VERBS = frozenset({"turn", "rotate", "pivot", "swivel", "spin"})
# "does a 180", "makes a half turn": the verbs that take a turn as their object
DOING = frozenset("do does did doing make makes made making perform performs performed performing take takes took "
                  "taking".split())
AMOUNTS = {"half": 180.0, "halfway": 180.0, "quarter": 90.0, "full": 360.0, "u": 180.0}  # "u": a u-turn
AROUND = frozenset({"around", "round"})  # half a turn, unless another amount was said
TIMES = {"once": 1, "twice": 2, "thrice": 3}
DEGREE_WORDS = frozenset({"degree", "degrees", "deg", "°"})
DIRECTIONS = {"left": 1.0, "right": -1.0, "counterclockwise": 1.0, "anticlockwise": 1.0, "clockwise": -1.0,
              "ccw": 1.0, "cw": -1.0}
CONNECTIVES = frozenset({"and", "then", "while", "before", "after"})
DETERMINERS = frozenset("a an the this that his her their its my your".split())
# words that only describe how the body turns, so the amount and direction may come after them
FILLER = DETERMINERS | frozenset("""
to towards toward itself himself herself themselves oneself body whole all way about by of in on
at turn turns rotation rotations circle circles face facing place spot
""".split())
CIRCLES = frozenset({"circle", "circles"})
CIRCLE_SHAPES = frozenset("full big small wide large tight complete whole".split())  # "in a big circle"
STILL_VERBS = frozenset("stand sit lie kneel wait stay rest crouch squat".split())  # "stands in a circle": no way round
MAX_CIRCLE_WORDS = 4  # words between "in" and "circle", or after it up to a direction
# how a body moves, between its verb and "in a circle": "jogs forward in a circle"
MANNER = frozenset("forward forwards backward backwards fast quick slow steadily again continuously".split())
UNITS = {w: i for i, w in enumerate("zero one two three four five six seven eight nine ten eleven twelve thirteen "
                                    "fourteen fifteen sixteen seventeen eighteen nineteen".split())}
TENS = {w: 10 * i for i, w in enumerate("_ _ twenty thirty forty fifty sixty seventy eighty ninety".split()) if w != "_"}
MAX_DEGREES = 3600.0  # ten full turns: more is no turn a clip of at most two minutes can show
MAX_SCAN = 12  # words after the verb an amount may come in: a turn is said in a few words
MAX_HUNDREDS = 36  # "thirty six hundred": no larger number word is an angle
# every word the scan reads as part of the turn: anything else after a direction or number is a noun
_TURN_WORDS = (FILLER | DIRECTIONS.keys() | AROUND | AMOUNTS.keys() | DEGREE_WORDS | TIMES.keys() | {"times", "time"}
               | CONNECTIVES)
_TOKEN_RE = re.compile(r"[a-z]+|\d+(?:\.\d+)?|°|[,;:.!?()]", re.IGNORECASE)


@dataclass(frozen=True)
class StatedTurn:
    """The net turn a sub-action's words state: ``degrees`` counter-clockwise seen from above
    positive, or its size alone when ``either_way`` (no direction was said)."""

    degrees: float
    either_way: bool
    circling: bool = False  # "walks in a circle": turning as it goes, not on the spot


def stated_turn(text: str) -> StatedTurn | None:
    """The turn ``text`` (one sub-action) states, or None where it states no amount."""
    words = _tokens(text)
    for i, word in enumerate(words):
        lemma = verb_lemma(word, typos=False)
        if lemma in TURN_VERBS or (word in DOING and words[i + 1 : i + 2] in (["a"], ["an"])):
            found = _amount_after(words[i + 1 : i + 1 + MAX_SCAN], spin=lemma == "spin")
            if found is not None:
                return found
    found = _circling(words)
    return found[0] if found else None


def without_circles(text: str) -> str:
    """``text`` without the words of each circle it moves in ("a person jogs in a circle
    clockwise" -> "a person jogs"): the text the denoiser reads. The corpus holds no circles, and
    a text with one is new to the model (its jogs strike the ground twice as hard as any real
    jog), while the stated turn draws the circle (:func:`stated_turn`) and leaves the model the
    gait it knows."""
    words, spans = _tokenize(text)
    cuts, start = [], 0
    while (found := _circling(words, start)) is not None:
        _, first, last = found
        cuts.append((spans[first][0], spans[last][1]))
        start = last + 1
    for a, b in reversed(cuts):
        text = text[:a].rstrip() + text[b:]
    return text


def _circling(words: list[str], start: int = 0) -> tuple[StatedTurn, int, int] | None:
    """A full turn per circle for moving "in a circle" / "in N circles" / "in a circle twice"
    (from ``words[start]`` on), signed by a direction said with it, and the first and last of its
    words; None where no motion verb leads to it through the body's own words."""
    for i in range(start, len(words)):
        if words[i] != "in":
            continue
        count, sign, j = 1, None, i + 1
        while j < len(words) and j <= i + MAX_CIRCLE_WORDS and words[j] not in CIRCLES:
            if words[j].isdigit():
                count = int(words[j])
            elif words[j] in DIRECTIONS:
                sign = DIRECTIONS[words[j]]
            elif words[j] not in DETERMINERS and words[j] not in CIRCLE_SHAPES:
                break
            j += 1
        if j >= len(words) or words[j] not in CIRCLES or words[j + 1 : j + 2] == ["of"]:
            continue  # "in the circle of friends": a place
        moving, said_before = _moving_verb(words[:i])
        if not moving:
            continue
        sign = said_before if sign is None else sign
        last = j
        for k in range(j + 1, min(j + 1 + MAX_CIRCLE_WORDS, len(words))):  # "... clockwise", "... to the left", "... twice"
            if words[k] in TIMES:
                count, last = count * TIMES[words[k]], k
            elif words[k].isdigit() and words[k + 1 : k + 2] == ["times"]:
                count, last = count * int(words[k]), k + 1
            elif words[k] in DIRECTIONS and not (k + 1 < len(words) and _is_noun_after(words, k + 1)):  # not "on the left foot"
                sign, last = DIRECTIONS[words[k]] if sign is None else sign, k
            elif words[k] not in FILLER and words[k] != "times":
                break
        degrees = 360.0 * count
        if 0 < degrees <= MAX_DEGREES:
            return StatedTurn(degrees if sign is None else sign * degrees, sign is None, circling=True), i, last
    return None


def _moving_verb(before: list[str]) -> tuple[bool, float | None]:
    """Whether the words before a circle end in a motion verb followed only by words about the
    way the body moves ("walks slowly around", "runs clockwise"), not by an object ("moves the
    arms"), and the direction said among those words (None: none)."""
    sign = None
    for word in reversed(before):
        lemma = verb_lemma(word, typos=False)
        if lemma:
            return lemma not in STILL_VERBS, sign
        if word in DIRECTIONS:
            sign = DIRECTIONS[word]
        elif not (word in AROUND or word in MANNER or word in ("to", "the") or word.endswith("ly")):
            return False, None
    return False, None


def _tokens(text: str) -> list[str]:
    """Lower-case words, numbers (number words read as digits: "one hundred eighty" -> "180") and
    punctuation; "counter clockwise" is one word."""
    return _tokenize(text)[0]


def _tokenize(text: str) -> tuple[list[str], list[tuple[int, int]]]:
    """:func:`_tokens` and the character range of ``text`` each one was read from."""
    out: list[str] = []
    spans: list[tuple[int, int]] = []
    for match in _TOKEN_RE.finditer(text.replace("-", " ")):  # not text.lower(): it may change the length
        tok, span = match.group().lower(), match.span()
        value = UNITS.get(tok, TENS.get(tok))
        last = int(out[-1]) if out and out[-1].isdigit() else None
        if tok == "hundred" and last is not None and 0 < last <= MAX_HUNDREDS:
            out[-1], spans[-1] = str(last * 100), (spans[-1][0], span[1])
        elif value is not None and last is not None and (last % 100 == 0 < last and value < 100 or last % 10 == 0 < last < 100 and value < 10):
            out[-1], spans[-1] = str(last + value), (spans[-1][0], span[1])  # "forty five", "one hundred eighty"
        elif tok == "clockwise" and out and out[-1] in ("counter", "anti"):
            out[-1], spans[-1] = out[-1] + tok, (spans[-1][0], span[1])
        else:
            out.append(str(value) if value is not None else tok)
            spans.append(span)
    return out, spans


def _is_noun_after(words: list[str], i: int) -> bool:
    """Whether ``words[i]`` is a word the turn's own words cannot be (a noun such as "foot" after
    "left", "seconds" after "45"): not a filler, cue, connective, adverb, number or mark."""
    word = words[i]
    return word[0].isalpha() and word not in _TURN_WORDS and not word.endswith("ly")


def _amount_after(words: list[str], spin: bool) -> StatedTurn | None:
    """The amount and direction in the words after a turning verb, up to the first word that
    cannot describe the turn."""
    amount, sign, times, number = None, None, None, None
    for i, word in enumerate(words):
        after = words[i + 1] if i + 1 < len(words) else ""
        noun_next = i + 1 < len(words) and _is_noun_after(words, i + 1)
        if word[0].isdigit():
            if noun_next:  # "in 45 seconds", "a 90 second plank": a count of something else
                break
            number = float(word)
        elif word in DEGREE_WORDS and number is not None:
            amount, number = number, None
        elif word in TIMES or (word in ("times", "time") and number is not None):
            times, number = TIMES.get(word) or number, None
        elif word in DIRECTIONS:
            if not noun_next:  # "the left foot": the foot's side, not the turn's
                sign = DIRECTIONS[word] if sign is None else sign
        elif word in AMOUNTS:
            if after == "body":  # "the full body"
                continue
            amount = AMOUNTS[word] * (number or 1)  # "a three quarter turn", "two full turns"
            number = None
        elif word in AROUND:
            if after in DETERMINERS:  # "around the corner": a place, not an amount
                break
            amount = amount if amount is not None else 180.0
        elif word in CONNECTIVES and amount is not None:
            break  # "turns right 45 degrees and left 90 degrees": the first turn is this one's
        elif word in FILLER or word in CONNECTIVES or (word.endswith("ly") and (i == 0 or words[i - 1] not in DETERMINERS)):
            continue  # an adverb ("slowly"), not a noun after "the" ("the belly")
        else:
            break
    if amount is None and number is not None and number % 45 == 0:
        amount = number  # "turns 180", "does a 180"
    if amount is None and spin and times is not None:
        amount = 360.0  # "spins twice": whole turns
    if amount is None:
        return None
    degrees = amount * (times or 1)
    if not 0 < degrees <= MAX_DEGREES:
        return None
    return StatedTurn(degrees if sign is None else sign * degrees, sign is None)
