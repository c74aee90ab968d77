"""A timeline: sub-actions laid out in seconds, the layout a long motion is generated from.

``pgt2m generate --timeline FILE.json`` reads one; a prompt becomes one through the duration
model (``Generator.timeline``), which the user may then edit. Every instant is covered by some
sub-action, and sub-actions overlap only where one is marked simultaneous ("waves while
walking"): a gap or an unmarked overlap is one clear error, so the layout is what the user meant.

The file::

    {"seconds": 40,                      # optional: the end of the last sub-action
     "prompt": "a person walks forward while waving, ...",   # optional: the whole prompt
     "sub_actions": [
        {"text": "a person walks forward", "start": 0, "end": 12, "pose": 1534},
        {"text": "a person waves", "start": 4, "end": 8, "simultaneous": true},
        ...]}

``pose`` (optional) is a pose-memory id used as that sub-action's guide. ``prompt`` (optional) is
the whole prompt the sub-actions came from: generation reads it as a prompt's generation does (the
text of a window that holds every sub-action), so a prompt's timeline from ``pgt2m generate
--json``, fed back unedited with the same seed, gives the same motion.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from .. import defaults
from ..errors import Pgt2mError
from ..limits import read_json, shown
from ..text.split import clean_prompt

MAX_SUB_ACTIONS = 64
_KEYS = {"text", "start", "end", "pose", "simultaneous"}


class TimelineError(Pgt2mError, ValueError):
    """A timeline that cannot be generated: the message names the sub-action and the problem."""


@dataclass(frozen=True)
class TimelineEntry:
    """One sub-action: its text, ``[start, end)`` seconds, an optional guide pose id, and whether
    it happens during others rather than after them."""

    text: str
    start: float
    end: float
    pose: int | None = None
    simultaneous: bool = False


@dataclass(frozen=True)
class Timeline:
    entries: tuple[TimelineEntry, ...]
    seconds: float
    prompt: str | None = None  # the whole prompt the entries were split from, where there was one

    def __post_init__(self) -> None:
        check(self)

    def spans(self, fps: float) -> list[tuple[int, int]]:
        """Each entry's frames ``[start, stop)`` over ``round(seconds * fps)`` frames (>= 1 each)."""
        n = round(self.seconds * fps)
        out = []
        for e in self.entries:
            a = min(round(e.start * fps), n - 1)
            out.append((a, max(min(round(e.end * fps), n), a + 1)))
        return out


def check(timeline: Timeline) -> None:
    """Raise :class:`TimelineError` for an empty timeline, a bad time, a gap, or an overlap of
    sub-actions not marked simultaneous."""
    entries = timeline.entries
    if not entries:
        raise TimelineError("the timeline is empty: give at least one sub-action")
    if len(entries) > MAX_SUB_ACTIONS:
        raise TimelineError(f"the timeline has {len(entries)} sub-actions; the limit is {MAX_SUB_ACTIONS}")
    if not (math.isfinite(timeline.seconds) and defaults.MIN_SECONDS <= timeline.seconds <= defaults.MAX_SECONDS):
        raise TimelineError(f"timeline length {timeline.seconds:g} s is out of range: "
                            f"{defaults.MIN_SECONDS:g}..{defaults.MAX_SECONDS:g} s")
    for i, e in enumerate(entries, 1):
        if not (math.isfinite(e.start) and math.isfinite(e.end) and 0 <= e.start < e.end <= timeline.seconds + 1e-9):
            raise TimelineError(f"sub-action {i} ({e.text!r}): {e.start:g}..{e.end:g} s must satisfy "
                                f"0 <= start < end <= {timeline.seconds:g}")
    main = sorted((e for e in entries if not e.simultaneous), key=lambda e: e.start)
    if not main:
        raise TimelineError("every sub-action is marked simultaneous: at least one must not be")
    at = 0.0
    for e in main:
        if e.start > at + 1e-6:
            raise TimelineError(f"nothing happens from {at:g} s to {e.start:g} s: add a sub-action there "
                                f"(e.g. 'a person stands still') or move {e.text!r}")
        if e.start < at - 1e-6:
            raise TimelineError(f"{e.text!r} starts at {e.start:g} s, before the sub-action before it ends ({at:g} s); "
                                "mark it \"simultaneous\": true if both happen at once")
        at = e.end
    if at < timeline.seconds - 1e-6:
        raise TimelineError(f"nothing happens from {at:g} s to {timeline.seconds:g} s: extend the last sub-action or shorten the timeline")


def load_timeline(path: str | os.PathLike) -> Timeline:
    """A timeline JSON file (format in the module docstring), checked."""
    data = read_json(path, "timeline")
    where = shown(path)
    if not isinstance(data, dict) or not isinstance(data.get("sub_actions"), list):
        raise TimelineError(f"{where}: expected an object with a \"sub_actions\" list")
    entries = []
    for i, item in enumerate(data["sub_actions"], 1):
        if not isinstance(item, dict) or not isinstance(item.get("text"), str):
            raise TimelineError(f"{where}: sub-action {i} must be an object with a \"text\"")
        unknown = set(item) - _KEYS
        if unknown:
            raise TimelineError(f"{where}: sub-action {i} has unknown keys {sorted(unknown)}")
        start, end = (_number(item.get(key), f"{where}: sub-action {i}: \"{key}\"") for key in ("start", "end"))
        pose = item.get("pose")
        if pose is not None and (isinstance(pose, bool) or not isinstance(pose, int)):
            raise TimelineError(f"{where}: sub-action {i}: \"pose\" must be a pose id (a whole number), got {pose!r}")
        simultaneous = item.get("simultaneous", False)
        if not isinstance(simultaneous, bool):
            raise TimelineError(f"{where}: sub-action {i}: \"simultaneous\" must be true or false, got {simultaneous!r}")
        try:
            text = clean_prompt(item["text"])[0].strip()
        except Pgt2mError as exc:
            raise TimelineError(f"{where}: sub-action {i}: {exc}") from None
        entries.append(TimelineEntry(text, start, end, pose, simultaneous))
    seconds = _number(data.get("seconds", max((e.end for e in entries), default=0.0)), f"{where}: \"seconds\"")
    prompt = data.get("prompt")
    if prompt is not None:
        if not isinstance(prompt, str):
            raise TimelineError(f"{where}: \"prompt\" must be text, got {str(prompt)[:40]!r}")
        try:
            prompt = clean_prompt(prompt)[0].strip()
        except Pgt2mError as exc:
            raise TimelineError(f"{where}: \"prompt\": {exc}") from None
    try:
        return Timeline(tuple(entries), seconds, prompt)
    except TimelineError as exc:
        raise TimelineError(f"{where}: {exc}") from None


def _number(value: object, what: str) -> float:
    """A JSON number of seconds (not a boolean or a string), else one line naming the field."""
    try:
        if not isinstance(value, bool) and isinstance(value, (int, float)):
            return float(value)
    except OverflowError:  # a JSON integer of hundreds of digits
        pass
    raise TimelineError(f"{what} must be a number of seconds, got {str(value)[:40]!r}")


def to_json(timeline: Timeline) -> dict:
    """The timeline as its file's JSON object (what ``pgt2m generate --json`` reports)."""
    items = []
    for e in timeline.entries:
        item = {"text": e.text, "start": round(e.start, 3), "end": round(e.end, 3)}
        if e.pose is not None:
            item["pose"] = e.pose
        if e.simultaneous:
            item["simultaneous"] = True
        items.append(item)
    out = {"seconds": timeline.seconds, "sub_actions": items}
    if timeline.prompt is not None:
        out["prompt"] = timeline.prompt
    return out
