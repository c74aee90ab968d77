"""The trained evaluator at run time (onnxruntime): clips and texts -> embeddings for the metrics.

Motions enter as the engine's 140-d features recomputed from the final clip (so real and
generated motion take the same path), normalised with the corpus statistics, contacts dropped.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..assets import assets_dir, sha256_file, verify_file
from ..motion.clip import MotionClip
from ..errors import Pgt2mError, needs_extra
from ..motion.features import encode
from ..model.data import normalise

EVALUATOR_DIR = "evaluator"  # under assets/


def motion_input(clip_features: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``(T, 140)`` raw features -> ``(T, 136)`` evaluator input."""
    return normalise(clip_features, mean, std)[:, :-4].astype(np.float32)


class Evaluator:
    def __init__(self, folder: Path | None = None, threads: int = 2):
        try:
            import onnxruntime as ort
        except ImportError as exc:
            raise needs_extra(exc, "the evaluator") from None
        root = assets_dir()
        folder = folder or root / EVALUATOR_DIR
        names = ("evaluator.json", "norm.npz", "motion_encoder.onnx", "text_encoder.onnx")
        if folder == root / EVALUATOR_DIR:
            paths = {n: verify_file(f"{EVALUATOR_DIR}/{n}", root) for n in names}
        else:
            paths = {n: folder / n for n in names}
            missing = [str(p) for p in paths.values() if not p.is_file()]
            if missing:
                raise Pgt2mError(f"evaluator files missing: {', '.join(missing)}; run 'pgt2m eval train-evaluator'")
        self.meta = json.loads(paths["evaluator.json"].read_text())
        self.sha = sha256_file(paths["motion_encoder.onnx"])  # keys cached embeddings
        with np.load(paths["norm.npz"]) as z:
            self.mean, self.std = z["mean"], z["std"]
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        self._motion = ort.InferenceSession(str(paths["motion_encoder.onnx"]), opts, providers=["CPUExecutionProvider"])
        self._text = ort.InferenceSession(str(paths["text_encoder.onnx"]), opts, providers=["CPUExecutionProvider"])

    def embed_features(self, features: list[np.ndarray]) -> np.ndarray:
        """Raw 140-d features ``[(T_i, 140)]`` -> ``(N, E)``; motions longer than the evaluator's
        ``max_frames`` are cut there, as in training."""
        limit = self.meta["config"]["max_frames"]
        out = [self._motion.run(None, {"features": motion_input(f[:limit], self.mean, self.std)[None]})[0][0] for f in features]
        return np.stack(out)

    def embed_clips(self, clips: list[MotionClip]) -> np.ndarray:
        return self.embed_features([encode(c) for c in clips])

    def embed_texts(self, sentence_emb: np.ndarray) -> np.ndarray:
        """MiniLM sentence embeddings ``(N, 384)`` -> ``(N, E)``."""
        return self._text.run(None, {"text": sentence_emb.astype(np.float32)})[0]
