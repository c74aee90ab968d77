"""The panel's settings as the engine's: the :class:`Settings` of a generation (with the picks
that still apply) and the sub-action rows as a :class:`Timeline`."""

from pgt2m_engine.control.timeline import Timeline, TimelineEntry
from pgt2m_engine.defaults import FPS_CHOICES
from pgt2m_engine.generate import Settings
from pgt2m_engine.motion.clip import GENERATED_FPS

from . import bake


def generation_settings(settings, scene=None) -> tuple[Settings, list[str]]:
    """Engine settings from the scene's, with the picks that still apply, and notes for the user.
    A loop is made at the scene's frame rate (when the engine writes it), so its closing frame
    lands on a scene frame and the Cycles modifier repeats it exactly."""
    notes = []
    picks = {i: s.pick for i, s in enumerate(settings.sub_actions) if s.pick >= 0} if settings.use_picks else {}
    if picks and settings.split_prompt.strip() != settings.prompt.strip():
        notes.append("the prompt changed since Split: picked poses are not used (press Split again)")
        picks = {}
    split_current = settings.split_prompt.strip() == settings.prompt.strip()
    durations = [s.seconds for s in settings.sub_actions] if split_current and len(settings.sub_actions) else None
    fps = GENERATED_FPS
    if settings.loop and scene is not None and bake.scene_fps(scene) in FPS_CHOICES:
        fps = bake.scene_fps(scene)
    return Settings(seconds=settings.seconds, seed=settings.seed, steps=settings.steps, guidance=settings.guidance,
                    pose_strength=settings.pose_strength, turn_strength=settings.turn_strength,
                    seat_height=settings.seat_height, picks=picks, durations=durations, loop=settings.loop, fps=fps,
                    base=settings.base), notes


def sub_action_timeline(settings) -> Timeline:
    """The sub-action rows as a timeline (their starts and durations, picks when used)."""
    entries = tuple(TimelineEntry(s.text, s.start, s.start + s.seconds, s.pick if settings.use_picks and s.pick >= 0 else None,
                                  s.simultaneous) for s in settings.sub_actions)
    return Timeline(entries, max(e.end for e in entries))
