"""Diffusion samplers (numpy; the model never lives in a sampler, so samplers swap freely; the
shared schedule and stepping live in :class:`base.Sampler`).

Each sampler has ``set_timesteps(n)``, ``timesteps``, ``step(x0_pred, t, x_t, rng)`` and
``add_noise(x0, noise, t)``. The model predicts x0 (as MDM does); the sampler turns that into
the next, less noisy sample.
"""

from .ddim import DDIMSampler
from .ddpm import DDPMSampler
from .schedule import DEFAULT_SCHEDULE, TRAIN_TIMESTEPS, Schedule, cosine_alphas_cumprod

SAMPLERS = {"ddim": DDIMSampler, "ddpm": DDPMSampler}

__all__ = ["DDIMSampler", "DDPMSampler", "DEFAULT_SCHEDULE", "SAMPLERS", "Schedule", "TRAIN_TIMESTEPS", "cosine_alphas_cumprod"]
