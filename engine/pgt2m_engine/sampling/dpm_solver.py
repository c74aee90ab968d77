"""DPM-Solver++(2M) (Lu et al. 2022, "DPM-Solver++: Fast Solver for Guided Sampling of Diffusion
Probabilistic Models", Algorithm 2), from x0 predictions: a second-order multistep solver of the
probability-flow ODE, so few steps follow the ODE as closely as many DDIM steps."""

from __future__ import annotations

import numpy as np

from .base import Sampler


class DPMSolverPP2MSampler(Sampler):
    """With ``lambda = log(alpha / sigma)`` (``alpha = sqrt(a_t)``, ``sigma = sqrt(1 - a_t)``) and
    ``h = lambda_prev - lambda_t``, one step is (Lu et al. eq. 9 and Algorithm 2)
    ``x_prev = sigma_prev / sigma_t x_t - alpha_prev (exp(-h) - 1) D`` with ``D`` the x0 prediction
    at the first step (DDIM) and ``D = (1 + 1 / 2r) x0 - 1 / 2r x0_last``, ``r = h_last / h``, after
    it. The x0 prediction of the last step is returned as it is, as DDIM does.

    Stateful: ``step`` must see the timesteps in order; ``set_timesteps`` starts afresh."""

    default_steps = 10

    def set_timesteps(self, n: int) -> None:
        super().set_timesteps(n)
        self._last: tuple[np.ndarray, float] | None = None  # (x0 prediction, h) of the previous step

    def step(self, x0_pred: np.ndarray, t: int, x_t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        a = self.alphas(t)
        if a is None:
            return x0_pred
        (alpha_t, sigma_t), (alpha_p, sigma_p) = (_alpha_sigma(v) for v in a)
        h = np.log(alpha_p / sigma_p) - np.log(alpha_t / sigma_t)
        d = x0_pred.astype(np.float64)
        if self._last is not None:
            x0_last, h_last = self._last
            r = h_last / h
            d = (1 + 0.5 / r) * d - (0.5 / r) * x0_last
        self._last = (x0_pred.astype(np.float64), h)
        x = (sigma_p / sigma_t) * x_t - alpha_p * np.expm1(-h) * d
        return x.astype(x_t.dtype)


def _alpha_sigma(alpha_bar: float) -> tuple[float, float]:
    return float(np.sqrt(alpha_bar)), float(np.sqrt(1 - alpha_bar))
