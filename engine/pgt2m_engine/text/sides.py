"""Which side of the body a text names.

The sentence encoder hardly tells the sides apart: "a person raises the left hand" is 0.979
cosine to "a person raises the right hand", while "the person raises the right hand" is 0.989.
So retrieval, which ranks a cluster's texts by cosine, also checks the side each one names (:mod:`~pgt2m_engine.memory.retrieve`). Other opposites
("forwards" / "backwards", 0.85) the encoder keeps apart.
"""

from __future__ import annotations

import re

SIDES = ("left", "right")
_WORDS = re.compile(r"[a-z]+")
# the same words naming no side: "right away", "all right", "left the room", "has left"
_NOT_A_SIDE = {("right", "away"), ("right", "after"), ("right", "before"), ("right", "now"), ("all", "right"),
               ("left", "the"), ("has", "left"), ("have", "left"), ("had", "left")}


def side_named(text: str) -> str | None:
    """"left" or "right" when the text names that side alone; None for neither or both."""
    words = ["", *_WORDS.findall(text.lower()), ""]
    named = {w for before, w, after in zip(words, words[1:], words[2:])
             if w in SIDES and (w, after) not in _NOT_A_SIDE and (before, w) not in _NOT_A_SIDE}
    return named.pop() if len(named) == 1 else None

