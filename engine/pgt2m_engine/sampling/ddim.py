"""DDIM sampling (Song et al. 2021, "Denoising Diffusion Implicit Models") in few steps, from x0
predictions."""

from __future__ import annotations

import numpy as np

from .base import Sampler
from .schedule import DEFAULT_SCHEDULE, Schedule


class DDIMSampler(Sampler):
    """Eq. 12 of Song et al.: ``x_prev = sqrt(a_prev) x0 + sqrt(1 - a_prev - sigma^2) eps + sigma z``
    with ``eps`` the noise implied by ``x0_pred`` and ``sigma`` from eq. 16 scaled by ``eta``
    (``eta = 0``: deterministic)."""

    def __init__(self, schedule: Schedule = DEFAULT_SCHEDULE, eta: float = 0.0):
        self.eta = eta
        super().__init__(schedule)

    def step(self, x0_pred: np.ndarray, t: int, x_t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        a = self.alphas(t)
        if a is None:
            return x0_pred
        a_t, a_p = a
        eps = (x_t - np.sqrt(a_t) * x0_pred) / np.sqrt(1 - a_t)
        sigma = self.eta * np.sqrt((1 - a_p) / (1 - a_t) * (1 - a_t / a_p))
        x = np.sqrt(a_p) * x0_pred + np.sqrt(max(1 - a_p - sigma**2, 0.0)) * eps
        if sigma > 0:
            x = x + sigma * rng.standard_normal(x_t.shape)
        return x.astype(x_t.dtype)
