"""Iterative unmasking with confidence-based re-masking (MaskGIT, Chang et al. 2022; MoMask's
base-layer inference), numpy only.

All ``T`` base tokens start as the mask id. Each iteration predicts every position (guided
logits from the caller), samples a code at every masked position (top-k filtered, Gumbel-max),
and then re-masks the least confident of the positions decided in this iteration so that
``floor(T * cos(pi / 2 * (i + 1) / L))`` stay masked after iteration ``i`` of ``L``: many tokens
are decided late, few early, none are left after the last. Confidence is the log probability of
the sampled code plus Gumbel noise that fades over the iterations (randomness in *which*
positions are decided, MaskGIT's choice temperature). Tokens decided in an earlier iteration, and
known tokens (keyed frames), are kept.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

TOP_K_SHARE = 0.1  # sample among the most likely 10 % of codes (MoMask's top-k threshold 0.9)
CHOICE_NOISE = 1.0  # Gumbel noise on the confidence at the first iteration, fading to 0


def masked_after(tokens: int, i: int, iterations: int) -> int:
    """How many of ``tokens`` are still masked after iteration ``i`` (0-based) of ``iterations``."""
    return int(np.floor(tokens * np.cos(np.pi / 2 * (i + 1) / iterations)))


def _log_softmax(x: np.ndarray) -> np.ndarray:
    x = x - x.max(axis=-1, keepdims=True)
    return x - np.log(np.exp(x).sum(axis=-1, keepdims=True))


def unmask(logits_of: Callable[[np.ndarray], np.ndarray], rows: int, tokens: int, codes: int, iterations: int,
           rng: np.random.Generator, temperature: float = 1.0, on_iteration: Callable[[int], None] | None = None,
           known: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Base codes ``(rows, tokens)`` int64. ``logits_of(codes (rows, tokens)) -> (rows, tokens,
    codes)``: guided logits for the current codes (mask id ``codes`` where undecided).
    ``known``: ``(codes (rows, tokens), flags (rows, tokens))``, codes kept where flagged, the
    rest sampled around them (MoMask's temporal inpainting; the schedule counts the free ones)."""
    current = np.full((rows, tokens), codes, np.int64)
    masked = np.ones((rows, tokens), bool)
    if known is not None:
        current, masked = np.where(known[1], known[0], current), ~known[1]
    free = masked.sum(axis=1)
    keep_top = max(1, int(np.ceil(codes * TOP_K_SHARE)))
    for i in range(iterations):
        logp = _log_softmax(logits_of(current).astype(np.float64) / max(temperature, 1e-6))
        cutoff = np.partition(logp, -keep_top, axis=-1)[..., -keep_top][..., None]
        filtered = np.where(logp >= cutoff, logp, -np.inf)
        sampled = np.argmax(filtered + rng.gumbel(size=filtered.shape), axis=-1)
        current = np.where(masked, sampled, current)
        fade = CHOICE_NOISE * (1 - (i + 1) / iterations)
        confidence = np.take_along_axis(logp, sampled[..., None], -1)[..., 0] + fade * rng.gumbel(size=sampled.shape)
        confidence = np.where(masked, confidence, np.inf)  # decided before: never re-masked
        still = np.array([masked_after(int(f), i, iterations) for f in free])
        rank = np.argsort(np.argsort(confidence, axis=1), axis=1)  # 0: the least confident
        masked = rank < still[:, None]
        current = np.where(masked, codes, current)
        if on_iteration is not None:
            on_iteration(i + 1)
    return current
