"""The generation record a bake stores on its Action (custom properties), enough to repeat the
generation, and reading it back."""

from __future__ import annotations

import json
from typing import Any

import bpy

from pgt2m_engine.motion.clip import MotionClip

from .errors import BakeError

PROP_KEY = "pgt2m"  # custom property group on Actions and armatures
MAX_NAME = 63  # Blender 4.x ID names are at most 63 bytes


SUBJECTS = ("a person ", "the person ", "a man ", "a woman ", "someone ", "person ", "he ", "she ")


def action_name_for(clip: MotionClip) -> str:
    """A readable action name that names every sub-action within Blender's 63 bytes ("PG-T2M
    walks forward | waves with the left hand | sits down"): subjects dropped, then the longest
    parts shortened a word at a time. The whole prompt is in the action's record. Blender adds
    .001 etc. on clashes."""
    parts = [_without_subject(" ".join(t.split())) for t in (clip.sub_actions or [clip.text])] or ["motion"]
    words = [p.split() or ["motion"] for p in parts]
    room = MAX_NAME - 4  # Blender's ".001" on a clash
    while len(_joined(words).encode()) > room and max(len(w) for w in words) > 1:
        longest = max(range(len(words)), key=lambda i: len(" ".join(words[i])))
        words[longest] = words[longest][:-1]
    name = _joined(words).encode()[:room].decode(errors="ignore").rstrip(" |")
    return name


def _joined(words: list[list[str]]) -> str:
    return "PG-T2M " + " | ".join(" ".join(w) for w in words)


def _without_subject(text: str) -> str:
    low = text.lower()
    for subject in SUBJECTS:
        if low.startswith(subject):
            return text[len(subject):]
    return text


def generation_record(clip: MotionClip, settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """The custom properties stored on a baked action, enough to reproduce it.

    List values go in as JSON strings: ID properties hold lists of numbers, not of strings.
    """
    record: dict[str, Any] = {
        "prompt": clip.text,
        "sub_actions": json.dumps(list(clip.sub_actions)),
        "guides": json.dumps(clip.guides),
        "generation": json.dumps(clip.generation),
        "seed": int(clip.seed),
        "model": clip.model,
        "clip_fps": float(clip.fps),
        "clip_frames": int(clip.num_frames),
    }
    for key, value in (settings or {}).items():
        record[key] = json.dumps(value) if isinstance(value, (list, dict)) else value
    return record


def stored_generation(action: bpy.types.Action | None) -> dict[str, Any] | None:
    """What :func:`generation_record` stored on a baked action, parsed back (None when it has no
    record): prompt, seconds, seed, guidance/steps/sampler/durations/pose and turn strength (None
    when not recorded),
    sub_actions, picks ``{index: pose id}`` and pick_sources ``{index: source}``.

    Raises :class:`BakeError` for a record that was edited into something unreadable.
    """
    record = action.get(PROP_KEY) if action is not None else None
    if record is None or not hasattr(record, "to_dict") or "prompt" not in record:
        return None
    rec = record.to_dict()
    try:
        subs = json.loads(rec.get("sub_actions", "[]"))
        guides = json.loads(rec.get("guides", "[]"))
        # Picks as generated; a record without them (baked from a clip) has the guides' flags.
        picks = json.loads(rec["picks"]) if "picks" in rec else {
            str(i): g["pose"] for i, g in enumerate(guides) if g.get("picked")}
        picks = {int(k): int(v) for k, v in picks.items()}
        seconds = float(rec["seconds"]) if "seconds" in rec else float(rec["clip_frames"]) / float(rec["clip_fps"])
        out = {"prompt": str(rec["prompt"]), "seconds": seconds, "seed": int(rec.get("seed", 0)),
               "sub_actions": [str(t) for t in subs],
               "pick_sources": {i: str(guides[i].get("source", "")) if i < len(guides) else "" for i in picks}}
    except (TypeError, ValueError, KeyError, AttributeError, ZeroDivisionError) as exc:
        raise BakeError(f"action '{action.name}': its {PROP_KEY} record cannot be read "
                        f"({exc.__class__.__name__}: {exc})") from None
    if any(not 0 <= i < len(out["sub_actions"]) for i in picks):
        raise BakeError(f"action '{action.name}': its picks name sub-actions it does not list")
    out["picks"] = picks
    try:
        generation = json.loads(rec.get("generation", "{}"))
    except ValueError:
        generation = None
    if not isinstance(generation, dict):
        raise BakeError(f"action '{action.name}': its {PROP_KEY} record's generation settings cannot be read")
    for key in ("guidance", "steps", "sampler", "durations", "pose_strength", "turn_strength", "seat_height"):
        out[key] = generation.get(key, rec.get(key))  # older bakes stored them beside the record
    return out


