"""The token transformers (torch; training and export only), conditioned as the diffusion
denoiser is (paper eq. 5-6, ``docs/model.md``):

    token_0 = MLP(e_prompt)
    token_t = Emb(code_t) + sum_k w[t, k] * (MLP(e_sub[k]) + p_k)       (tokens t = 1..T)
    p_1..p_S = the temporal pose encoder over the sub-actions' guide poses (model/network.py)

``w[t, k]`` are the per-frame sub-action weights averaged over each token's 4 frames
(:func:`.tokens.token_weights`). The base transformer reads the base-layer codes, some replaced
by the mask id ``K``, and predicts every position's base code (MoMask's masked transformer). The
residual transformer reads the sum of the embeddings of layers ``0 .. j - 1`` plus an embedding of
``j`` and predicts layer ``j`` (MoMask's residual transformer, one pass per layer). Classifier-free
guidance: ``keep`` 0 zeroes every condition.

Shapes: ``B`` batch, ``T`` tokens, ``Q`` code layers, ``K`` codes per layer, ``S`` sub-action slots,
``E`` text embedding (384), ``d`` width.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from ..model.network import Block, ModelConfig, PoseEncoder, padding_mask, sinusoid


@dataclass(frozen=True)
class TokenConfig:
    d_model: int = 128
    layers: int = 4  # base transformer layers
    residual_layers: int = 2  # residual transformer layers
    heads: int = 4
    ff: int = 384
    dropout: float = 0.1
    max_frames: int = 200  # 10 s at 20 fps: 50 tokens
    text_dim: int = 384
    guide_slots: int = 6  # S
    pose_layers: int = 2  # temporal pose encoder layers (paper: 2)
    use_pose: bool = True  # False: the no-pose twin
    temporal_encoder: bool = True  # False: guide poses concatenated + linear (paper Table 5)

    def pose_config(self) -> ModelConfig:
        """The diffusion model's config for the shared pose encoder at this width."""
        return ModelConfig(d_model=self.d_model, heads=self.heads, ff=self.ff, dropout=self.dropout,
                           guide_slots=self.guide_slots, pose_layers=self.pose_layers, use_pose=self.use_pose,
                           temporal_encoder=self.temporal_encoder, text_dim=self.text_dim)


class TokenTransformer(nn.Module):
    """``logits (B, T, K) = F(h, f_text, sub_text, f_pose, token_sub, keep, pad)``: the condition
    added to the token inputs ``h (B, T, d)`` (code embeddings), a prompt token in front, ``layers``
    blocks, a linear head per predicted layer (``heads_out`` of them, chosen by ``layer (B,)``)."""

    def __init__(self, cfg: TokenConfig, layers: int, codes: int, heads_out: int):
        super().__init__()
        d = cfg.d_model
        self.text = nn.Sequential(nn.Linear(cfg.text_dim, d), nn.SiLU(), nn.Linear(d, d))
        self.register_buffer("pe", sinusoid(cfg.max_frames // 4 + 2, d), persistent=False)
        self.blocks = nn.ModuleList(Block(d, cfg.heads, cfg.ff, cfg.dropout) for _ in range(layers))
        self.norm = nn.LayerNorm(d)
        self.head = nn.Parameter(torch.randn(heads_out, d, codes) * d ** -0.5)
        self.head_bias = nn.Parameter(torch.zeros(heads_out, codes))

    def forward(self, h: torch.Tensor, f_text: torch.Tensor, sub_text: torch.Tensor, f_pose: torch.Tensor,
                token_sub: torch.Tensor, keep: torch.Tensor, layer: torch.Tensor, pad: torch.Tensor | None = None) -> torch.Tensor:
        hybrid = self.text(sub_text) + f_pose  # eq. 6, one per sub-action (B, S, d)
        tokens = h + torch.bmm(token_sub, hybrid) * keep[:, None, None]
        x = torch.cat([(self.text(f_text) * keep[:, None])[:, None], tokens], dim=1) + self.pe[: h.shape[1] + 1]
        mask = padding_mask(pad, x.dtype)
        for block in self.blocks:
            x = block(x, mask)
        return torch.bmm(self.norm(x[:, 1:]), self.head[layer]) + self.head_bias[layer][:, None]


class BaseTransformer(nn.Module):
    """Base-layer codes ``(B, T)`` (mask id ``K`` where unknown) + condition -> logits ``(B, T, K)``."""

    def __init__(self, cfg: TokenConfig, codes: int):
        super().__init__()
        self.embed = nn.Embedding(codes + 1, cfg.d_model)  # + the mask token
        self.net = TokenTransformer(cfg, cfg.layers, codes, 1)

    def forward(self, codes, f_text, sub_text, f_pose, token_sub, keep, pad=None):
        layer = torch.zeros(codes.shape[0], dtype=torch.long, device=codes.device)
        return self.net(self.embed(codes), f_text, sub_text, f_pose, token_sub, keep, layer, pad)


class ResidualTransformer(nn.Module):
    """Codes ``(B, T, Q)`` of which layers ``< layer`` are read, ``layer (B,)`` in ``1..Q-1`` + condition
    -> logits ``(B, T, K)`` of layer ``layer``."""

    def __init__(self, cfg: TokenConfig, codes: int, code_layers: int):
        super().__init__()
        self.embed = nn.Parameter(torch.randn(code_layers, codes, cfg.d_model) * 0.02)
        self.layer_embed = nn.Embedding(code_layers, cfg.d_model)
        self.net = TokenTransformer(cfg, cfg.residual_layers, codes, code_layers)

    def forward(self, codes, layer, f_text, sub_text, f_pose, token_sub, keep, pad=None):
        q = self.embed.shape[0]
        below = (torch.arange(q, device=codes.device)[None] < layer[:, None]).to(self.embed.dtype)  # (B, Q)
        h = sum(self.embed[i][codes[..., i]] * below[:, i, None, None] for i in range(q))
        return self.net(h + self.layer_embed(layer)[:, None], f_text, sub_text, f_pose, token_sub, keep, layer, pad)


class MaskedT2M(nn.Module):
    """The pose encoder (shared by both transformers), the base and the residual transformer."""

    def __init__(self, cfg: TokenConfig, codes: int, code_layers: int):
        super().__init__()
        self.cfg, self.codes, self.code_layers = cfg, codes, code_layers
        self.pose_encoder = PoseEncoder(cfg.pose_config()) if cfg.use_pose else None
        self.base = BaseTransformer(cfg, codes)
        self.residual = ResidualTransformer(cfg, codes, code_layers)

    def pose_feature(self, poses: torch.Tensor, slot_mask: torch.Tensor) -> torch.Tensor:
        """``(B, S, 132)``, ``(B, S)`` -> ``(B, S, d)``; zeros for the no-pose twin."""
        if self.pose_encoder is None:
            return torch.zeros(poses.shape[0], poses.shape[1], self.cfg.d_model, device=poses.device)
        return self.pose_encoder(poses, slot_mask)
