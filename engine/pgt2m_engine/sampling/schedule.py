"""The noise schedule shared by training and sampling: cosine (Nichol & Dhariwal 2021), T=1000."""

from __future__ import annotations

import numpy as np

TRAIN_TIMESTEPS = 1000


def cosine_alphas_cumprod(T: int = TRAIN_TIMESTEPS, s: float = 0.008) -> np.ndarray:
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
