"""The exported masked model run by ONNX Runtime (numpy only): its files under ``assets/masked/``
(checked against the manifest), the guided base and residual logits and the code decoder. It
reads like the diffusion :class:`~..onnx_model.MotionModel` to the generator (ids, feature
scaling, pose encoder, the longest window) and samples with :func:`.sample.denoise_masked`."""

from __future__ import annotations

import json

import numpy as np

from ..assets import assets_dir, read_manifest, verify_file
from ..onnx_model import ExportedModel, guided_run, session
from ..settings import GenerationError

MASKED_DIR = "masked"  # the masked model's folder under assets/
GRAPHS = ("base.onnx", "residual.onnx", "decoder.onnx", "encoder.onnx")


def masked_available() -> bool:
    """Whether the assets hold a masked model (its ``model.json`` in the manifest)."""
    return f"{MASKED_DIR}/model.json" in read_manifest()["files"]


class MaskedModel(ExportedModel):
    """The base and residual transformers, the code decoder and encoder, and the pose encoder."""

    base = "masked"

    def __init__(self, threads: int = 2):
        if not masked_available():
            raise GenerationError(f"no masked model in {assets_dir()} (export one: pgt2m export-model --base masked CHECKPOINT)")
        path = lambda name: verify_file(f"{MASKED_DIR}/{name}")  # noqa: E731
        meta = json.loads(path("model.json").read_text())
        self._read(meta, session(path("pose_encoder.onnx"), threads) if meta["config"]["model"]["use_pose"] else None)
        self.codes, self.code_layers = meta["codes"], meta["code_layers"]
        self.base_graph, self.residual_graph, self.decoder, self.encoder = (session(path(name), threads) for name in GRAPHS)

    def base_logits(self, codes: np.ndarray, cond: dict[str, np.ndarray], guidance: float) -> np.ndarray:
        """Guided logits ``(K, T, codes)`` of the base layer for codes ``(K, T)`` (mask id where
        undecided); ``cond``: ``f_text (K, E)``, ``sub_text (K, S, E)``, ``f_pose (K, S, d)``,
        ``token_sub (K, T, S)``."""
        return guided_run(self.base_graph, {"codes": codes.astype(np.int64)}, cond, guidance)

    def residual_logits(self, codes: np.ndarray, layer: int, cond: dict[str, np.ndarray], guidance: float) -> np.ndarray:
        """Guided logits ``(K, T, codes)`` of residual ``layer`` from codes ``(K, T, Q)`` (the
        layers below it read)."""
        feeds = {"codes": codes.astype(np.int64), "layer": np.full(codes.shape[0], layer, np.int64)}
        return guided_run(self.residual_graph, feeds, cond, guidance)

    def decode(self, codes: np.ndarray) -> np.ndarray:
        """Codes ``(K, T, Q)`` -> standardised features ``(K, 4T, 140)``."""
        return self.decoder.run(None, {"codes": codes.astype(np.int64)})[0]

    def encode(self, x: np.ndarray) -> np.ndarray:
        """Standardised features ``(K, 4T, 140)`` -> codes ``(K, T, Q)``."""
        return self.encoder.run(None, {"features": x.astype(np.float32)})[0]

    def denoise(self, c, settings, constraints, n, rng, on_step=None):
        """The generator's sampling stage for this model (:func:`..stages.denoise` hands over)."""
        from .sample import denoise_masked

        return denoise_masked(self, c, settings, constraints, n, rng, on_step)
