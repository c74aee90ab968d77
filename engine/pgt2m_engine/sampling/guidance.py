"""Pose guidance by imputation (numpy; used inside the sampling loop, never by a sampler).

Each guide pose is placed at a frame of its sub-action's span. After every x0 prediction, the
rotation features around that frame are pulled towards the guide's (Lugmayr et al. 2022's
RePaint-style imputation done on the x0 estimate, as MDM does for in-betweening): at the frame
itself by ``strength``, at its neighbours by a Gaussian falloff, so the model fills in the motion
leading to and away from the pose. The last sampling step returns the x0 estimate, so with
``strength = 1`` the guide's pose is exactly the pose at its frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..features import ROTATION_FEATURES
FALLOFF_FRAMES = 3.0  # Gaussian sigma (frames) of the pull on the neighbouring frames


@dataclass(frozen=True)
class PoseTarget:
    """A pose the motion must pass through: ``frame`` and its normalised rotation features
    ``values (132,)`` (the guide pose's 6D, standardised like the model's features)."""

    frame: int
    values: np.ndarray


def impute(x0: np.ndarray, targets: list[PoseTarget], strength: float) -> np.ndarray:
    """``x0 (1, N, 140)`` with its rotation features blended towards ``targets``; the blend weight
    is ``strength`` at a target's frame and falls off as a Gaussian around it."""
    if strength <= 0 or not targets:
        return x0
    out = x0.copy()
    frames = np.arange(x0.shape[1])
    for target in targets:
        w = strength * np.exp(-0.5 * ((frames - target.frame) / FALLOFF_FRAMES) ** 2)[:, None]
        rot = out[0, :, ROTATION_FEATURES]
        out[0, :, ROTATION_FEATURES] = (1 - w) * rot + w * target.values[None]
    return out.astype(x0.dtype)
