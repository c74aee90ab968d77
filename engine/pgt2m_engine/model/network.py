"""The pose-guided denoiser (torch; training and export only).

MDM-style (paper sec. 3.2): a transformer encoder over the motion frames predicts x0 from x_t.
The condition is one extra token: timestep embedding + hybrid feature ``f_text + f_pose``
(sec. 3.4, eq. 6), where ``f_pose`` comes from a small temporal transformer over the ``N_s``
guide poses, repeated interleaved (AB -> AABB) and with positional embedding (eq. 5).
Classifier-free guidance: the hybrid feature is zeroed for dropped conditions.

Shapes: ``B`` batch, ``N`` frames, ``D`` features (140), ``S`` = ``N_s`` guide slots (4),
``P`` pose dims (132), ``E`` text embedding dims (384), ``d`` model width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from ..features import FEATURE_DIM
from ..memory.pose import POSE_DIM


@dataclass(frozen=True)
class ModelConfig:
    d_model: int = 192
    layers: int = 4
    heads: int = 4
    ff: int = 576
    dropout: float = 0.1
    max_frames: int = 200  # 10 s at 20 fps, the longest generation
    text_dim: int = 384
    guide_slots: int = 4  # N_s
    pose_layers: int = 2
    use_pose: bool = True  # False: the plain MDM baseline
    temporal_encoder: bool = True  # False: guide poses concatenated + linear (paper Table 5)


class Block(nn.Module):
    """Pre-norm transformer layer. Written out (rather than ``nn.TransformerEncoderLayer``) so the
    ONNX export keeps the frame count dynamic: the built-in layer's traced reshapes bake it in."""

    def __init__(self, d: int, heads: int, ff: int, dropout: float):
        super().__init__()
        self.heads = heads
        self.norm1 = nn.LayerNorm(d)
        self.qkv = nn.Linear(d, 3 * d)
        self.proj = nn.Linear(d, d)
        self.norm2 = nn.LayerNorm(d)
        self.ff = nn.Sequential(nn.Linear(d, ff), nn.GELU(), nn.Dropout(dropout), nn.Linear(ff, d))
        self.drop = nn.Dropout(dropout)
        self.p = dropout

    def forward(self, x: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """``x (B, N, d)``; ``mask (B, 1, 1, N)`` additive (0 or -inf on padding) or None."""
        b = x.shape[0]
        q, k, v = self.qkv(self.norm1(x)).chunk(3, dim=-1)
        q, k, v = (z.reshape(b, -1, self.heads, z.shape[-1] // self.heads).transpose(1, 2) for z in (q, k, v))
        a = nn.functional.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=self.p if self.training else 0.0)
        x = x + self.drop(self.proj(a.transpose(1, 2).reshape(b, -1, q.shape[1] * q.shape[-1])))
        return x + self.drop(self.ff(self.norm2(x)))


def sinusoid(n: int, d: int) -> torch.Tensor:
    """Fixed sinusoidal table ``(n, d)``."""
    pos = torch.arange(n, dtype=torch.float32)[:, None]
    div = torch.exp(torch.arange(0, d, 2, dtype=torch.float32) * (-math.log(10000.0) / d))
    table = torch.zeros(n, d)
    table[:, 0::2] = torch.sin(pos * div)
    table[:, 1::2] = torch.cos(pos * div)
    return table


class PoseEncoder(nn.Module):
    """Guide poses ``(B, S, P)`` -> ``f_pose (B, d)``."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.d_model
        self.temporal = cfg.temporal_encoder
        if self.temporal:
            self.inp = nn.Linear(POSE_DIM, d)
            self.register_buffer("pe", sinusoid(cfg.guide_slots, d), persistent=False)
            self.blocks = nn.ModuleList(Block(d, cfg.heads, cfg.ff, cfg.dropout) for _ in range(cfg.pose_layers))
            self.out = nn.Linear(d, d)
        else:
            self.flat = nn.Sequential(nn.Linear(cfg.guide_slots * POSE_DIM, d), nn.SiLU(), nn.Linear(d, d))

    def forward(self, poses: torch.Tensor) -> torch.Tensor:
        if not self.temporal:
            return self.flat(poses.flatten(1))
        h = self.inp(poses) + self.pe
        for block in self.blocks:
            h = block(h)
        return self.out(h.mean(dim=1))


class Denoiser(nn.Module):
    """``x0_pred = F(x_t, t, f_text, f_pose)``; ``x_t (B, N, D)``, ``t (B,)``, ``f_text (B, E)``,
    ``f_pose (B, d)``, ``keep (B,)`` 1 to condition, 0 for the unconditional (CFG) branch,
    ``pad (B, N)`` True on padding frames."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.d_model
        self.cfg = cfg
        self.inp = nn.Linear(FEATURE_DIM, d)
        self.text = nn.Sequential(nn.Linear(cfg.text_dim, d), nn.SiLU(), nn.Linear(d, d))
        self.time = nn.Sequential(nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
        self.register_buffer("t_table", sinusoid(1000, d), persistent=False)
        self.register_buffer("pe", sinusoid(cfg.max_frames + 1, d), persistent=False)
        self.blocks = nn.ModuleList(Block(d, cfg.heads, cfg.ff, cfg.dropout) for _ in range(cfg.layers))
        self.norm = nn.LayerNorm(d)
        self.out = nn.Linear(d, FEATURE_DIM)

    def forward(
        self, x_t: torch.Tensor, t: torch.Tensor, f_text: torch.Tensor, f_pose: torch.Tensor, keep: torch.Tensor,
        pad: torch.Tensor | None = None,
    ) -> torch.Tensor:
        hybrid = self.text(f_text) + f_pose  # eq. 6
        cond = self.time(self.t_table[t]) + hybrid * keep[:, None]
        n = x_t.shape[1]
        h = torch.cat([cond[:, None], self.inp(x_t)], dim=1) + self.pe[: n + 1]
        mask = None
        if pad is not None:
            pad = torch.cat([torch.zeros_like(pad[:, :1]), pad], dim=1)
            mask = torch.zeros(pad.shape, dtype=h.dtype).masked_fill(pad, float("-inf"))[:, None, None, :]
        for block in self.blocks:
            h = block(h, mask)
        return self.out(self.norm(h[:, 1:]))


class PoseGuidedT2M(nn.Module):
    """Denoiser plus pose encoder; ``forward`` is the training path."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.denoiser = Denoiser(cfg)
        self.pose_encoder = PoseEncoder(cfg) if cfg.use_pose else None

    def pose_feature(self, poses: torch.Tensor) -> torch.Tensor:
        if self.pose_encoder is None:
            return torch.zeros(poses.shape[0], self.cfg.d_model, device=poses.device)
        return self.pose_encoder(poses)

    def forward(self, x_t, t, f_text, poses, keep, pad=None):
        return self.denoiser(x_t, t, f_text, self.pose_feature(poses), keep, pad)

