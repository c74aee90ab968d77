"""Frames <-> tokens (numpy; shared by training and generation).

One token covers ``DOWN = 4`` consecutive frames. A motion of ``n`` frames is padded to
``4 * ceil(n / 4)`` frames, and the decoder's output is cut back to ``n``. The per-frame
sub-action weights the diffusion model reads (``frame_sub``, :func:`~..control.spans.frame_weights`)
become per-token weights by averaging each token's frames, so a token on a boundary between two
sub-actions reads both.
"""

from __future__ import annotations

import numpy as np

DOWN = 4  # frames per token: the VQ-VAE's two stride-2 stages (MoMask's rate)


def token_count(frames: int) -> int:
    """Tokens covering ``frames`` frames."""
    return -(-frames // DOWN)


def padded_frames(x: np.ndarray, pad: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``x (B, N, D)`` and its padding flags ``pad (B, N)`` (True on padding; None: none) padded
    to a multiple of 4 frames."""
    b, n = x.shape[:2]
    extra = token_count(n) * DOWN - n
    pad = np.zeros((b, n), bool) if pad is None else pad
    if extra:
        x = np.concatenate([x, np.zeros((b, extra) + x.shape[2:], x.dtype)], axis=1)
        pad = np.concatenate([pad, np.ones((b, extra), bool)], axis=1)
    return x, pad


def token_pad(pad: np.ndarray) -> np.ndarray:
    """Per-frame padding ``(B, 4T)`` -> per-token ``(B, T)``: a token is padding when all of its
    frames are."""
    return pad.reshape(pad.shape[0], -1, DOWN).all(axis=2)


def token_weights(frame_sub: np.ndarray) -> np.ndarray:
    """Per-frame sub-action weights ``(B, N, S)`` -> per-token ``(B, T, S)``, each token's row the
    mean of its frames' rows, renormalised to sum to 1 (padding frames have all-zero rows and
    padding tokens stay zero)."""
    b, n, s = frame_sub.shape
    padded, _ = padded_frames(frame_sub)
    w = padded.reshape(b, -1, DOWN, s).sum(axis=2)
    total = w.sum(axis=2, keepdims=True)
    return np.where(total > 0, w / np.maximum(total, 1e-12), 0.0).astype(np.float32)
