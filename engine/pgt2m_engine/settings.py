"""Generation settings and their one validation (:meth:`Settings.check`), shared by the
generator, the CLI and the add-on."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import defaults
from .motion.clip import GENERATED_FPS
from .errors import Pgt2mError
from .sampling import SAMPLERS


class GenerationError(Pgt2mError, ValueError):
    """Bad generation settings or missing model files."""


# the base models (docs/masked.md) and what each samples with by default: the diffusion model's
# DDIM steps and guidance (defaults.py), the masked model's unmasking iterations (MoMask's 10) and
# guidance on its logits
BASES = ("diffusion", "masked")
DEFAULT_BASE = "diffusion"  # the better of the two on this corpus (docs/masked.md)
BASE_STEPS = {"diffusion": defaults.STEPS, "masked": 10}
BASE_GUIDANCE = {"diffusion": defaults.GUIDANCE, "masked": 2.0}


def check_base(base: str) -> str:
    """``base`` if it names a base model, else a one-line error."""
    if base not in BASES:
        raise GenerationError(f"unknown base model {base!r}; use one of {', '.join(BASES)}")
    return base


@dataclass
class Settings:
    seconds: float = defaults.SECONDS
    seed: int = 0
    steps: int = defaults.STEPS
    guidance: float = defaults.GUIDANCE
    sampler: str = defaults.SAMPLER
    cleanup: bool = True
    picks: dict[int, int] = field(default_factory=dict)  # sub-action index -> pose id
    durations: list[float] | None = None  # seconds per sub-action (scaled to fill the clip); None: the duration model
    pose_strength: float = defaults.POSE_STRENGTH  # pull towards each guide pose at its frame (0 = off)
    turn_strength: float = defaults.TURN_STRENGTH  # steer each sub-action's net turn to its stated or learned one (0 = off)
    # ablations of the paper's Table 5 (pgt2m eval table): retrieve with the whole prompt / the
    # cluster's first pose instead of a random one
    split_text: bool = True
    random_selection: bool = True
    loop: bool = False  # a cycle: the last frame runs into the first (plus one closing frame)
    in_place: bool = False  # ground-plane root motion removed, kept as the clip's root_motion channel
    fps: float = GENERATED_FPS  # frame rate of the written clip (generated at 20 fps, then resampled)
    seat_height: float = defaults.SEAT_HEIGHT  # m: what a sitting body sits on (0.45: a chair, 0: the floor)
    base: str = DEFAULT_BASE  # the base model the caller opens (open_model); steps are its iterations for "masked"

    def frames(self) -> int:
        """Frames generated at 20 fps; a loop's count is rounded up so its closing frame falls on a
        frame of ``fps`` too."""
        n = round(self.seconds * GENERATED_FPS)
        if self.loop:
            rate = int(GENERATED_FPS)
            step = rate // math.gcd(rate, round(self.fps))
            n = -(-n // step) * step
        return n

    def provenance(self) -> dict:
        """What a clip records of how it was sampled."""
        return {"sampler": self.sampler, "steps": self.steps, "guidance": self.guidance, "pose_strength": self.pose_strength,
                "turn_strength": self.turn_strength,
                "cleanup": self.cleanup, "split_text": self.split_text, "random_selection": self.random_selection,
                "loop": self.loop, "in_place": self.in_place, "fps": self.fps, "seat_height": self.seat_height}

    def check(self) -> None:
        """The one validation of generation settings; raises :class:`GenerationError` naming the
        setting. The CLI and the add-on call it before the model loads, to fail at once; the
        generator calls it again for callers of the Python API (it costs microseconds)."""
        if not defaults.MIN_SECONDS <= self.seconds <= defaults.MAX_SECONDS:
            raise GenerationError(f"length {self.seconds:g} s is out of range: {defaults.MIN_SECONDS:g}..{defaults.MAX_SECONDS:g} s")
        if self.steps < 1 or self.steps > 1000:
            raise GenerationError(f"steps must be 1..1000, got {self.steps}")
        if self.sampler not in SAMPLERS:
            raise GenerationError(f"unknown sampler {self.sampler!r}; use one of {', '.join(SAMPLERS)}")
        if not np.isfinite(self.guidance) or not 0 <= self.guidance <= defaults.MAX_GUIDANCE:
            raise GenerationError(f"guidance must be 0..{defaults.MAX_GUIDANCE:g}, got {self.guidance}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed <= defaults.MAX_SEED:
            raise GenerationError(f"seed must be a whole number 0..{defaults.MAX_SEED}, got {self.seed}")
        if not np.isfinite(self.pose_strength) or not 0 <= self.pose_strength <= 1:
            raise GenerationError(f"pose strength must be 0..1, got {self.pose_strength}")
        if not np.isfinite(self.turn_strength) or not 0 <= self.turn_strength <= 1:
            raise GenerationError(f"turn strength must be 0..1, got {self.turn_strength}")
        if not np.isfinite(self.seat_height) or not 0 <= self.seat_height <= defaults.MAX_SEAT_HEIGHT:
            raise GenerationError(f"seat height must be 0..{defaults.MAX_SEAT_HEIGHT:g} m, got {self.seat_height}")
        if self.fps not in defaults.FPS_CHOICES:
            raise GenerationError(f"fps must be one of {', '.join(f'{f:g}' for f in defaults.FPS_CHOICES)}, got {self.fps:g}")
        check_base(self.base)
        if self.durations is not None and not all(np.isfinite(d) and d > 0 for d in self.durations):
            raise GenerationError(f"durations must be positive seconds, got {', '.join(f'{d:g}' for d in self.durations)}")
