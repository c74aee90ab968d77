"""Sub-actions that end in a posture the body then keeps: "sits down", "lies down on the floor",
"kneels". Their guide pose is the posture, so generation holds it from its frame to the end of
the sub-action (``Generator``): a sit that stands straight up again is not a sit.

A body that stands still ("stands still", "waits", "stays in place") is held still by the
generator: the corpus has no idle standing to learn it from (its only "stands" is getting up
on playground equipment), so every other frame of the sub-action imposes no travel, no turn and
both feet planted, and the model poses the body within that.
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


# what a counted sub-action that ends before the clip is followed by (Generator._counted_layout)
STILL_TEXT = "a person stands still"
_STILL = re.compile(r"\b(stands?|standing|stays?|staying|waits?|waiting|pauses?|pausing|rests?|resting|remains?)"
                    r"( still| there| in place| on the spot| idle| around| quietly| motionless)?\b")
_STILL_ONLY = re.compile(r"\b(still|idle|in place|on the spot|motionless|there|quietly|for a (moment|while|second))\b|\b(waits?|waiting|pauses?|pausing)\b")


def stands_still(text: str) -> bool:
    """Does sub-action ``text`` stand still ("stands still", "waits", "stays in place"), not get
    up or stand somewhere in another way ("stands up", "stands on one leg")?"""
    low = text.lower()
    return _STILL.search(low) is not None and _STILL_ONLY.search(low) is not None and " up" not in f" {low} "
