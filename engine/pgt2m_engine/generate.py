"""Text -> motion with the shipped model: numpy + onnxruntime only (no torch), also inside Blender.

prompt -> sub-actions (spaCy) -> embeddings (MiniLM ONNX) -> guide poses (pose memory, or the
user's picks) -> each sub-action's frames (duration model, or the user's durations) -> temporal
pose encoder -> denoiser sampled with DDIM, classifier-free guidance and guide-pose imputation
-> features decoded to a clip -> foot contact cleanup.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import defaults
from .assets import MODEL_DIR, assets_dir, check_encoder_id, sha256_file, verify_file
from .cleanup import detect_contacts, fix_feet
from .clip import GENERATED_FPS, MotionClip
from .clip_ops import on_ground
from .errors import Pgt2mError
from .features import FEATURE_DIM, ROTATION_FEATURES, decode
from .memory.coverage import nearest_known
from .memory.default import MEMORY_ASSET, open_retriever
from .memory.retrieve import Guide, Retriever
from .sampling import SAMPLERS
from .sampling.guidance import PoseTarget, impute
from .spans import SpanError, frame_weights, layout_spans
from .text.encoder import TextEncoder, get_encoder
from .text.split import SubAction, split_prompt



class GenerationError(Pgt2mError, ValueError):
    """Bad generation settings or missing model files."""


@dataclass
class Settings:
    seconds: float = defaults.SECONDS
    seed: int = 0
    steps: int = defaults.STEPS
    guidance: float = defaults.GUIDANCE
    sampler: str = defaults.SAMPLER
    cleanup: bool = True
    picks: dict[int, int] = field(default_factory=dict)  # sub-action index -> pose id
    durations: list[float] | None = None  # seconds per sub-action (scaled to fill the clip); None: the duration model
    pose_strength: float = defaults.POSE_STRENGTH  # pull towards each guide pose at its frame (0 = off)
    # ablations of the paper's Table 5 (pgt2m eval table): retrieve with the whole prompt / the
    # cluster's first pose instead of a random one
    split_text: bool = True
    random_selection: bool = True

    def provenance(self) -> dict:
        """What a clip records of how it was sampled."""
        return {"sampler": self.sampler, "steps": self.steps, "guidance": self.guidance, "pose_strength": self.pose_strength,
                "cleanup": self.cleanup, "split_text": self.split_text, "random_selection": self.random_selection}

    def check(self) -> None:
        """The one validation of generation settings (the CLI and the add-on both call it);
        raises :class:`GenerationError` naming the setting."""
        if not defaults.MIN_SECONDS <= self.seconds <= defaults.MAX_SECONDS:
            raise GenerationError(f"length {self.seconds:g} s is out of range: {defaults.MIN_SECONDS:g}..{defaults.MAX_SECONDS:g} s")
        if self.steps < 1 or self.steps > 1000:
            raise GenerationError(f"steps must be 1..1000, got {self.steps}")
        if self.sampler not in SAMPLERS:
            raise GenerationError(f"unknown sampler {self.sampler!r}; use one of {', '.join(SAMPLERS)}")
        if not np.isfinite(self.guidance) or not 0 <= self.guidance <= defaults.MAX_GUIDANCE:
            raise GenerationError(f"guidance must be 0..{defaults.MAX_GUIDANCE:g}, got {self.guidance}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed <= defaults.MAX_SEED:
            raise GenerationError(f"seed must be a whole number 0..{defaults.MAX_SEED}, got {self.seed}")
        if not np.isfinite(self.pose_strength) or not 0 <= self.pose_strength <= 1:
            raise GenerationError(f"pose strength must be 0..1, got {self.pose_strength}")
        if self.durations is not None and not all(np.isfinite(d) and d > 0 for d in self.durations):
            raise GenerationError(f"durations must be positive seconds, got {', '.join(f'{d:g}' for d in self.durations)}")


@dataclass(frozen=True)
class SubActionPlan:
    """A sub-action as the generator sees it before sampling: its text, the duration model's
    proposal (seconds; scaled to fill the clip), which sub-action it happens during, and a
    warning when the model was not trained on anything like it."""

    text: str
    seconds: float
    simultaneous_with: int | None
    warning: str | None


@dataclass
class Result:
    clip: MotionClip
    guides: list[Guide]
    timings: dict[str, float]
    spans: list[tuple[int, int]]  # frames of each sub-action
    guide_frames: list[int]  # the frame each guide pose was placed at
    warnings: list[str]  # e.g. a sub-action outside what the model was trained on


class MotionModel:
    """The exported denoiser and pose encoder, checked against the asset manifest."""

    def __init__(self, folder: Path | None = None, threads: int = 2):
        import onnxruntime as ort

        root = assets_dir()
        folder = folder or root / MODEL_DIR
        if not (folder / "model.json").exists() and (folder / MODEL_DIR / "model.json").exists():
            root, folder = folder, folder / MODEL_DIR  # a model folder (export-model --out) with its manifest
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

    def pose_feature(self, poses: np.ndarray, slot_mask: np.ndarray) -> np.ndarray:
        """``poses (B, S, 132)``, ``slot_mask (B, S)`` -> ``(B, S, d)``; zeros for a model without
        pose guidance."""
        if self.pose_encoder is None:
            return np.zeros(poses.shape[:2] + (self.d_model,), np.float32)
        return self.pose_encoder.run(None, {"poses": poses.astype(np.float32), "slot_mask": slot_mask.astype(np.float32)})[0]

    def predict_x0(self, x_t: np.ndarray, t: int, cond: dict[str, np.ndarray], guidance: float) -> np.ndarray:
        """Guided x0 prediction for ``x_t (1, N, 140)``: conditional and unconditional in one
        batch. ``cond``: ``f_text (1, E)``, ``sub_text (1, S, E)``, ``f_pose (1, S, d)``,
        ``frame_sub (1, N, S)``."""
        feeds = {name: np.repeat(value, 2, axis=0).astype(np.float32) for name, value in cond.items()}
        feeds |= {"x_t": np.repeat(x_t, 2, axis=0).astype(np.float32), "t": np.full(2, t, np.int64),
                  "keep": np.array([1.0, 0.0], np.float32)}
        cond_x0, uncond_x0 = self.denoiser.run(None, feeds)[0]
        return (uncond_x0 + guidance * (cond_x0 - uncond_x0))[None]

    def normalise_pose(self, pose: np.ndarray) -> np.ndarray:
        """A guide pose ``(132,)`` in the standardised units of the rotation features."""
        return (pose - self.mean[ROTATION_FEATURES]) / self.std[ROTATION_FEATURES]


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

    def plan(self, prompt: str) -> list[SubActionPlan]:
        """The prompt's sub-actions with proposed durations and coverage warnings (for a panel
        that shows them before generating)."""
        return self._plan(prompt)[2]

    def _plan(self, prompt: str) -> tuple[list[SubAction], np.ndarray, list[SubActionPlan]]:
        """Sub-actions, embeddings ``(1 + n, E)`` of the prompt and each sub-action, and plans."""
        subs = split_prompt(prompt)
        if len(subs) > self.model.slots:
            raise GenerationError(f"the prompt has {len(subs)} sub-actions; the model takes at most {self.model.slots}")
        emb = self.encoder.encode([prompt] + [s.text for s in subs])
        clusters = self.retriever.nearest_clusters(emb[1:])[0][:, 0]
        known = nearest_known(self.retriever.memory, [s.text for s in subs], emb[1:])
        plans = [SubActionPlan(s.text, float(self.retriever.memory.cluster_seconds[c]), s.simultaneous_with,
                               None if k.known else k.warning()) for s, c, k in zip(subs, clusters, known)]
        return subs, emb, plans

    def generate(self, prompt: str, settings: Settings = Settings()) -> Result:
        settings.check()
        times: dict[str, float] = {}
        t0 = time.perf_counter()
        subs, emb, plans = self._plan(prompt)
        times["split_encode"] = time.perf_counter() - t0
        warnings = [p.warning for p in plans if p.warning]

        t0 = time.perf_counter()
        rng = np.random.default_rng(settings.seed)
        if not settings.split_text:  # the no-split ablation: one sub-action, the whole prompt
            subs, emb = [SubAction(prompt, "", (0, len(prompt)))], emb[[0, 0]]
            plans = [SubActionPlan(prompt, settings.seconds, None, None)]
        guides = self.retriever.draw(emb[1:], rng, fixed=not settings.random_selection)
        for i, pose_id in settings.picks.items():
            if not 0 <= i < len(guides):
                raise GenerationError(f"pick for sub-action {i + 1}, but the prompt has {len(guides)} sub-actions")
            guides[i] = self.retriever.guide(pose_id)
        times["retrieve"] = time.perf_counter() - t0

        n = int(round(settings.seconds * GENERATED_FPS))
        durations = settings.durations or [p.seconds for p in plans]
        if len(durations) != len(subs):
            raise GenerationError(f"{len(durations)} durations for {len(subs)} sub-actions ({'; '.join(s.text for s in subs)})")
        try:
            spans = layout_spans(durations, [s.simultaneous_with for s in subs], n)
        except SpanError as exc:
            raise GenerationError(str(exc)) from None
        k, slots = len(subs), self.model.slots
        sub_text = np.zeros((1, slots, emb.shape[1]), np.float32)
        sub_text[0, :k] = emb[1 : k + 1]
        poses = np.zeros((1, slots, guides[0].pose.shape[0]), np.float32)
        poses[0, :k] = [g.pose for g in guides]
        slot_mask = (np.arange(slots) < k)[None].astype(np.float32)
        guide_frames = [a + int(round(self.retriever.phase(g.pose_id) * (b - a - 1))) for g, (a, b) in zip(guides, spans)]
        targets = [PoseTarget(f, self.model.normalise_pose(g.pose)) for g, f in zip(guides, guide_frames)]

        t0 = time.perf_counter()
        cond = {"f_text": emb[:1], "sub_text": sub_text, "f_pose": self.model.pose_feature(poses, slot_mask),
                "frame_sub": frame_weights(spans, n, slots)[None]}
        sampler = SAMPLERS[settings.sampler]()
        sampler.set_timesteps(settings.steps)
        x = rng.standard_normal((1, n, FEATURE_DIM)).astype(np.float32)
        for t in sampler.timesteps:
            x0 = impute(self.model.predict_x0(x, int(t), cond, settings.guidance), targets, settings.pose_strength)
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
        clip.guides = [g.as_record() | {"picked": i in settings.picks, "frames": list(span), "guide_frame": f}
                       for i, (g, span, f) in enumerate(zip(guides, spans, guide_frames))]
        clip.seed = settings.seed
        clip.model = self.model.id
        clip.generation = settings.provenance() | {"durations": [round((b - a) / GENERATED_FPS, 3) for a, b in spans]}
        return Result(clip, guides, times, spans, guide_frames, warnings)
