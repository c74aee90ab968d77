"""The exported motion model run by ONNX Runtime: its files (checked against the asset
manifest), the denoiser with classifier-free guidance, the pose encoder and the feature scaling.
The masked base model (:mod:`.masked.runtime`) shares :class:`ExportedModel`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .assets import MODEL_DIR, assets_dir, verify_file
from .errors import needs_extra
from .motion.features import ROTATION_FEATURES
from .sampling.schedule import Schedule, ScheduleError
from .settings import GenerationError, check_base


def model_files(folder: Path | None = None) -> tuple[Path, Path]:
    """The assets root and the folder holding ``model.json`` and the ONNX files of a model:
    ``folder`` itself, its ``model/`` (a model folder from export-model --out, with its own
    manifest), or the shipped model when None."""
    root = assets_dir()
    folder = folder or root / MODEL_DIR
    if not (folder / "model.json").exists() and (folder / MODEL_DIR / "model.json").exists():
        return folder, folder / MODEL_DIR
    return root, folder


def session(path: Path, threads: int):
    """An ONNX Runtime CPU session on ``threads`` intra-op threads."""
    try:
        import onnxruntime as ort
    except ImportError as exc:
        raise needs_extra(exc, "the motion model") from None
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


class ExportedModel:
    """What the generator reads of any exported base model (``base``: ``"diffusion"`` or
    ``"masked"``): ``model.json``'s ids, config and feature scaling, and the pose encoder."""

    base = "diffusion"

    def _read(self, meta: dict, pose_encoder) -> None:
        self.meta = meta
        self.id = self.meta["id"]
        self.mean = np.array(self.meta["norm_mean"], np.float32)
        self.std = np.array(self.meta["norm_std"], np.float32)
        mc = self.meta["config"]["model"]
        self.d_model, self.slots, self.use_pose = mc["d_model"], mc["guide_slots"], mc["use_pose"]
        self.max_frames = mc["max_frames"]  # the longest window the model takes
        self.pose_encoder = pose_encoder

    def pose_feature(self, poses: np.ndarray, slot_mask: np.ndarray) -> np.ndarray:
        """``poses (B, S, 132)``, ``slot_mask (B, S)`` -> ``(B, S, d)``; zeros for a model without
        pose guidance."""
        if self.pose_encoder is None:
            return np.zeros(poses.shape[:2] + (self.d_model,), np.float32)
        return self.pose_encoder.run(None, {"poses": poses.astype(np.float32), "slot_mask": slot_mask.astype(np.float32)})[0]

    def normalise(self, values: np.ndarray, columns: slice | np.ndarray = ROTATION_FEATURES) -> np.ndarray:
        """Feature ``values`` of ``columns`` (default a guide pose's 132 rotation features) in the
        model's standardised units."""
        return (values - self.mean[columns]) / self.std[columns]

    def denormalise(self, x: np.ndarray) -> np.ndarray:
        return x * self.std + self.mean


def open_model(base: str = "diffusion", threads: int = 2) -> ExportedModel:
    """The exported base model ``base`` (:data:`~.settings.BASES`) of the assets."""
    if check_base(base) == "masked":
        from .masked.runtime import MaskedModel

        return MaskedModel(threads=threads)
    return MotionModel(threads=threads)


class MotionModel(ExportedModel):
    """The exported denoiser and pose encoder, checked against the asset manifest."""

    def __init__(self, folder: Path | None = None, threads: int = 2):
        root, folder = model_files(folder)
        rel = folder.relative_to(root) if folder.is_relative_to(root) else None
        paths = {}
        for name in ("model.json", "denoiser.onnx", "pose_encoder.onnx"):
            path = folder / name
            if rel is not None and (name != "pose_encoder.onnx" or path.exists()):
                path = verify_file(f"{rel.as_posix()}/{name}", root)
            elif not path.exists() and name != "pose_encoder.onnx":
                raise GenerationError(f"model file missing: {path}")
            paths[name] = path
        meta = json.loads(paths["model.json"].read_text())
        use_pose = meta["config"]["model"]["use_pose"]
        self._read(meta, session(paths["pose_encoder.onnx"], threads) if use_pose and paths["pose_encoder.onnx"].exists() else None)
        try:
            self.schedule = Schedule.from_record(self.meta.get("schedule"))  # absent: the default it was trained with
        except ScheduleError as exc:
            raise GenerationError(f"{paths['model.json']}: {exc}") from None
        self.denoiser = session(paths["denoiser.onnx"], threads)

    def predict_x0(self, x_t: np.ndarray, t: int, cond: dict[str, np.ndarray], guidance: float) -> np.ndarray:
        """Guided x0 prediction for ``x_t (K, W, 140)``, one row per window, conditional and
        unconditional in one batch. ``cond``: ``f_text (K, E)``, ``sub_text (K, S, E)``,
        ``f_pose (K, S, d)``, ``frame_sub (K, W, S)``."""
        return guided_run(self.denoiser, {"x_t": x_t.astype(np.float32), "t": np.full(x_t.shape[0], t, np.int64)}, cond, guidance)


def guided_run(graph, inputs: dict[str, np.ndarray], cond: dict[str, np.ndarray], guidance: float) -> np.ndarray:
    """Classifier-free guidance in one batch of 2K rows: ``graph``'s first output for ``inputs``
    and ``cond`` (each ``(K, ...)``) with the condition kept (``keep`` 1) and dropped (0),
    extrapolated from the unconditional towards the conditional by ``guidance``."""
    k = next(iter(inputs.values())).shape[0]
    feeds = {name: np.concatenate([value, value]) for name, value in inputs.items()}
    feeds |= {name: np.concatenate([value, value]).astype(np.float32) for name, value in cond.items()}
    feeds["keep"] = np.repeat(np.array([1.0, 0.0], np.float32), k)
    out = graph.run(None, feeds)[0]
    return out[k:] + guidance * (out[:k] - out[k:])
