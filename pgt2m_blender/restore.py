"""Putting a baked action's generation settings back into a scene's panel settings."""

from pgt2m_engine.generate import Settings


def restore_settings(settings, stored: dict) -> list[str]:
    """Put a baked action's generation settings back into the scene's, so Generate repeats it.

    Returns notes for what could not be restored. The sub-actions come back as Split made them
    (``split_prompt`` set, so the picks apply); their candidate lists are refilled by the caller.
    """
    notes = []
    settings.prompt, settings.seconds, settings.seed = stored["prompt"], stored["seconds"], stored["seed"]
    missing = [k for k in ("guidance", "steps") if stored[k] is None]
    if stored["guidance"] is not None:
        settings.guidance = float(stored["guidance"])
    if stored["steps"] is not None:
        settings.steps = int(stored["steps"])
    for key in ("pose_strength", "turn_strength", "seat_height"):  # bakes from before these were settings used the defaults
        try:
            setattr(settings, key, float(stored[key]) if stored[key] is not None else getattr(Settings(), key))
        except (TypeError, ValueError):
            notes.append(f"the action's {key.replace('_', ' ')} cannot be read ({stored[key]!r}): kept the panel's")
    if missing:
        notes.append(f"the action does not store {' and '.join(missing)} (baked from a clip file): kept the panel's")
    if stored["sampler"] not in (None, Settings().sampler):
        notes.append(f"the action was generated with the {stored['sampler']} sampler; the panel uses {Settings().sampler}")
    settings.sub_actions.clear()
    durations = stored["durations"] if stored["durations"] and len(stored["durations"]) == len(stored["sub_actions"]) else None
    start = 0.0
    for i, text in enumerate(stored["sub_actions"]):
        sub = settings.sub_actions.add()
        sub.text = text
        if durations:
            sub.seconds, sub.start = float(durations[i]), start  # one after another (Split again for 'while')
            start += sub.seconds
        sub.pick = stored["picks"].get(i, -1)
        sub.pick_source = stored["pick_sources"].get(i, "")
    settings.split_prompt = settings.prompt
    settings.active_sub_action = 0
    settings.use_picks = True
    return notes
