"""Ancestral DDPM sampling over the full schedule (Ho et al. 2020), from x0 predictions."""

from __future__ import annotations

import numpy as np

from .schedule import TRAIN_TIMESTEPS, add_noise, cosine_alphas_cumprod, previous_timestep, strided_timesteps


class DDPMSampler:
    """Posterior ``q(x_{t-1} | x_t, x0)`` sampling; ``set_timesteps(n)`` strides the T steps."""

    def __init__(self, train_timesteps: int = TRAIN_TIMESTEPS):
        self.alphas_cumprod = cosine_alphas_cumprod(train_timesteps)
        self.train_timesteps = train_timesteps
        self.set_timesteps(train_timesteps)

    def set_timesteps(self, n: int) -> None:
        self.timesteps = strided_timesteps(n, self.train_timesteps)

    def step(self, x0_pred: np.ndarray, t: int, x_t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``x_{t_prev}`` from the model's ``x0_pred`` at step ``t`` (``x0_pred`` itself at the end)."""
        prev = previous_timestep(self.timesteps, t)
        if prev < 0:
            return x0_pred
        a_t, a_p = self.alphas_cumprod[t], self.alphas_cumprod[prev]
        beta = 1 - a_t / a_p  # the strided step's effective beta
        mean = (np.sqrt(a_p) * beta / (1 - a_t)) * x0_pred + (np.sqrt(a_t / a_p) * (1 - a_p) / (1 - a_t)) * x_t
        var = beta * (1 - a_p) / (1 - a_t)
        return (mean + np.sqrt(var) * rng.standard_normal(x_t.shape)).astype(x_t.dtype)

    def add_noise(self, x0: np.ndarray, noise: np.ndarray, t: np.ndarray | int) -> np.ndarray:
        return add_noise(self.alphas_cumprod, x0, noise, t)
