"""Deterministic DDIM sampling (Song et al. 2021) in few steps, from x0 predictions."""

from __future__ import annotations

import numpy as np

from .schedule import TRAIN_TIMESTEPS, add_noise, cosine_alphas_cumprod, previous_timestep, strided_timesteps


class DDIMSampler:
    """``eta = 0`` DDIM: the noise direction implied by ``x0_pred`` carries to the next step."""

    def __init__(self, train_timesteps: int = TRAIN_TIMESTEPS, eta: float = 0.0):
        self.alphas_cumprod = cosine_alphas_cumprod(train_timesteps)
        self.train_timesteps = train_timesteps
        self.eta = eta
        self.set_timesteps(20)

    def set_timesteps(self, n: int) -> None:
        self.timesteps = strided_timesteps(n, self.train_timesteps)

    def step(self, x0_pred: np.ndarray, t: int, x_t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        prev = previous_timestep(self.timesteps, t)
        if prev < 0:
            return x0_pred
        a_t, a_p = self.alphas_cumprod[t], self.alphas_cumprod[prev]
        eps = (x_t - np.sqrt(a_t) * x0_pred) / np.sqrt(1 - a_t)
        sigma = self.eta * np.sqrt((1 - a_p) / (1 - a_t) * (1 - a_t / a_p))
        x = np.sqrt(a_p) * x0_pred + np.sqrt(np.maximum(1 - a_p - sigma**2, 0.0)) * eps
        if sigma > 0:
            x = x + sigma * rng.standard_normal(x_t.shape)
        return x.astype(x_t.dtype)

    def add_noise(self, x0: np.ndarray, noise: np.ndarray, t: np.ndarray | int) -> np.ndarray:
        return add_noise(self.alphas_cumprod, x0, noise, t)
