"""Sub-actions that end in a posture the body then keeps: "sits down", "lies down on the floor",
"kneels". Their guide pose is the posture, so generation holds it from its frame to the end of
the sub-action (``Generator``): a sit that stands straight up again is not a sit.
"""

from __future__ import annotations

import re

# a verb of a resting posture, not followed by "up" (getting up leaves it)
_POSTURE = re.compile(r"\b(sits?|sitting|sat|lies|lying|lays|kneels?|kneeling|knelt|squats? down|crouch(es)? down)\b(?!\s+up\b)")


def holds_posture(text: str) -> bool:
    """Does sub-action ``text`` end in a resting posture (sit, lie, kneel, squat or crouch down)?"""
    return _POSTURE.search(text.lower()) is not None
