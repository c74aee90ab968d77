"""Text -> motion with the shipped model: numpy + onnxruntime only (no torch), also inside Blender.

prompt -> sub-actions (spaCy) -> embeddings (MiniLM ONNX) -> guide poses (pose memory, or the
user's picks) -> each sub-action's frames (the action statistics' durations, or the user's) ->
temporal pose encoder -> denoiser sampled with DDIM, classifier-free guidance, guide-pose imputation
and each sub-action's net turn steered to the one its words state or the action statistics' -> features
decoded to a clip -> foot contact cleanup.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import defaults
from .assets import MODEL_DIR, assets_dir, check_encoder_id, read_manifest, sha256_file, verify_file
from .cleanup import detect_contacts, fix_feet, fix_feet_cyclic
from .clip import GENERATED_FPS, MotionClip
from .clip_ops import at_fps, blend_towards, close_cycle, in_place, on_ground
from .constraints import START_HEADING, Placement, TurnTarget, steer_turns
from .control import Constraints
from .errors import Pgt2mError, needs_extra
from .features import CONTACT_FEATURES, FEATURE_DIM, HEIGHT_AND_ROTATIONS, ROTATION_FEATURES, decode
from .keys import keys_outside
from .memory.action_stats import STATS_ASSET, ActionStats, load_action_stats
from .memory.coverage import Backing, nearest_known
from .memory.default import MEMORY_ASSET, open_retriever
from .memory.retrieve import Guide, Retriever
from .sampling import SAMPLERS
from .sampling.guidance import GUIDE_GAP, PoseTarget, held_frames, impute, key_weights, spread_frames
from .sampling.windows import Window, blend, plan_windows
from .support import supported
from .spans import SpanError, frame_weights, layout_spans
from .text.encoder import TextEncoder, get_encoder
from .text.postures import holds_posture
from .text.split import SubAction, split_prompt
from .text.stated_turns import stated_turn, without_circles
from .timeline import Timeline, TimelineEntry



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
    turn_strength: float = defaults.TURN_STRENGTH  # steer each sub-action's net turn to its stated or learned one (0 = off)
    # ablations of the paper's Table 5 (pgt2m eval table): retrieve with the whole prompt / the
    # cluster's first pose instead of a random one
    split_text: bool = True
    random_selection: bool = True
    loop: bool = False  # a cycle: the last frame runs into the first (plus one closing frame)
    in_place: bool = False  # ground-plane root motion removed, kept as the clip's root_motion channel
    fps: float = GENERATED_FPS  # frame rate of the written clip (generated at 20 fps, then resampled)
    seat_height: float = defaults.SEAT_HEIGHT  # m: what a sitting body sits on (0.45: a chair, 0: the floor)

    def frames(self) -> int:
        """Frames generated at 20 fps; a loop's count is rounded up so its closing frame falls on a
        frame of ``fps`` too."""
        n = round(self.seconds * GENERATED_FPS)
        if self.loop:
            rate = int(GENERATED_FPS)
            step = rate // math.gcd(rate, round(self.fps))
            n = -(-n // step) * step
        return n

    def provenance(self) -> dict:
        """What a clip records of how it was sampled."""
        return {"sampler": self.sampler, "steps": self.steps, "guidance": self.guidance, "pose_strength": self.pose_strength,
                "turn_strength": self.turn_strength,
                "cleanup": self.cleanup, "split_text": self.split_text, "random_selection": self.random_selection,
                "loop": self.loop, "in_place": self.in_place, "fps": self.fps, "seat_height": self.seat_height}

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
        if not np.isfinite(self.turn_strength) or not 0 <= self.turn_strength <= 1:
            raise GenerationError(f"turn strength must be 0..1, got {self.turn_strength}")
        if not np.isfinite(self.seat_height) or not 0 <= self.seat_height <= defaults.MAX_SEAT_HEIGHT:
            raise GenerationError(f"seat height must be 0..{defaults.MAX_SEAT_HEIGHT:g} m, got {self.seat_height}")
        if self.fps not in defaults.FPS_CHOICES:
            raise GenerationError(f"fps must be one of {', '.join(f'{f:g}' for f in defaults.FPS_CHOICES)}, got {self.fps:g}")
        if self.durations is not None and not all(np.isfinite(d) and d > 0 for d in self.durations):
            raise GenerationError(f"durations must be positive seconds, got {', '.join(f'{d:g}' for d in self.durations)}")


@dataclass(frozen=True)
class SubActionPlan:
    """A sub-action as the generator sees it before sampling: its text, the duration model's
    proposal (seconds of one performance; scaled to fill the clip), which sub-action it happens
    during, a warning when the model was not trained on anything like it, and its net turn
    (degrees, counter-clockwise positive; None where the model decides): the one its words state
    (``turn_stated``; with ``turn_either_way`` only its size was said; ``turn_circling``: moving
    in a circle), else the action statistics'."""

    text: str
    seconds: float
    simultaneous_with: int | None
    warning: str | None
    turn: float | None = None
    turn_stated: bool = False
    turn_either_way: bool = False
    turn_circling: bool = False


@dataclass
class Result:
    clip: MotionClip
    guides: list[Guide]
    timings: dict[str, float]
    spans: list[tuple[int, int]]  # frames of each sub-action
    guide_frames: list[int | None]  # the frame each guide pose was imputed at (None: no room, not imputed)
    warnings: list[str]  # e.g. a sub-action outside what the model was trained on
    timeline: Timeline  # the sub-actions' layout in seconds (editable, pgt2m generate --timeline)


# bumped whenever the same model, assets and settings generate other motion (how guide poses are
# imputed, what the denoiser reads): caches of generated motion (pgt2m eval table) key on it
SAMPLING_REVISION = 2

# the seed's own random stream for the directions of turns said without one: drawing them from
# the sampling noise's stream would change every motion of that seed
TURN_DIRECTION_STREAM = 1
TURN_MENTION_MIN = 10.0  # degrees: a smaller net turn keeps the heading, nothing worth a line


def turn_targets_of(spans: list[tuple[int, int]], plans: list[SubActionPlan], seed: int = 0) -> list[TurnTarget]:
    """One turn target per span from the sub-actions' planned turns (where the model decides:
    none). Sub-actions done "while" another share its span; of those, the one that turns
    furthest decides: "turns left while waving" turns, though waving alone keeps its heading.
    A turn said without a direction ("turns around") goes the way ``seed`` draws: left for some
    seeds, right for others, the same for the same seed."""
    directions = np.random.default_rng([seed, TURN_DIRECTION_STREAM]).choice([-1.0, 1.0], len(plans))
    best: dict[tuple[int, int], tuple[float, bool]] = {}
    for span, plan, direction in zip(spans, plans, directions):
        if plan.turn is not None and abs(plan.turn) >= abs(best.get(span, (0.0,))[0]):
            best[span] = (direction * abs(plan.turn) if plan.turn_either_way else plan.turn, plan.turn_circling)
    return [TurnTarget(a, b, float(np.radians(t)), circling) for (a, b), (t, circling) in best.items()]


def describe_turn(turn: float | None, either_way: bool = False) -> str:
    """How a net turn (degrees, counter-clockwise positive) reads to a user: "93 degrees left"; empty
    where none is steered or it is below :data:`TURN_MENTION_MIN`."""
    if turn is None or abs(turn) < TURN_MENTION_MIN:
        return ""
    return f"{abs(turn):.0f} degrees {'either way' if either_way else 'left' if turn > 0 else 'right'}"


def model_files(folder: Path | None = None) -> tuple[Path, Path]:
    """The assets root and the folder holding ``model.json`` and the ONNX files of a model:
    ``folder`` itself, its ``model/`` (a model folder from export-model --out, with its own
    manifest), or the shipped model when None."""
    root = assets_dir()
    folder = folder or root / MODEL_DIR
    if not (folder / "model.json").exists() and (folder / MODEL_DIR / "model.json").exists():
        return folder, folder / MODEL_DIR
    return root, folder


class MotionModel:
    """The exported denoiser and pose encoder, checked against the asset manifest."""

    def __init__(self, folder: Path | None = None, threads: int = 2):
        try:
            import onnxruntime as ort
        except ImportError as exc:
            raise needs_extra(exc, "the motion model") from None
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
        self.meta = json.loads(paths["model.json"].read_text())
        self.id = self.meta["id"]
        self.mean = np.array(self.meta["norm_mean"], np.float32)
        self.std = np.array(self.meta["norm_std"], np.float32)
        mc = self.meta["config"]["model"]
        self.d_model, self.slots, self.use_pose = mc["d_model"], mc["guide_slots"], mc["use_pose"]
        self.max_frames = mc["max_frames"]  # the longest window the denoiser takes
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
        """Guided x0 prediction for ``x_t (K, W, 140)``, one row per window, conditional and
        unconditional in one batch. ``cond``: ``f_text (K, E)``, ``sub_text (K, S, E)``,
        ``f_pose (K, S, d)``, ``frame_sub (K, W, S)``."""
        k = x_t.shape[0]
        feeds = {name: np.concatenate([value, value]).astype(np.float32) for name, value in cond.items()}
        feeds |= {"x_t": np.concatenate([x_t, x_t]).astype(np.float32), "t": np.full(2 * k, t, np.int64),
                  "keep": np.repeat(np.array([1.0, 0.0], np.float32), k)}
        out = self.denoiser.run(None, feeds)[0]
        cond_x0, uncond_x0 = out[:k], out[k:]
        return uncond_x0 + guidance * (cond_x0 - uncond_x0)

    def normalise(self, values: np.ndarray, columns: slice | np.ndarray = ROTATION_FEATURES) -> np.ndarray:
        """Feature ``values`` of ``columns`` (default a guide pose's 132 rotation features) in the
        model's standardised units."""
        return (values - self.mean[columns]) / self.std[columns]

    def denormalise(self, x: np.ndarray) -> np.ndarray:
        return x * self.std + self.mean


class Generator:
    """Holds the model, encoder and memory so repeated generations are warm."""

    def __init__(self, model: MotionModel | None = None, encoder: TextEncoder | None = None, retriever: Retriever | None = None,
                 stats: ActionStats | None = None):
        self.model = model or MotionModel()
        self.encoder = encoder or get_encoder()
        check_encoder_id(self.model.meta["encoder_id"], f"model {self.model.id}", self.encoder.encoder_id)
        # a model folder exported before the action statistics existed has none: its turns are the
        # model's and its durations the pose memory's per-cluster medians
        self.stats = stats or (load_action_stats(verify_file(STATS_ASSET), self.encoder.encoder_id)
                               if STATS_ASSET in read_manifest()["files"] else None)
        if retriever is None:
            memory_sha = sha256_file(verify_file(MEMORY_ASSET))
            if memory_sha != self.model.meta["memory_sha256"]:
                raise GenerationError(f"model {self.model.id} was trained with another pose memory than the shipped "
                                      f"one ({memory_sha[:12]}); re-export the model or restore the memory")
        self.retriever = retriever or open_retriever()
        self._stats_clusters: tuple[np.ndarray, np.ndarray] | None = None  # (centres, each statistics text's cluster)
        split_prompt("a person stands")  # load spaCy now, not inside the first generation

    def embed(self, texts: list[str]) -> np.ndarray:
        """Sentence embeddings ``(N, E)`` of ``texts`` as the denoiser and the pose memory read
        them: without the circles the stated turns draw (:func:`~pgt2m_engine.text.stated_turns.without_circles`)."""
        return self.encoder.encode([without_circles(t) for t in texts])

    def candidates(self, text: str, rng: np.random.Generator, top_clusters: int, per_cluster: int) -> list[list[Guide]]:
        """The pose memory's candidate guide poses for one sub-action's ``text``, read as
        generation reads it (:meth:`embed`): ``top_clusters`` groups of ``per_cluster``."""
        text = without_circles(text)
        return self.retriever.candidates(self.encoder.encode([text])[0], rng, top_clusters, per_cluster, text=text)

    def plan(self, prompt: str) -> list[SubActionPlan]:
        """The prompt's sub-actions with proposed durations and coverage warnings (for a panel
        that shows them before generating)."""
        return self._plan(prompt)[2]

    def _plan(self, prompt: str) -> tuple[list[SubAction], np.ndarray, list[SubActionPlan]]:
        """Sub-actions, embeddings ``(1 + n, E)`` of the prompt and each sub-action, and plans."""
        subs = split_prompt(prompt)
        emb = self.embed([prompt] + [s.text for s in subs])
        return subs, emb, self._plans([s.text for s in subs], emb[1:], [s.simultaneous_with for s in subs])

    def _plans(self, texts: list[str], emb: np.ndarray, simultaneous_with: list[int | None]) -> list[SubActionPlan]:
        known = nearest_known(self.retriever.memory, texts, emb)
        if self.stats is not None:
            learned, seconds, backing = self.stats.turn_of(emb), self.stats.seconds_of(emb), self._backing(emb)
        else:
            clusters = self.retriever.nearest_clusters(emb)[0][:, 0]
            learned, seconds = [None] * len(emb), [float(self.retriever.memory.cluster_seconds[c]) for c in clusters]
            backing = [None] * len(emb)
        plans = []
        for text, secs, j, k, turn, behind in zip(texts, seconds, simultaneous_with, known, learned, backing):
            plan = SubActionPlan(text, secs, j, k.warning(behind), None if turn is None else float(np.degrees(turn)))
            stated = stated_turn(text)  # the prompt's own words outrank the corpus
            plans.append(plan if stated is None else replace(plan, turn=stated.degrees, turn_stated=True,
                                                             turn_either_way=stated.either_way, turn_circling=stated.circling))
        return plans

    def timeline(self, prompt: str, settings: Settings = Settings()) -> Timeline:
        """The prompt laid out over ``settings.seconds`` by the duration model (or
        ``settings.durations``): the layout :meth:`generate` uses, for a user to edit."""
        settings.check()
        return self._layout(prompt, settings)[0]

    def _layout(self, prompt: str, settings: Settings) -> tuple[Timeline, np.ndarray, list[SubActionPlan]]:
        subs, emb, plans = self._plan(prompt)
        if not settings.split_text:  # the no-split ablation: one sub-action, the whole prompt
            subs, emb = [SubAction(prompt, "", (0, len(prompt)))], emb[[0, 0]]
            plans = [replace(self._plans([prompt], emb[:1], [None])[0], seconds=settings.seconds, warning=None)]
        n = settings.frames()
        durations = settings.durations or [p.seconds for p in plans]
        if len(durations) != len(subs):
            raise GenerationError(f"{len(durations)} durations for {len(subs)} sub-actions ({'; '.join(s.text for s in subs)})")
        try:
            spans = layout_spans(durations, [s.simultaneous_with for s in subs], n)
        except SpanError as exc:
            raise GenerationError(str(exc)) from None
        seconds = n / GENERATED_FPS
        entries = tuple(TimelineEntry(s.text, a / GENERATED_FPS, b / GENERATED_FPS, settings.picks.get(i), s.simultaneous_with is not None)
                        for i, (s, (a, b)) in enumerate(zip(subs, spans)))
        for i in settings.picks:
            if not 0 <= i < len(subs):
                raise GenerationError(f"pick for sub-action {i + 1}, but the prompt has {len(subs)} sub-actions")
        return Timeline(entries, seconds), emb, plans

    def generate(self, prompt: str, settings: Settings = Settings(), constraints: Constraints | None = None) -> Result:
        """Motion for ``prompt`` over ``settings.seconds``, meeting ``constraints``."""
        settings.check()
        t0 = time.perf_counter()
        timeline, emb, plans = self._layout(prompt, settings)
        times = {"split_encode": time.perf_counter() - t0}
        return self._sample(timeline, emb[1:], plans, settings, constraints or Constraints(), times, prompt, emb[0])

    def generate_timeline(self, timeline: Timeline, settings: Settings = Settings(), constraints: Constraints | None = None,
                          turn_seed: int | None = None) -> Result:
        """Motion for a timeline of sub-actions (its own length; ``settings.seconds`` is unused);
        ``turn_seed``: whose directions turns said without one take (default ``settings.seed``)."""
        settings = replace(settings, seconds=timeline.seconds)
        settings.check()
        t0 = time.perf_counter()
        texts = [e.text for e in timeline.entries]
        emb = self.embed(texts)
        plans = self._plans(texts, emb, [0 if e.simultaneous else None for e in timeline.entries])
        times = {"split_encode": time.perf_counter() - t0}
        return self._sample(timeline, emb, plans, settings, constraints or Constraints(), times, None, None, turn_seed)

    def regenerate(self, result: Result, index: int, settings: Settings) -> Result:
        """``result`` with sub-action ``index``'s frames generated anew (``settings.seed``), every
        other frame kept as it was: a variation of one part of a motion."""
        if not 0 <= index < len(result.spans):
            raise GenerationError(f"sub-action {index + 1}: the motion has {len(result.spans)} sub-actions")
        if result.clip.fps != GENERATED_FPS or result.clip.generation.get("loop") or result.clip.generation.get("in_place"):
            raise GenerationError("only a plain 20 fps motion can have one sub-action regenerated (not a loop, in place or resampled)")
        # the kept frames are keys: a turn said without a direction keeps the way it went
        return self.generate_timeline(result.timeline, replace(settings, fps=GENERATED_FPS, loop=False, in_place=False),
                                      Constraints(keys_outside(result.clip, result.spans[index])),
                                      turn_seed=result.clip.generation.get("turn_seed", result.clip.seed))

    def _sample(self, timeline: Timeline, emb: np.ndarray, plans: list[SubActionPlan], settings: Settings,
                constraints: Constraints, times: dict[str, float], prompt: str | None, prompt_emb: np.ndarray | None,
                turn_seed: int | None = None) -> Result:
        """Sample a timeline: ``emb (k, E)`` its sub-actions' embeddings; ``prompt_emb (E,)`` the
        whole prompt's, the text of a window that holds every sub-action; ``turn_seed`` the seed
        whose directions turns said without one take (default ``settings.seed``)."""
        warnings = [p.warning for p in plans if p.warning]
        model = self.model
        n = round(timeline.seconds * GENERATED_FPS)
        spans = timeline.spans(GENERATED_FPS)
        constraints.check(n, settings.loop, settings.in_place)
        warnings += constraints.warnings()

        t0 = time.perf_counter()
        rng = np.random.default_rng(settings.seed)
        read = [without_circles(e.text) for e in timeline.entries]  # as ``emb`` was made (:meth:`embed`)
        guides = self.retriever.draw(emb, rng, fixed=not settings.random_selection, texts=read)
        for i, e in enumerate(timeline.entries):
            if e.pose is not None:
                guides[i] = self.retriever.guide(e.pose)
        picked = {i for i, e in enumerate(timeline.entries) if e.pose is not None}
        emb, prompt_emb = self._with_picked_texts(emb, prompt_emb, {i: guides[i] for i in picked})
        times["retrieve"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        windows = plan_windows(n, model.max_frames, loop=settings.loop)
        cond = self._window_conditions(windows, timeline, read, spans, emb, guides, prompt_emb)
        at_phase = [a + int(round(self.retriever.phase(g.pose_id) * (b - a - 1))) for g, (a, b) in zip(guides, spans)]
        keyed = [k.frame for k in constraints.keys if k.rotations is not None]
        guide_frames = spread_frames(at_phase, spans, keyed, GUIDE_GAP, picked)
        warnings += [f"sub-action {i + 1} ({timeline.entries[i].text!r}): the picked pose has no frame {GUIDE_GAP} frames clear of "
                     "the keyed poses, so it guides the motion without being imposed" for i in sorted(picked) if guide_frames[i] is None]
        targets = [self._guide_target(g, f, settings.pose_strength) for g, f in zip(guides, guide_frames) if f is not None]
        targets += [self._guide_target(guides[i], f, settings.pose_strength)
                    for i, f in held_frames(guide_frames, spans, [holds_posture(t) for t in read], keyed, GUIDE_GAP)]
        targets += constraints.pose_targets(model.normalise)
        if self.stats is None and settings.turn_strength > 0 and not all(p.turn_stated for p in plans):
            warnings.append("these assets have no action statistics (export the model folder again): how far each sub-action "
                            "turns is left to the model")
        turn_seed = settings.seed if turn_seed is None else turn_seed
        turn_targets = turn_targets_of(spans, plans, turn_seed) if settings.turn_strength > 0 else []
        steered = {(t.start, t.stop): t.turn for t in turn_targets}  # what each span's frames turn by
        times["condition"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        sampler = SAMPLERS[settings.sampler]()
        sampler.set_timesteps(settings.steps)
        x = rng.standard_normal((1, n, FEATURE_DIM)).astype(np.float32)
        window_frames = np.stack([w.frames for w in windows])
        placement, overshoot = Placement(np.zeros(2), START_HEADING), 0.0
        projects = bool(constraints.keys) or constraints.path is not None or settings.loop  # else the root is free
        for t in sampler.timesteps:
            x0 = blend(model.predict_x0(x[0][window_frames], int(t), cond, settings.guidance), windows, n)[None]
            x0 = impute(x0, targets)
            if turn_targets or projects:  # the root, in metres and radians
                feats = model.denormalise(x0[0])
                if turn_targets:  # before the constraints: keys, a path or a loop decide the heading where they apply
                    feats = steer_turns(feats, turn_targets, settings.turn_strength)
                if projects:
                    feats, placement, overshoot = constraints.fit(feats, settings.loop)
                x0 = model.normalise(feats, slice(None))[None].astype(np.float32)
            x = sampler.step(x0, int(t), x, rng)
        times["denoise"] = time.perf_counter() - t0
        if overshoot > 0.05:
            warnings.append(f"the motion covers {overshoot:.1f} m more than the path is long: past its end the character "
                            "goes on straight (give a longer path, fewer seconds or times)")

        t0 = time.perf_counter()
        feats = model.denormalise(x[0])
        if settings.loop:  # the frame after the last is the first again: decode it to learn the cycle's offset
            feats = np.concatenate([feats, feats[:1]])
        clip = decode(feats, GENERATED_FPS, placement.xy, placement.heading)
        if not constraints.fixes_height():
            clip = on_ground(clip)  # the predicted root height drifts by a few cm
            clip = supported(clip, settings.seat_height)  # no floating: on the floor, a seat, or a jump
        # a continued motion's velocity, not only its pose, at frame 0 (before the feet are fixed,
        # so the carried swing does not slide a planted foot)
        clip = constraints.carry(clip)
        times["decode"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        if settings.cleanup:
            body = clip.slice(0, n) if settings.loop else clip
            contacts = detect_contacts(body.positions(), feats[:n, CONTACT_FEATURES])
            if settings.loop:  # cleaned across the seam, so the cycle still runs into its start
                offset = clip.root_translation[n] - clip.root_translation[0]
                clip = close_cycle(fix_feet_cyclic(body, contacts, offset), offset)
            else:
                clip = fix_feet(body, contacts)
                if constraints.keys:  # keyed frames are the keys, not the cleanup's variant of them
                    clip = blend_towards(clip, body, key_weights([k.frame for k in constraints.keys], n))
        times["cleanup"] = time.perf_counter() - t0
        clip = at_fps(clip, settings.fps)
        if settings.in_place:
            clip = in_place(clip)

        scale = settings.fps / GENERATED_FPS
        clip.text = prompt if prompt is not None else "; ".join(e.text for e in timeline.entries)
        clip.sub_actions = [e.text for e in timeline.entries]
        clip.guides = [g.as_record() | {"picked": i in picked, "frames": [round(a * scale), round(b * scale)], "guide_frame": None if f is None else round(f * scale)}
                       for i, (g, (a, b), f) in enumerate(zip(guides, spans, guide_frames))]
        clip.seed = settings.seed
        clip.model = model.id
        clip.generation = settings.provenance() | constraints.provenance() | {
            "durations": [round((b - a) / GENERATED_FPS, 3) for a, b in spans], "windows": len(windows),
            "turns": [round(float(np.degrees(steered[span])), 1) if span in steered else None for span in spans],
            "turn_seed": int(turn_seed)}
        return Result(clip, guides, times, spans, guide_frames, warnings, timeline)

    def _backing(self, emb: np.ndarray) -> list[Backing | None]:
        """``ActionStats.backing`` of ``emb``, the statistics texts' clusters worked out once per
        memory (the add-on reopens the retriever when the user adds poses)."""
        centres = self.retriever.memory.centres
        if self._stats_clusters is None or self._stats_clusters[0] is not centres:
            self._stats_clusters = (centres, self.stats.clusters(centres))
        return self.stats.backing(emb, centres, self._stats_clusters[1])

    def _with_picked_texts(self, emb: np.ndarray, prompt_emb: np.ndarray | None,
                           picks: dict[int, Guide]) -> tuple[np.ndarray, np.ndarray | None]:
        """The sub-action (and prompt) embeddings the denoiser reads, each picked pose's own text
        (the training text it was filed under, e.g. "waves with the left hand") added to its
        sub-action's: the picked pose decides what the text leaves open, which hand or leg,
        instead of the text's prior (the corpus waves the right hand more often than the left)."""
        named = {i: g.text for i, g in picks.items() if g.text}  # a user's own pose may have no text
        if not named:
            return emb, prompt_emb
        pose_emb = self.embed(list(named.values()))
        emb = emb.copy()
        for i, e in zip(named, pose_emb):
            emb[i] = _unit(emb[i] + e)
        if prompt_emb is not None:
            prompt_emb = _unit(prompt_emb + pose_emb.mean(axis=0))
        return emb, prompt_emb

    def _guide_target(self, guide: Guide, frame: int, strength: float) -> PoseTarget:
        """The imputation target of a guide pose at ``frame``: its rotations, and its root height
        where the memory knows the height it was taken at (else the model decides the height, and a
        crouch's bent legs can end up under a standing pelvis, straightened by the foot cleanup)."""
        height = self.retriever.height(guide.pose_id)
        if not np.isfinite(height):
            return PoseTarget(frame, self.model.normalise(guide.pose), strength=strength)
        values = np.concatenate([[height], guide.pose])
        return PoseTarget(frame, self.model.normalise(values, HEIGHT_AND_ROTATIONS), HEIGHT_AND_ROTATIONS, strength)

    def _window_conditions(self, windows: list[Window], timeline: Timeline, read: list[str], spans: list[tuple[int, int]],
                           emb: np.ndarray, guides: list[Guide], prompt_emb: np.ndarray | None) -> dict[str, np.ndarray]:
        """The denoiser's condition for each window ``(K, ...)``: the sub-actions it overlaps fill its
        slots, in the timeline's order (as training fills them); its text is the whole prompt when
        it holds all of them, else its sub-actions' texts as the model reads them (``read``) joined."""
        k, slots, n = len(spans), self.model.slots, max(b for _, b in spans)
        inside = np.zeros((k, n), bool)
        for i, (a, b) in enumerate(spans):
            inside[i, a:b] = True
        weights = frame_weights(spans, n, k)
        members = [np.flatnonzero(inside[:, w.frames].any(axis=1)) for w in windows]
        for m in members:
            if len(m) > slots:
                raise GenerationError(f"{len(m)} sub-actions ({timeline.entries[m[0]].text!r} ... {timeline.entries[m[-1]].text!r}) "
                                      f"fall within {self.model.max_frames / GENERATED_FPS:g} s; the model takes at most {slots} at once")
        f_text = np.zeros((len(windows), emb.shape[1]), np.float32)
        if prompt_emb is not None:
            f_text[:] = prompt_emb
        own = [w for w, m in enumerate(members) if prompt_emb is None or len(m) < k]
        if own:
            f_text[own] = self.encoder.encode([", then ".join(read[i] for i in members[w]) for w in own])
        length = len(windows[0].frames)
        sub_text = np.zeros((len(windows), slots, emb.shape[1]), np.float32)
        poses = np.zeros((len(windows), slots, guides[0].pose.shape[0]), np.float32)
        frame_sub = np.zeros((len(windows), length, slots), np.float32)
        for w, (window, m) in enumerate(zip(windows, members)):
            sub_text[w, : len(m)] = emb[m]
            poses[w, : len(m)] = [guides[i].pose for i in m]
            frame_sub[w, :, : len(m)] = weights[window.frames][:, m]
        slot_mask = (np.arange(slots)[None] < np.array([len(m) for m in members])[:, None]).astype(np.float32)
        return {"f_text": f_text, "sub_text": sub_text,
                "f_pose": self.model.pose_feature(poses, slot_mask), "frame_sub": frame_sub}


def _unit(v: np.ndarray) -> np.ndarray:
    return (v / max(float(np.linalg.norm(v)), 1e-12)).astype(np.float32)
