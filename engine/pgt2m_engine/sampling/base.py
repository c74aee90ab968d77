"""What every sampler shares: the noise schedule, the strided timesteps and forward noising."""

from __future__ import annotations

import numpy as np

from .. import defaults
from .schedule import DEFAULT_SCHEDULE, Schedule, add_noise, previous_timestep, strided_timesteps


class Sampler:
    """A sampler over a model's noise ``schedule`` (its ``model.json``'s); subclasses define ``step``.

    ``set_timesteps(n)`` picks the ``n`` timesteps sampling visits (``timesteps``, descending),
    ``step(x0_pred, t, x_t, rng)`` turns the model's x0 prediction at ``t`` into the next, less
    noisy sample, and ``add_noise(x0, noise, t)`` is the forward process ``q(x_t | x_0)``.
    """

    def __init__(self, schedule: Schedule = DEFAULT_SCHEDULE):
        self.alphas_cumprod = schedule.alphas_cumprod()
        self.train_timesteps = schedule.train_timesteps
        self.set_timesteps(defaults.STEPS)  # the generation default, until the caller sets its own

    def set_timesteps(self, n: int) -> None:
        self.timesteps = strided_timesteps(n, self.train_timesteps)

    def alphas(self, t: int) -> tuple[float, float] | None:
        """``(alpha_bar_t, alpha_bar_prev)`` of the step from ``t``, or None after the last step."""
        prev = previous_timestep(self.timesteps, t)
        return None if prev < 0 else (float(self.alphas_cumprod[t]), float(self.alphas_cumprod[prev]))

    def step(self, x0_pred: np.ndarray, t: int, x_t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        raise NotImplementedError

    def add_noise(self, x0: np.ndarray, noise: np.ndarray, t: np.ndarray | int) -> np.ndarray:
        return add_noise(self.alphas_cumprod, x0, noise, t)
