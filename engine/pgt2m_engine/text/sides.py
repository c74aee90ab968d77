"""Which side of the body a text names.

The sentence encoder hardly tells the sides apart: "a person raises the left hand" is 0.979
cosine to "... the right hand", closer than "the person raises the right hand" (0.989) is to it
by less than a style word moves it. So retrieval, which ranks a cluster's texts by cosine, also
checks the side each one names (:mod:`~pgt2m_engine.memory.retrieve`). Other opposites
("forwards" / "backwards", 0.85) the encoder keeps apart.
"""

from __future__ import annotations

import re

SIDES = ("left", "right")
_WORDS = re.compile(r"[a-z]+")


def side_named(text: str) -> str | None:
    """"left" or "right" when the text names that side alone; None for neither or both."""
    words = set(_WORDS.findall(text.lower()))
    named = [s for s in SIDES if s in words]
    return named[0] if len(named) == 1 else None


def sides_disagree(a: str | None, b: str | None) -> bool:
    """True when both sides are named and differ."""
    return a is not None and b is not None and a != b
