"""Sub-actions that end in a posture the body then keeps: "sits down", "lies down on the floor",
"kneels". Their guide pose is the posture, so generation holds it from its frame to the end of
the sub-action (``Generator``): a sit that stands straight up again is not a sit.
"""

from __future__ import annotations

import re

# a verb of a resting posture ("lays" only with "down": "lays the box on the table" is no posture)
_POSTURE = re.compile(r"\b(sits?|sitting|sat|lies|lie|lying|lays? down|kneels?|kneeling|knelt|squats? down|crouch(es)? down)\b")
# getting up, or sit-ups, leave the posture
_LEAVES = re.compile(r"\b(up|ups|stands?|standing|gets?|rises?|rising)\b|sit-ups?")


def holds_posture(text: str) -> bool:
    """Does sub-action ``text`` end in a resting posture (sit, lie, kneel, squat or crouch down),
    not one it gets up from?"""
    low = text.lower()
    return _POSTURE.search(low) is not None and _LEAVES.search(low) is None
