"""Ancestral DDPM sampling over the full schedule (Ho et al. 2020, "Denoising Diffusion
Probabilistic Models"), from x0 predictions."""

from __future__ import annotations

import numpy as np

from .base import Sampler


class DDPMSampler(Sampler):
    """Draws from the posterior ``q(x_prev | x_t, x0)`` (Ho et al. eq. 6-7): mean
    ``sqrt(a_prev) beta / (1 - a_t) x0 + sqrt(a_t / a_prev) (1 - a_prev) / (1 - a_t) x_t`` and
    variance ``beta (1 - a_prev) / (1 - a_t)``, with ``beta = 1 - a_t / a_prev`` the strided step's."""

    def step(self, x0_pred: np.ndarray, t: int, x_t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        a = self.alphas(t)
        if a is None:
            return x0_pred
        a_t, a_p = a
        beta = 1 - a_t / a_p
        mean = (np.sqrt(a_p) * beta / (1 - a_t)) * x0_pred + (np.sqrt(a_t / a_p) * (1 - a_p) / (1 - a_t)) * x_t
        var = beta * (1 - a_p) / (1 - a_t)
        return (mean + np.sqrt(var) * rng.standard_normal(x_t.shape)).astype(x_t.dtype)
