"""Text -> motion with the shipped model: numpy + onnxruntime only (no torch), also inside Blender.

prompt -> sub-actions (spaCy) -> embeddings (MiniLM ONNX) -> guide poses (pose memory, or the
user's picks) -> temporal pose encoder -> denoiser sampled with DDIM and classifier-free guidance
-> features decoded to a clip -> foot contact cleanup.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .assets import MODEL_DIR, assets_dir, check_encoder_id, sha256_file, verify_file
from .cleanup import detect_contacts, fix_feet
from .clip import GENERATED_FPS, MotionClip
from .clip_ops import on_ground
from .errors import Pgt2mError
from .features import FEATURE_DIM, decode
from .memory.default import MEMORY_ASSET, open_retriever
from .memory.retrieve import Guide, Retriever
from .guide_slots import interleave_guides
from .sampling import SAMPLERS
from .text.encoder import TextEncoder, get_encoder
from .text.split import split_prompt

MIN_SECONDS, MAX_SECONDS = 1.0, 10.0
DEFAULT_STEPS = 20
DEFAULT_GUIDANCE = 1.5  # probes: 16/27 seed-checks at 1.5 vs 15/27 at 2.5 (docs/model.md)


class GenerationError(Pgt2mError, ValueError):
    """Bad generation settings or missing model files."""


@dataclass
class Settings:
    seconds: float = 6.0
    seed: int = 0
    steps: int = DEFAULT_STEPS
    guidance: float = DEFAULT_GUIDANCE
    sampler: str = "ddim"
    cleanup: bool = True
    picks: dict[int, int] = field(default_factory=dict)  # sub-action index -> pose id
    # ablations of the paper's Table 5 (pgt2m eval table): retrieve with the whole prompt / the
    # cluster's first pose instead of a random one
    split_text: bool = True
    random_selection: bool = True

    def check(self) -> None:
        if not MIN_SECONDS <= self.seconds <= MAX_SECONDS:
            raise GenerationError(f"length {self.seconds:g} s is out of range: {MIN_SECONDS:g}..{MAX_SECONDS:g} s")
        if self.steps < 1 or self.steps > 1000:
            raise GenerationError(f"steps must be 1..1000, got {self.steps}")
        if self.sampler not in SAMPLERS:
            raise GenerationError(f"unknown sampler {self.sampler!r}; use one of {', '.join(SAMPLERS)}")
        if not np.isfinite(self.guidance) or self.guidance < 0:
            raise GenerationError(f"guidance must be >= 0, got {self.guidance}")


@dataclass
class Result:
    clip: MotionClip
    guides: list[Guide]
    timings: dict[str, float]


class MotionModel:
    """The exported denoiser and pose encoder, checked against the asset manifest."""

    def __init__(self, folder: Path | None = None, threads: int = 2):
        import onnxruntime as ort

        root = assets_dir()
        folder = folder or root / MODEL_DIR
        rel = folder.relative_to(root) if folder.is_relative_to(root) else None
        paths = {}
        for name in ("model.json", "denoiser.onnx", "pose_encoder.onnx"):
            path = folder / name
            if rel is not None and (name != "pose_encoder.onnx" or path.exists()):
                path = verify_file(f"{rel.as_posix()}/{name}", root)
            elif not path.exists() and name != "pose_encoder.onnx":
                raise GenerationError(f"model file missing: {path}")
            paths[name] = path
        self.meta = json.loads(paths["model.json"].read_text())
        self.id = self.meta["id"]
        self.mean = np.array(self.meta["norm_mean"], np.float32)
        self.std = np.array(self.meta["norm_std"], np.float32)
        mc = self.meta["config"]["model"]
        self.d_model, self.slots, self.use_pose = mc["d_model"], mc["guide_slots"], mc["use_pose"]
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        self.denoiser = ort.InferenceSession(str(paths["denoiser.onnx"]), opts, providers=["CPUExecutionProvider"])
        self.pose_encoder = (ort.InferenceSession(str(paths["pose_encoder.onnx"]), opts, providers=["CPUExecutionProvider"])
                             if self.use_pose and paths["pose_encoder.onnx"].exists() else None)

    def pose_feature(self, poses: np.ndarray) -> np.ndarray:
        """``poses (B, S, 132)`` -> ``(B, d)``; zeros for a model without pose guidance."""
        if self.pose_encoder is None:
            return np.zeros((poses.shape[0], self.d_model), np.float32)
        return self.pose_encoder.run(None, {"poses": poses.astype(np.float32)})[0]

    def predict_x0(self, x_t: np.ndarray, t: int, f_text: np.ndarray, f_pose: np.ndarray, guidance: float) -> np.ndarray:
        """Guided x0 prediction for ``x_t (1, N, 140)``: conditional and unconditional in one batch."""
        feeds = {
            "x_t": np.repeat(x_t, 2, axis=0).astype(np.float32),
            "t": np.full(2, t, np.int64),
            "f_text": np.repeat(f_text, 2, axis=0).astype(np.float32),
            "f_pose": np.repeat(f_pose, 2, axis=0).astype(np.float32),
            "keep": np.array([1.0, 0.0], np.float32),
        }
        cond, uncond = self.denoiser.run(None, feeds)[0]
        return (uncond + guidance * (cond - uncond))[None]


class Generator:
    """Holds the model, encoder and memory so repeated generations are warm."""

    def __init__(self, model: MotionModel | None = None, encoder: TextEncoder | None = None, retriever: Retriever | None = None):
        self.model = model or MotionModel()
        self.encoder = encoder or get_encoder()
        check_encoder_id(self.model.meta["encoder_id"], f"model {self.model.id}", self.encoder.encoder_id)
        if retriever is None:
            memory_sha = sha256_file(verify_file(MEMORY_ASSET))
            if memory_sha != self.model.meta["memory_sha256"]:
                raise GenerationError(f"model {self.model.id} was trained with another pose memory than the shipped "
                                      f"one ({memory_sha[:12]}); re-export the model or restore the memory")
        self.retriever = retriever or open_retriever()
        split_prompt("a person stands")  # load spaCy now, not inside the first generation

    def generate(self, prompt: str, settings: Settings = Settings()) -> Result:
        settings.check()
        times: dict[str, float] = {}
        t0 = time.perf_counter()
        subs = split_prompt(prompt)
        times["split"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        emb = self.encoder.encode([prompt] + [s.text for s in subs])
        times["encode"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        rng = np.random.default_rng(settings.seed)
        guides = self.retriever.draw(emb[1:] if settings.split_text else emb[:1], rng, fixed=not settings.random_selection)
        for i, pose_id in settings.picks.items():
            if not 0 <= i < len(guides):
                raise GenerationError(f"pick for sub-action {i + 1}, but the prompt has {len(guides)} sub-actions")
            guides[i] = self.retriever.guide(pose_id)
        poses = np.stack([guides[k].pose for k in interleave_guides(len(guides), self.model.slots)])[None]
        times["retrieve"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        f_pose = self.model.pose_feature(poses)
        sampler = SAMPLERS[settings.sampler]()
        sampler.set_timesteps(settings.steps)
        n = int(round(settings.seconds * GENERATED_FPS))
        x = rng.standard_normal((1, n, FEATURE_DIM)).astype(np.float32)
        for t in sampler.timesteps:
            x0 = self.model.predict_x0(x, int(t), emb[:1], f_pose, settings.guidance)
            x = sampler.step(x0, int(t), x, rng)
        times["denoise"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        feats = x[0] * self.model.std + self.model.mean
        clip = on_ground(decode(feats, GENERATED_FPS))  # the predicted root height drifts by a few cm
        times["decode"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        if settings.cleanup:
            clip = fix_feet(clip, detect_contacts(clip.positions(), feats[:, -4:]))
        times["cleanup"] = time.perf_counter() - t0
        clip.text = prompt
        clip.sub_actions = [s.text for s in subs]
        clip.guides = [g.as_record() | {"picked": i in settings.picks} for i, g in enumerate(guides)]
        clip.seed = settings.seed
        clip.model = self.model.id
        return Result(clip, guides, times)
