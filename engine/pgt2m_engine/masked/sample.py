"""The masked model's sampling stage: what :func:`..stages.denoise` is for the diffusion model.

Every window of the generator's conditioning is sampled at once: base tokens by iterative
unmasking (``settings.steps`` iterations, guided by ``settings.guidance``), each residual layer
in one guided pass (argmax), then decoded to standardised features. The windows' features are
blended, and the stage after that is the diffusion model's own: :func:`..stages.denoise` run for
one DDIM step on the decoded motion (the last DDIM step returns its x0 estimate), so the guide
poses, held postures and keyed poses are imputed, the turns steered and keys, paths and loops
projected by the same code. The difference: the diffusion model does this at every step and
denoises around it; here it is done on the decoded motion, with one re-sampling pass around keyed
poses (:func:`denoise_masked`; docs/masked.md).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..progress import report_step
from ..sampling.schedule import DEFAULT_SCHEDULE
from .tokens import DOWN, padded_frames, token_count, token_weights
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
                   rng: np.random.Generator, on_iteration=None, known: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Standardised features ``(K, frames, 140)`` of ``K`` windows conditioned by ``cond``
    (``f_text``, ``sub_text``, ``f_pose`` and per-frame ``frame_sub (K, frames, S)``); ``known``:
    ``(codes (K, T, Q), flags (K, T))``, the tokens kept where flagged."""
    tokens = token_count(frames)
    token_cond = {k: v for k, v in cond.items() if k != "frame_sub"} | {"token_sub": token_weights(cond["frame_sub"])}
    rows = cond["f_text"].shape[0]
    base = unmask(lambda codes: model.base_logits(codes, token_cond, guidance), rows, tokens, model.codes, iterations,
                  rng, on_iteration=on_iteration, known=None if known is None else (known[0][..., 0], known[1]))
    codes = np.zeros((rows, tokens, model.code_layers), np.int64)
    codes[..., 0] = base
    for layer in range(1, model.code_layers):
        codes[..., layer] = model.residual_logits(codes, layer, token_cond, guidance).argmax(-1)
        if known is not None:
            codes[..., layer] = np.where(known[1], known[0][..., layer], codes[..., layer])
    return model.decode(codes)[:, :frames]


def keyed_tokens(windows, keyed: list[int], tokens: int) -> np.ndarray:
    """``(K, T)`` flags: the tokens of each window that hold a keyed frame."""
    flags = np.zeros((len(windows), tokens), bool)
    for w, window in enumerate(windows):
        at = {int(f): i for i, f in enumerate(window.frames)}
        for f in keyed:
            if f in at:
                flags[w, at[f] // DOWN] = True
    return flags


def denoise_masked(model, c, settings, constraints, n: int, rng: np.random.Generator, on_step=None):
    """``(1, n, 140)`` standardised features, where the root was placed and how far the motion
    overshoots its path (m), as :func:`..stages.denoise` returns them; ``settings.steps`` is the
    number of unmasking iterations.

    With keyed poses, a second pass: the motion with the keys imposed is encoded back to tokens,
    the tokens that hold keyed frames are kept and the others sampled again around them, so the
    frames near a key lead into it (MoMask's temporal inpainting), then the keys are imposed again
    (by a smaller displacement)."""
    from ..stages import denoise

    keyed = sorted({k.frame for k in constraints.keys if k.rotations is not None})
    passes = 2 if keyed else 1
    total = passes * settings.steps + 1
    report_step(on_step, 0, total)
    frames = len(c.windows[0].frames)
    one_step = replace(settings, steps=1, sampler="ddim")
    known = None
    for p in range(passes):
        windows = sample_windows(model, c.cond, frames, settings.steps, settings.guidance, rng,
                                 lambda i: report_step(on_step, p * settings.steps + i, total), known)
        out = denoise(_Decoded(model, windows), c, one_step, constraints, n, rng)
        if p + 1 < passes:
            x, _ = padded_frames(out[0][0][np.stack([w.frames for w in c.windows])])
            known = (model.encode(x), keyed_tokens(c.windows, keyed, token_count(frames)))
    report_step(on_step, total, total)
    return out
