"""Samplers: shared interface, schedule, and that an exact x0 predictor recovers x0."""

import numpy as np
import pytest

from pgt2m_engine.sampling import SAMPLERS, cosine_alphas_cumprod


def test_cosine_schedule_is_monotone_from_clean_to_noise():
    a = cosine_alphas_cumprod()
    assert a.shape == (1000,) and np.all(np.diff(a) < 0) and a[0] > 0.999 and a[-1] < 1e-4


@pytest.mark.parametrize("name, steps", [("ddim", 10), ("ddim", 1), ("ddpm", 50), ("ddpm", 1000)])
def test_oracle_predictor_recovers_x0(name, steps):
    rng = np.random.default_rng(0)
    x0 = rng.normal(size=(1, 30, 140)).astype(np.float32)
    s = SAMPLERS[name]()
    s.set_timesteps(steps)
    assert s.timesteps[0] == 999 and len(s.timesteps) == steps and (steps == 1 or s.timesteps[-1] == 0)
    x = rng.standard_normal(x0.shape).astype(np.float32)
    for t in s.timesteps:
        x = s.step(x0, int(t), x, rng)
    np.testing.assert_allclose(x, x0, atol=1e-4)


@pytest.mark.parametrize("name", list(SAMPLERS))
def test_add_noise_matches_the_schedule(name):
    s = SAMPLERS[name]()
    x0, noise = np.ones((2, 3, 4)), np.zeros((2, 3, 4))
    out = s.add_noise(x0, noise, np.array([0, 999]))
    np.testing.assert_allclose(out[:, 0, 0], np.sqrt(s.alphas_cumprod[[0, 999]]))


def test_bad_step_counts():
    with pytest.raises(ValueError):
        SAMPLERS["ddim"]().set_timesteps(0)


@pytest.mark.parametrize("name", list(SAMPLERS))
def test_one_step_keeps_the_forward_marginal(name):
    # x_t ~ q(x_t | x0) and an exact x0 prediction: the next sample must follow q(x_prev | x0),
    # i.e. mean sqrt(abar_prev) x0 and variance 1 - abar_prev (checked by Monte Carlo)
    rng = np.random.default_rng(1)
    s = SAMPLERS[name]()
    s.set_timesteps(10)
    t, t_prev = int(s.timesteps[3]), int(s.timesteps[4])
    x0 = np.full((200_000, 1), 0.7)
    x_t = s.add_noise(x0, rng.standard_normal(x0.shape), np.full(len(x0), t))
    x_prev = s.step(x0, t, x_t, rng)
    a_p = s.alphas_cumprod[t_prev]
    assert abs(x_prev.mean() - np.sqrt(a_p) * 0.7) < 0.01
    assert abs(x_prev.var() - (1 - a_p)) < 0.01

