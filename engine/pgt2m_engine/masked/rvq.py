"""Residual vector-quantised VAE over the motion features (torch; training and export only).

``x (B, N, 140)`` standardised features -> 1-D convolutional encoder, two stride-2 stages (one
latent per ``tokens.DOWN = 4`` frames, MoMask's rate) -> ``z (B, T, c)`` -> ``Q`` quantisers in turn, each
coding what the ones before left over (residual quantisation) -> codes ``(B, T, Q)`` -> the sum
of their code vectors -> decoder (nearest-neighbour upsampling + convolutions) -> ``(B, 4T, 140)``.

Codebooks learn by exponential moving averages of their assigned latents (VQ-VAE-2), which needs
no codebook loss and trains steadily on small batches; a code no latent picked for a while is
reset to a random latent of the batch (dead-code restart). Quantiser dropout (MoMask): in
training each sample keeps only its first ``q ~ U{1..Q}`` layers, so the base layer alone must
decode to a whole motion and every residual layer refines it.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from ..motion.features import FEATURE_DIM


@dataclass(frozen=True)
class VQConfig:
    width: int = 128  # convolution channels
    code_dim: int = 64  # c: latent and code vector size
    codes: int = 256  # K: entries per codebook
    layers: int = 3  # Q: the base layer and Q - 1 residual layers
    res_blocks: int = 2  # residual conv blocks per stage
    decay: float = 0.99  # codebook EMA decay
    dead_after: float = 1.0  # a code used less than this (EMA count) is restarted
    quantizer_dropout: float = 0.5  # share of samples that keep a random number of layers


class ResBlock(nn.Module):
    """``(B, C, L) -> (B, C, L)``: two dilated convolutions with a skip (dilations grow the
    receptive field cheaply: 3 blocks see +-13 frames)."""

    def __init__(self, c: int, dilation: int):
        super().__init__()
        self.net = nn.Sequential(nn.SiLU(), nn.Conv1d(c, c, 3, padding=dilation, dilation=dilation), nn.SiLU(), nn.Conv1d(c, c, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.net(x)


def _stage(c: int, blocks: int) -> list[nn.Module]:
    return [ResBlock(c, 3 ** i) for i in range(blocks)]


class Encoder(nn.Module):
    """``(B, N, 140)`` with ``N`` a multiple of 4 -> ``(B, N / 4, c)``."""

    def __init__(self, cfg: VQConfig):
        super().__init__()
        w = cfg.width
        layers: list[nn.Module] = [nn.Conv1d(FEATURE_DIM, w, 3, padding=1)]
        for _ in range(2):
            layers += [nn.Conv1d(w, w, 4, stride=2, padding=1), *_stage(w, cfg.res_blocks)]
        layers += [nn.SiLU(), nn.Conv1d(w, cfg.code_dim, 3, padding=1)]
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x.transpose(1, 2)).transpose(1, 2)


class Decoder(nn.Module):
    """``(B, T, c)`` -> ``(B, 4T, 140)``."""

    def __init__(self, cfg: VQConfig):
        super().__init__()
        w = cfg.width
        layers: list[nn.Module] = [nn.Conv1d(cfg.code_dim, w, 3, padding=1)]
        for _ in range(2):
            layers += [*_stage(w, cfg.res_blocks), nn.Upsample(scale_factor=2, mode="nearest"), nn.Conv1d(w, w, 3, padding=1)]
        layers += [nn.SiLU(), nn.Conv1d(w, FEATURE_DIM, 3, padding=1)]
        self.net = nn.Sequential(*layers)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.net(z.transpose(1, 2)).transpose(1, 2)


class ResidualQuantizer(nn.Module):
    """``Q`` codebooks ``(Q, K, c)`` quantising a latent and then its residuals."""

    def __init__(self, cfg: VQConfig):
        super().__init__()
        self.cfg = cfg
        self.register_buffer("codebooks", torch.randn(cfg.layers, cfg.codes, cfg.code_dim) * 0.1)
        self.register_buffer("counts", torch.ones(cfg.layers, cfg.codes))  # EMA of assignments
        self.register_buffer("sums", self.codebooks.clone())  # EMA of assigned latents

    def nearest(self, r: torch.Tensor, q: int) -> torch.Tensor:
        """Code ids ``(M,)`` nearest to residuals ``r (M, c)`` in codebook ``q``."""
        book = self.codebooks[q]
        dist = (r * r).sum(-1, keepdim=True) - 2 * r @ book.T + (book * book).sum(-1)[None]
        return dist.argmin(-1)

    def forward(self, z: torch.Tensor, valid: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``z (B, T, c)``, ``valid (B, T)`` float -> the quantised latent with a straight-through
        gradient ``(B, T, c)``, codes ``(B, T, Q)`` and the commitment loss."""
        b, t, c = z.shape
        flat, keep_v = z.reshape(-1, c), valid.reshape(-1) > 0
        layers_kept = torch.full((b,), self.cfg.layers, device=z.device)
        if self.training:
            drop = torch.rand(b, device=z.device) < self.cfg.quantizer_dropout
            layers_kept = torch.where(drop, torch.randint(1, self.cfg.layers + 1, (b,), device=z.device), layers_kept)
        kept = layers_kept.repeat_interleave(t)
        residual, total, codes = flat.detach(), torch.zeros_like(flat), []
        for q in range(self.cfg.layers):
            idx = self.nearest(residual, q)
            vec = self.codebooks[q][idx] * (kept > q)[:, None]
            if self.training:
                self._ema_update(q, residual[keep_v & (kept > q)], idx[keep_v & (kept > q)])
            total, residual, codes = total + vec, residual - vec, codes + [idx]
        commit = (((flat - total.detach()) ** 2).sum(-1) * keep_v).sum() / (keep_v.sum() * c + 1e-9)
        quantised = flat + (total - flat).detach()  # straight-through: the decoder's gradient reaches the encoder
        return quantised.reshape(b, t, c), torch.stack(codes, -1).reshape(b, t, self.cfg.layers), commit

    @torch.no_grad()
    def _ema_update(self, q: int, r: torch.Tensor, idx: torch.Tensor) -> None:
        if len(idx) == 0:
            return
        onehot = nn.functional.one_hot(idx, self.cfg.codes).to(r.dtype)
        d = self.cfg.decay
        self.counts[q].mul_(d).add_(onehot.sum(0), alpha=1 - d)
        self.sums[q].mul_(d).add_(onehot.T @ r, alpha=1 - d)
        self.codebooks[q].copy_(self.sums[q] / self.counts[q].clamp(min=1e-5)[:, None])
        dead = self.counts[q] < self.cfg.dead_after
        if dead.any():  # restart unused codes on random latents of this batch
            pick = r[torch.randint(0, len(r), (int(dead.sum()),), device=r.device)]
            self.codebooks[q][dead] = pick
            self.sums[q][dead] = pick
            self.counts[q][dead] = 1.0

    def codes_of(self, z: torch.Tensor) -> torch.Tensor:
        """Codes ``(B, T, Q)`` of latents ``z (B, T, c)``, every layer (no training updates)."""
        residual, codes = z, []
        for q in range(self.cfg.layers):
            idx = self.nearest(residual.reshape(-1, z.shape[-1]), q).reshape(z.shape[:2])
            residual, codes = residual - self.codebooks[q][idx], codes + [idx]
        return torch.stack(codes, -1)

    def lookup(self, codes: torch.Tensor) -> torch.Tensor:
        """Codes ``(B, T, Q)`` -> the summed code vectors ``(B, T, c)`` (the export's input side)."""
        return sum(self.codebooks[q][codes[..., q]] for q in range(self.cfg.layers))


class ResidualVQVAE(nn.Module):
    """Encoder, residual quantiser and decoder; ``forward`` is the training path."""

    def __init__(self, cfg: VQConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = Encoder(cfg)
        self.quantizer = ResidualQuantizer(cfg)
        self.decoder = Decoder(cfg)

    def forward(self, x: torch.Tensor, valid: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``x (B, N, 140)``, ``valid (B, N / 4)`` -> reconstruction ``(B, N, 140)``, codes
        ``(B, N / 4, Q)``, commitment loss."""
        z, codes, commit = self.quantizer(self.encoder(x), valid)
        return self.decoder(z), codes, commit

    @torch.no_grad()
    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """Codes ``(B, N / 4, Q)`` of ``x (B, N, 140)`` with every layer (what the transformers learn)."""
        return self.quantizer.codes_of(self.encoder(x))


class CodeDecoder(nn.Module):
    """Codes ``(B, T, Q)`` -> features ``(B, 4T, 140)``: the graph generation runs."""

    def __init__(self, vq: ResidualVQVAE):
        super().__init__()
        self.quantizer, self.decoder = vq.quantizer, vq.decoder

    def forward(self, codes: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.quantizer.lookup(codes))


class CodeEncoder(nn.Module):
    """Features ``(B, 4T, 140)`` -> codes ``(B, T, Q)``: generation re-encodes a motion whose keyed
    frames were imposed, to keep their tokens and sample the rest around them (:mod:`.sample`)."""

    def __init__(self, vq: ResidualVQVAE):
        super().__init__()
        self.encoder, self.quantizer = vq.encoder, vq.quantizer

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.quantizer.codes_of(self.encoder(x))
