"""The noise schedule shared by training and sampling: cosine (Nichol & Dhariwal 2021), T=1000.

A model folder's ``model.json`` records the schedule it was trained with (``"schedule"``,
:meth:`Schedule.as_record`), so the folder says how it must be sampled; one without the record
was trained with :data:`DEFAULT_SCHEDULE`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TRAIN_TIMESTEPS = 1000
COSINE_OFFSET = 0.008  # Nichol & Dhariwal's s: keeps beta_0 from vanishing
MAX_TRAIN_TIMESTEPS = 100_000  # a model.json asking for more is broken, not a schedule


class ScheduleError(ValueError):
    """A schedule record that does not describe a cosine schedule this engine can sample."""


@dataclass(frozen=True)
class Schedule:
    """The noise schedule a model was trained with: cosine over ``train_timesteps`` with offset ``offset``."""

    train_timesteps: int = TRAIN_TIMESTEPS
    offset: float = COSINE_OFFSET

    def alphas_cumprod(self) -> np.ndarray:
        return cosine_alphas_cumprod(self.train_timesteps, self.offset)

    def as_record(self) -> dict:
        """What ``model.json`` stores under ``"schedule"``."""
        return {"kind": "cosine", "train_timesteps": self.train_timesteps, "offset": self.offset}

    @classmethod
    def from_record(cls, record: object) -> "Schedule":
        """The schedule ``model.json`` records; None (a model exported without the record) is the default."""
        if record is None:
            return DEFAULT_SCHEDULE
        if not isinstance(record, dict) or record.get("kind") != "cosine":
            raise ScheduleError(f"schedule must be {{\"kind\": \"cosine\", ...}}, got {record!r:.80}")
        t, s = record.get("train_timesteps"), record.get("offset")
        if isinstance(t, bool) or not isinstance(t, int) or not 1 <= t <= MAX_TRAIN_TIMESTEPS:
            raise ScheduleError(f"schedule train_timesteps must be a whole number 1..{MAX_TRAIN_TIMESTEPS}, got {t!r}")
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not 0 <= s < 1:
            raise ScheduleError(f"schedule offset must be a number 0..1, got {s!r}")
        return cls(t, float(s))


DEFAULT_SCHEDULE = Schedule()


def cosine_alphas_cumprod(T: int = TRAIN_TIMESTEPS, s: float = COSINE_OFFSET) -> np.ndarray:
    """``alpha_bar_t`` for t = 0..T-1, ``(T,)`` float64, with each step's beta clipped at 0.999."""
    steps = np.arange(T + 1, dtype=np.float64) / T
    f = np.cos((steps + s) / (1 + s) * np.pi / 2) ** 2
    betas = np.clip(1 - f[1:] / f[:-1], 0.0, 0.999)
    return np.cumprod(1.0 - betas)


def add_noise(alphas_cumprod: np.ndarray, x0: np.ndarray, noise: np.ndarray, t: np.ndarray | int) -> np.ndarray:
    """``q(x_t | x_0)``: ``sqrt(a_t) x0 + sqrt(1 - a_t) noise``; ``t`` per batch item ``(B,)`` or scalar."""
    a = np.asarray(alphas_cumprod[np.asarray(t)], dtype=np.float64)
    a = a.reshape(a.shape + (1,) * (x0.ndim - a.ndim))
    return (np.sqrt(a) * x0 + np.sqrt(1 - a) * noise).astype(x0.dtype)


def strided_timesteps(n: int, T: int = TRAIN_TIMESTEPS) -> np.ndarray:
    """``n`` sampling timesteps ``(n,)`` from T-1 down to 0, evenly strided."""
    if not 1 <= n <= T:
        raise ValueError(f"steps must be 1..{T}, got {n}")
    return np.linspace(T - 1, 0, n).round().astype(np.int64)


def previous_timestep(timesteps: np.ndarray, t: int) -> int:
    """The timestep after ``t`` in the (descending) sampling sequence, or -1 after the last."""
    i = int(np.searchsorted(-timesteps, -t))
    return int(timesteps[i + 1]) if i + 1 < len(timesteps) else -1
