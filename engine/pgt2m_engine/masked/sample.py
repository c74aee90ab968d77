"""The masked model's sampling stage: what :func:`..stages.denoise` is for the diffusion model.

Every window of the generator's conditioning is sampled at once: base tokens by iterative
unmasking (``settings.steps`` iterations, guided by ``settings.guidance``), each residual layer
in one guided pass (argmax), then decoded to standardised features. The windows' features are
blended, and the stage after that is the diffusion model's own: :func:`..stages.denoise` run for
one DDIM step on the decoded motion (the last DDIM step returns its x0 estimate), so the guide
poses, held postures and keyed poses are imputed, the turns steered and keys, paths and loops
projected by the same code. The difference: the diffusion model does this at every step and
denoises around it; here it is done once, on the decoded motion (docs/masked.md).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..progress import report_step
from ..sampling.schedule import DEFAULT_SCHEDULE
from .tokens import token_count, token_weights
from .unmask import unmask


class _Decoded:
    """The decoded motion posing as a denoiser whose every x0 prediction it is, for the one-step
    pass of :func:`..stages.denoise`."""

    base = "diffusion"
    schedule = DEFAULT_SCHEDULE

    def __init__(self, model, windows: np.ndarray):
        self.model, self.windows = model, windows  # windows: (K, W, 140) standardised features

    def predict_x0(self, x_t, t, cond, guidance) -> np.ndarray:
        return self.windows

    def normalise(self, values, columns=slice(None)):
        return self.model.normalise(values, columns)

    def denormalise(self, x):
        return self.model.denormalise(x)


def sample_windows(model, cond: dict[str, np.ndarray], frames: int, iterations: int, guidance: float,
                   rng: np.random.Generator, on_iteration=None) -> np.ndarray:
    """Standardised features ``(K, frames, 140)`` of ``K`` windows conditioned by ``cond``
    (``f_text``, ``sub_text``, ``f_pose`` and per-frame ``frame_sub (K, frames, S)``)."""
    tokens = token_count(frames)
    token_cond = {k: v for k, v in cond.items() if k != "frame_sub"} | {"token_sub": token_weights(cond["frame_sub"])}
    rows = cond["f_text"].shape[0]
    base = unmask(lambda codes: model.base_logits(codes, token_cond, guidance), rows, tokens, model.codes, iterations,
                  rng, on_iteration=on_iteration)
    codes = np.zeros((rows, tokens, model.code_layers), np.int64)
    codes[..., 0] = base
    for layer in range(1, model.code_layers):
        codes[..., layer] = model.residual_logits(codes, layer, token_cond, guidance).argmax(-1)
    return model.decode(codes)[:, :frames]


def denoise_masked(model, c, settings, constraints, n: int, rng: np.random.Generator, on_step=None):
    """``(1, n, 140)`` standardised features, where the root was placed and how far the motion
    overshoots its path (m), as :func:`..stages.denoise` returns them; ``settings.steps`` is the
    number of unmasking iterations."""
    from ..stages import denoise

    total = settings.steps + 1  # the iterations, then the residual layers and the decoder
    report_step(on_step, 0, total)
    frames = len(c.windows[0].frames)
    windows = sample_windows(model, c.cond, frames, settings.steps, settings.guidance, rng,
                             lambda i: report_step(on_step, i, total))
    out = denoise(_Decoded(model, windows), c, replace(settings, steps=1, sampler="ddim"), constraints, n, rng)
    report_step(on_step, total, total)
    return out
