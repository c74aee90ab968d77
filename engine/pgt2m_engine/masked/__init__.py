"""The second base model: a MoMask-style masked-token generator (Guo et al. 2023) with the same
pose guidance as the diffusion model (paper eq. 5-6; docs/masked.md).

A residual VQ-VAE (:mod:`.rvq`) turns motion features into token layers (a base layer and
residual layers, one token per 4 frames); a masked transformer predicts the base tokens from the
text and the per-sub-action pose tokens by iterative unmasking (:mod:`.unmask`), and a residual
transformer predicts the residual layers (:mod:`.network`). Training and export need torch
(:mod:`.train`, :mod:`.export`); generation runs the exported graphs with numpy + onnxruntime
(:mod:`.runtime`, :mod:`.sample`).
"""
