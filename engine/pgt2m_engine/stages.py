"""The generator's stages after retrieval, as functions of what the stage before made:
:class:`Conditioning` (what every window and frame is conditioned on) -> :func:`denoise` ->
:func:`decode_motion` -> :func:`clean_up` -> :func:`deliver` (rate, in place) -> :func:`label`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cleanup import detect_contacts, fix_feet, fix_feet_cyclic
from .motion.clip import GENERATED_FPS, MotionClip
from .motion.clip_ops import at_fps, blend_towards, close_cycle, in_place, on_ground
from .control.trajectory import START_HEADING, Placement, TurnTarget, steer_turns
from .control.constraints import Constraints
from .motion.features import CONTACT_FEATURES, FEATURE_DIM, decode
from .memory.retrieve import Guide
from .onnx_model import MotionModel
from .progress import OnStep, report_step
from .sampling import SAMPLERS
from .sampling.guidance import PoseTarget, impute, key_weights
from .sampling.windows import Window, blend
from .settings import Settings
from .motion.pops import ease_pops
from .motion.support import supported
from .control.timeline import Timeline

PATH_OVERSHOOT_WARNING = 0.05  # m past a path's end worth a warning


@dataclass
class Conditioning:
    """What sampling imposes and reads: the windows and the denoiser's condition for each, the
    imputed pose targets, the turn each span is steered to, the frame each guide pose is imputed
    at (None: not imputed) and the seed whose directions turns said without one take."""

    windows: list[Window]
    cond: dict[str, np.ndarray]
    targets: list[PoseTarget]
    turn_targets: list[TurnTarget]
    guide_frames: list[int | None]
    turn_seed: int


def denoise(model: MotionModel, c: Conditioning, settings: Settings, constraints: Constraints, n: int,
            rng: np.random.Generator, on_step: OnStep | None = None) -> tuple[np.ndarray, Placement, float]:
    """The sampling loop: standardised features ``(1, n, 140)``, where the root was placed, and how
    far the motion overshoots its path (m). Each step's x0 estimate has the pose targets imputed,
    the turns steered and the keys, path or loop projected before the sampler steps."""
    if getattr(model, "base", "diffusion") == "masked":  # no diffusion loop: masked/sample.py
        return model.denoise(c, settings, constraints, n, rng, on_step)
    sampler = SAMPLERS[settings.sampler](model.schedule)
    sampler.set_timesteps(settings.steps)
    x = rng.standard_normal((1, n, FEATURE_DIM)).astype(np.float32)
    window_frames = np.stack([w.frames for w in c.windows])
    placement, overshoot = Placement(np.zeros(2), START_HEADING), 0.0
    projects = bool(constraints.keys) or constraints.path is not None or settings.loop  # else the root is free
    total = len(sampler.timesteps)
    report_step(on_step, 0, total)
    for done, t in enumerate(sampler.timesteps, 1):
        x0 = blend(model.predict_x0(x[0][window_frames], int(t), c.cond, settings.guidance), c.windows, n)[None]
        x0 = impute(x0, c.targets)
        if c.turn_targets or projects:  # the root, in metres and radians
            feats = model.denormalise(x0[0])
            if c.turn_targets:  # before the constraints: keys, a path or a loop decide the heading where they apply
                feats = steer_turns(feats, c.turn_targets, settings.turn_strength)
            if projects:
                feats, placement, overshoot = constraints.fit(feats, settings.loop)
            x0 = model.normalise(feats, slice(None))[None].astype(np.float32)
        x = sampler.step(x0, int(t), x, rng)
        report_step(on_step, done, total)
    return x, placement, overshoot


def decode_motion(model: MotionModel, x: np.ndarray, settings: Settings, constraints: Constraints,
                  placement: Placement) -> tuple[MotionClip, np.ndarray]:
    """The clip the features ``x`` describe, standing on what holds it up, and the features in
    model units (a loop's with its first frame again at the end)."""
    feats = model.denormalise(x[0])
    if settings.loop:  # the frame after the last is the first again: decode it to learn the cycle's offset
        feats = np.concatenate([feats, feats[:1]])
    clip = decode(feats, GENERATED_FPS, placement.xy, placement.heading)
    if not constraints.fixes_height():
        clip = on_ground(clip)  # the predicted root height drifts by a few cm
        clip = supported(clip, settings.seat_height)  # no floating: on the floor, a seat, or a jump
    # a continued motion's velocity, not only its pose, at frame 0 (before the feet are fixed,
    # so the carried swing does not slide a planted foot)
    return constraints.carry(clip), feats


def clean_up(clip: MotionClip, feats: np.ndarray, n: int, settings: Settings, constraints: Constraints) -> MotionClip:
    """Cleanup of the ``n`` generated frames (``settings.cleanup``): pops eased out, then the feet
    planted; keyed frames left as keyed."""
    if not settings.cleanup:
        return clip
    raw = clip.slice(0, n) if settings.loop else clip
    body = ease_pops(raw)  # before the feet are pinned, which the easing would unpin
    contacts = detect_contacts(body.positions(), feats[:n, CONTACT_FEATURES])
    if settings.loop:  # cleaned across the seam, so the cycle still runs into its start
        offset = clip.root_translation[n] - clip.root_translation[0]
        return close_cycle(fix_feet_cyclic(body, contacts, offset), offset)
    clip = fix_feet(body, contacts)
    if constraints.keys:  # keyed frames are the keys, not the cleanup's variant of them
        clip = blend_towards(clip, raw, key_weights([k.frame for k in constraints.keys], n))
    return clip


def deliver(clip: MotionClip, settings: Settings) -> MotionClip:
    """The clip at ``settings.fps``, in place when asked."""
    clip = at_fps(clip, settings.fps)
    return in_place(clip) if settings.in_place else clip


def label(clip: MotionClip, timeline: Timeline, prompt: str | None, guides: list[Guide], picked: set[int],
          spans: list[tuple[int, int]], c: Conditioning, settings: Settings, constraints: Constraints, model_id: str) -> None:
    """Write onto ``clip`` what it records of how it was made: text, sub-actions, guides (frames
    at the clip's rate), seed, model and the generation's settings."""
    scale = settings.fps / GENERATED_FPS
    steered = {(t.start, t.stop): t.turn for t in c.turn_targets}  # what each span's frames turn by
    clip.text = prompt if prompt is not None else "; ".join(e.text for e in timeline.entries)
    clip.sub_actions = [e.text for e in timeline.entries]
    clip.guides = [g.as_record() | {"picked": i in picked, "frames": [round(a * scale), round(b * scale)],
                                    "guide_frame": None if f is None else round(f * scale)}
                   for i, (g, (a, b), f) in enumerate(zip(guides, spans, c.guide_frames))]
    clip.seed = settings.seed
    clip.model = model_id
    clip.generation = settings.provenance() | constraints.provenance() | {
        "durations": [round((b - a) / GENERATED_FPS, 3) for a, b in spans], "windows": len(c.windows),
        "turns": [round(float(np.degrees(steered[span])), 1) if span in steered else None for span in spans],
        "turn_seed": int(c.turn_seed)}
