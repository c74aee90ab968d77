"""The pose-guided denoiser (torch; training and export only).

MDM-style (paper sec. 3.2): a transformer encoder over the motion frames predicts x0 from x_t.
The condition is the paper's hybrid feature ``f_text + f_pose`` (sec. 3.4, eq. 6), made per
sub-action and given to the frames that sub-action owns: a small temporal transformer over the
sub-actions' guide poses in order (eq. 5) gives one token per sub-action, the sub-action's text
embedding is added to it, and every frame token receives the (weighted) hybrid feature of its
sub-action(s). One extra token carries the timestep and the whole prompt. The paper pools the
guide poses into one token, so the model cannot tell which action comes when; per-frame
conditions let "walks, then waves" put the wave in the second half. Classifier-free guidance:
every condition is zeroed for dropped samples.

Shapes: ``B`` batch, ``N`` frames, ``D`` features (140), ``S`` sub-action slots, ``P`` pose
dims (132), ``E`` text embedding dims (384), ``d`` model width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from ..motion.features import FEATURE_DIM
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
    guide_slots: int = 6  # S: sub-actions per clip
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


def padding_mask(pad: torch.Tensor | None, dtype: torch.dtype) -> torch.Tensor | None:
    """The attention mask ``(B, 1, 1, 1 + N)`` (-inf on padded frames) of frames ``pad (B, N)``
    (True: padding) behind the one condition token, which is never padded; None without padding."""
    if pad is None:
        return None
    pad = torch.cat([torch.zeros_like(pad[:, :1]), pad], dim=1)
    return torch.zeros(pad.shape, dtype=dtype).masked_fill(pad, float("-inf"))[:, None, None, :]


class PoseEncoder(nn.Module):
    """Guide poses of the sub-actions in order ``(B, S, P)`` -> one token each ``(B, S, d)``;
    ``slot_mask (B, S)`` is 1 on used slots, 0 on empty ones (zero tokens, which no frame reads)."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.d_model
        self.temporal = cfg.temporal_encoder
        self.inp = nn.Linear(POSE_DIM, d)
        if self.temporal:
            self.register_buffer("pe", sinusoid(cfg.guide_slots, d), persistent=False)
            self.blocks = nn.ModuleList(Block(d, cfg.heads, cfg.ff, cfg.dropout) for _ in range(cfg.pose_layers))
        self.out = nn.Sequential(nn.SiLU(), nn.Linear(d, d))

    def forward(self, poses: torch.Tensor, slot_mask: torch.Tensor) -> torch.Tensor:
        h = self.inp(poses)
        if self.temporal:
            h = h + self.pe[: poses.shape[1]]
            # the first slot is always attended, so no row of the attention is all -inf
            empty = (slot_mask < 0.5) & (torch.arange(poses.shape[1]) > 0)
            mask = torch.zeros(slot_mask.shape, dtype=h.dtype).masked_fill(empty, float("-inf"))[:, None, None, :]
            for block in self.blocks:
                h = block(h, mask)
        return self.out(h) * slot_mask[..., None]  # empty slots: zero tokens


class Denoiser(nn.Module):
    """``x0_pred = F(x_t, t, f_text, sub_text, f_pose, frame_sub)``: ``x_t (B, N, D)``, ``t (B,)``,
    ``f_text (B, E)`` the whole prompt, ``sub_text (B, S, E)`` and ``f_pose (B, S, d)`` per
    sub-action, ``frame_sub (B, N, S)`` each frame's weights over sub-actions (rows sum to 1),
    ``keep (B,)`` 1 to condition, 0 for the unconditional (CFG) branch, ``pad (B, N)`` True on
    padding frames."""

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
        self, x_t: torch.Tensor, t: torch.Tensor, f_text: torch.Tensor, sub_text: torch.Tensor, f_pose: torch.Tensor,
        frame_sub: torch.Tensor, keep: torch.Tensor, pad: torch.Tensor | None = None,
    ) -> torch.Tensor:
        hybrid = self.text(sub_text) + f_pose  # eq. 6, one per sub-action (B, S, d)
        frames = self.inp(x_t) + torch.bmm(frame_sub, hybrid) * keep[:, None, None]
        cond = self.time(self.t_table[t]) + self.text(f_text) * keep[:, None]
        n = x_t.shape[1]
        h = torch.cat([cond[:, None], frames], dim=1) + self.pe[: n + 1]
        mask = padding_mask(pad, h.dtype)
        for block in self.blocks:
            h = block(h, mask)
        return self.out(self.norm(h[:, 1:]))


class PoseGuidedT2M(nn.Module):
    """Denoiser plus pose encoder; ``forward`` is the training path (``poses (B, S, P)``)."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.denoiser = Denoiser(cfg)
        self.pose_encoder = PoseEncoder(cfg) if cfg.use_pose else None

    def pose_feature(self, poses: torch.Tensor, slot_mask: torch.Tensor) -> torch.Tensor:
        if self.pose_encoder is None:
            return torch.zeros(poses.shape[0], poses.shape[1], self.cfg.d_model, device=poses.device)
        return self.pose_encoder(poses, slot_mask)

    def forward(self, x_t, t, f_text, sub_text, poses, frame_sub, keep, pad=None):
        slot_mask = (frame_sub.sum(dim=1) > 0).to(poses.dtype)  # slots some frame reads
        return self.denoiser(x_t, t, f_text, sub_text, self.pose_feature(poses, slot_mask), frame_sub, keep, pad)
