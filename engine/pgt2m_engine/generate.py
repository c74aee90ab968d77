"""Text -> motion with the shipped model: numpy + onnxruntime only (no torch), also inside Blender.

prompt -> sub-actions (spaCy) -> embeddings (MiniLM ONNX) -> guide poses (pose memory, or the
user's picks) -> each sub-action's frames (the action statistics' durations, or the user's) ->
temporal pose encoder -> denoiser sampled with DDIM, classifier-free guidance, guide-pose imputation
and each sub-action's net turn steered to the one its words state or the action statistics' -> features
decoded to a clip -> foot contact cleanup.

:class:`Generator` lays the prompt out and conditions the windows; the stages after that live in
:mod:`.stages`, the settings in :mod:`.settings`, the ONNX model in :mod:`.onnx_model`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from .assets import check_encoder_id, read_manifest, sha256_file, verify_file
from .motion.clip import GENERATED_FPS, MotionClip
from .control.constraints import Constraints
from .motion.features import CONTACT_FEATURES, GROUND_VELOCITY, HEADING_CHANGE, HEIGHT_AND_ROTATIONS
from .control.keys import keys_outside
from .memory.action_stats import STATS_ASSET, ActionStats, load_action_stats
from .memory.coverage import Backing, nearest_known
from .memory.default import MEMORY_ASSET, open_retriever
from .memory.pose import pose_positions, seated_on
from .memory.retrieve import Guide, Retriever
from .motion.support import PELVIS_ABOVE_SEAT, seatedness
from .onnx_model import MotionModel
from .plans import SubActionPlan, impositions, turn_targets_of
from .progress import GenerationCancelled, OnStep
from .sampling.guidance import FALLOFF_FRAMES, GUIDE_GAP, PoseTarget, held_frames, phase_frames, spread_frames, still_frames
from .sampling.windows import Window, plan_windows
from .settings import GenerationError, Settings
from .control.spans import SpanError, frame_weights, layout_spans
from .stages import PATH_OVERSHOOT_WARNING, Conditioning, clean_up, decode_motion, deliver, denoise, label
from .text.encoder import TextEncoder, get_encoder
from .text.counts import stated_count
from .text.postures import STILL_TEXT, holds_posture, stands_still
from .text.split import SubAction, split_prompt
from .text.stated_turns import stated_turn, without_circles
from .control.timeline import Timeline, TimelineEntry

# what callers of generation import from here
__all__ = ["GenerationCancelled", "GenerationError", "Generator", "MotionModel", "OnStep", "Result", "SAMPLING_REVISION",
           "Settings", "SubActionPlan"]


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
SAMPLING_REVISION = 5
# seconds per footfall of a walk: the median over the corpus's 585 training walks of three or
# more footfalls (corpus.observed.steps), what "takes three steps" lasts per step
STEP_SECONDS = 0.6
# Gaussian sigma (frames) of a posture's pull: sitting or lying down takes about a second, where
# the 0.15 s of a passing guide pose dropped a sitter 0.45 m in four frames
SETTLE_FRAMES = 6.0
MIN_STILL_SECONDS = 0.5  # counts that leave less of the clip than this stretch to fill it instead
# the frames a still body holds: ground velocity, heading change, foot contacts
STILL_COLUMNS = np.r_[GROUND_VELOCITY, HEADING_CHANGE, CONTACT_FEATURES]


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

    def plan(self, prompt: str, seconds: float | None = None) -> list[SubActionPlan]:
        """The prompt's sub-actions with proposed durations and coverage warnings (for a panel
        that shows them before generating); with ``seconds``, as :meth:`generate` lays them out
        over that long (counted sub-actions keep their length, a still body may follow), so the
        durations in proportion fill the clip as the generation's do."""
        subs, emb, plans = self._split_and_plan(prompt)
        return plans if seconds is None else self._counted_layout(subs, emb, plans, seconds)[2]

    def _split_and_plan(self, prompt: str) -> tuple[list[SubAction], np.ndarray, list[SubActionPlan]]:
        """Sub-actions, embeddings ``(1 + n, E)`` of the prompt and each sub-action, and plans."""
        subs = split_prompt(prompt)
        emb = self.embed([prompt] + [s.text for s in subs])
        return subs, emb, self._plan_texts([s.text for s in subs], emb[1:], [s.simultaneous_with for s in subs])

    def _plan_texts(self, texts: list[str], emb: np.ndarray, simultaneous_with: list[int | None]) -> list[SubActionPlan]:
        """The plan of each sub-action text: duration, coverage warning, net turn."""
        known = nearest_known(self.retriever.memory, texts, emb)
        if self.stats is not None:
            learned, seconds, backing = self.stats.turn_of(emb), self.stats.seconds_of(emb), self._backing(emb)
        else:
            clusters = self.retriever.nearest_clusters(emb)[0][:, 0]
            learned, seconds = [None] * len(emb), [float(self.retriever.memory.cluster_seconds[c]) for c in clusters]
            backing = [None] * len(emb)
        plans = []
        for text, secs, j, k, turn, behind in zip(texts, seconds, simultaneous_with, known, learned, backing):
            count = stated_count(text)
            if count is not None:  # the corpus's seconds are of one performance; steps go at its walking pace
                secs = count.times * (STEP_SECONDS if count.of_steps else secs)
            # a body held still by the generator itself needs no motion data behind it
            warning = None if stands_still(text) else k.warning(behind)
            plan = SubActionPlan(text, secs, j, warning, None if turn is None else float(np.degrees(turn)), count=count)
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
        """The prompt's timeline over ``settings.seconds``, with the embeddings and plans behind it."""
        subs, emb, plans = self._split_and_plan(prompt)
        if not settings.split_text:  # the no-split ablation: one sub-action, the whole prompt
            subs, emb = [SubAction(prompt, "", (0, len(prompt)))], emb[[0, 0]]
            plans = [replace(self._plan_texts([prompt], emb[:1], [None])[0], seconds=settings.seconds, warning=None)]
        n = settings.frames()
        if settings.durations is None and settings.split_text:
            subs, emb, plans = self._counted_layout(subs, emb, plans, n / GENERATED_FPS)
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
        return Timeline(entries, seconds, prompt), emb, plans

    def _counted_layout(self, subs: list[SubAction], emb: np.ndarray, plans: list[SubActionPlan],
                        seconds: float) -> tuple[list[SubAction], np.ndarray, list[SubActionPlan]]:
        """Sub-actions whose words count their performances or steps keep the length the count
        takes; the others share the rest of the clip. Where every sequential sub-action is counted
        and the counts end before the clip does, the body stands still for the rest (a
        sub-action of its own, :data:`STILL_TEXT`): "takes three steps forward" in 5 s takes three
        steps, not nine."""
        sequential = [i for i, s in enumerate(subs) if s.simultaneous_with is None]
        counted = [i for i in sequential if plans[i].count is not None]
        spare = seconds - sum(plans[i].seconds for i in counted)
        if not counted or spare <= 0:
            return subs, emb, plans  # nothing counted, or the counts fill the clip: shared in proportion
        free = [i for i in sequential if plans[i].count is None]
        if free:
            scale = spare / sum(plans[i].seconds for i in free)
            return subs, emb, [replace(p, seconds=p.seconds * scale) if i in free else p for i, p in enumerate(plans)]
        if spare < MIN_STILL_SECONDS:
            return subs, emb, plans
        still = self.embed([STILL_TEXT])
        plan = replace(self._plan_texts([STILL_TEXT], still, [None])[0], seconds=spare)
        return subs + [SubAction(STILL_TEXT, "", (0, 0))], np.concatenate([emb, still]), plans + [plan]

    def generate(self, prompt: str, settings: Settings = Settings(), constraints: Constraints | None = None,
                 on_step: OnStep | None = None) -> Result:
        """Motion for ``prompt`` over ``settings.seconds``, meeting ``constraints``; ``on_step``:
        the progress and cancel hook (:mod:`.progress`; False raises :class:`GenerationCancelled`)."""
        settings.check()
        t0 = time.perf_counter()
        timeline, emb, plans = self._layout(prompt, settings)
        times = {"split_encode": time.perf_counter() - t0}
        return self._sample(timeline, emb[1:], plans, settings, constraints or Constraints(), times, prompt, emb[0],
                            on_step=on_step)

    def generate_timeline(self, timeline: Timeline, settings: Settings = Settings(), constraints: Constraints | None = None,
                          turn_seed: int | None = None, on_step: OnStep | None = None) -> Result:
        """Motion for a timeline of sub-actions (its own length; ``settings.seconds`` is unused);
        ``turn_seed``: whose directions turns said without one take (default ``settings.seed``);
        ``on_step``: as for :meth:`generate`."""
        settings = replace(settings, seconds=timeline.seconds)
        settings.check()
        t0 = time.perf_counter()
        texts = [e.text for e in timeline.entries]
        # a timeline made from a prompt reads the prompt too, as the prompt's own generation did
        whole = [timeline.prompt] if timeline.prompt is not None else []
        emb = self.embed(whole + texts)
        prompt_emb, emb = (emb[0], emb[1:]) if whole else (None, emb)
        plans = self._plan_texts(texts, emb, [0 if e.simultaneous else None for e in timeline.entries])
        times = {"split_encode": time.perf_counter() - t0}
        return self._sample(timeline, emb, plans, settings, constraints or Constraints(), times, timeline.prompt,
                            prompt_emb, turn_seed, on_step)

    def regenerate(self, result: Result, index: int, settings: Settings, on_step: OnStep | None = None) -> Result:
        """``result`` with sub-action ``index``'s frames generated anew (``settings.seed``), every
        other frame kept as it was: a variation of one part of a motion; ``on_step``: as for
        :meth:`generate`."""
        if not 0 <= index < len(result.spans):
            raise GenerationError(f"sub-action {index + 1}: the motion has {len(result.spans)} sub-actions")
        if result.clip.fps != GENERATED_FPS or result.clip.generation.get("loop") or result.clip.generation.get("in_place"):
            raise GenerationError("only a plain 20 fps motion can have one sub-action regenerated (not a loop, in place or resampled)")
        # the kept frames are keys: a turn said without a direction keeps the way it went
        return self.generate_timeline(result.timeline, replace(settings, fps=GENERATED_FPS, loop=False, in_place=False),
                                      Constraints(keys_outside(result.clip, result.spans[index])),
                                      turn_seed=result.clip.generation.get("turn_seed", result.clip.seed), on_step=on_step)

    def _sample(self, timeline: Timeline, emb: np.ndarray, plans: list[SubActionPlan], settings: Settings,
                constraints: Constraints, times: dict[str, float], prompt: str | None, prompt_emb: np.ndarray | None,
                turn_seed: int | None = None, on_step: OnStep | None = None) -> Result:
        """Sample a timeline: ``emb (k, E)`` its sub-actions' embeddings; ``prompt_emb (E,)`` the
        whole prompt's, the text of a window that holds every sub-action; ``turn_seed`` the seed
        whose directions turns said without one take (default ``settings.seed``)."""
        warnings = [p.warning for p in plans if p.warning]
        n = round(timeline.seconds * GENERATED_FPS)
        spans = timeline.spans(GENERATED_FPS)
        constraints.check(n, settings.loop, settings.in_place)
        warnings += constraints.warnings()

        t0 = time.perf_counter()
        rng = np.random.default_rng(settings.seed)  # guide draws first, then the sampling noise
        read = [without_circles(e.text) for e in timeline.entries]  # as ``emb`` was made (:meth:`embed`)
        guides, picked = self._guides(timeline, emb, read, settings, rng)
        emb, prompt_emb = self._with_picked_texts(emb, prompt_emb, {i: guides[i] for i in picked})
        times["retrieve"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        c = self._condition(timeline, n, read, spans, emb, prompt_emb, guides, picked, plans, settings, constraints,
                            settings.seed if turn_seed is None else turn_seed, warnings)
        times["condition"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        x, placement, overshoot = denoise(self.model, c, settings, constraints, n, rng, on_step)
        times["denoise"] = time.perf_counter() - t0
        if overshoot > PATH_OVERSHOOT_WARNING:
            warnings.append(f"the motion covers {overshoot:.1f} m more than the path is long: past its end the character "
                            "goes on straight (give a longer path, fewer seconds or times)")

        t0 = time.perf_counter()
        clip, feats = decode_motion(self.model, x, settings, constraints, placement)
        times["decode"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        clip = clean_up(clip, feats, n, settings, constraints)
        times["cleanup"] = time.perf_counter() - t0
        clip = deliver(clip, settings)
        label(clip, timeline, prompt, guides, picked, spans, c, settings, constraints, self.model.id)
        return Result(clip, guides, times, spans, c.guide_frames, warnings, timeline)

    def _guides(self, timeline: Timeline, emb: np.ndarray, read: list[str], settings: Settings,
                rng: np.random.Generator) -> tuple[list[Guide], set[int]]:
        """Each sub-action's guide pose (drawn from the memory, or the entry's picked one) and
        which of them were picked."""
        guides = self.retriever.draw(emb, rng, fixed=not settings.random_selection, texts=read)
        picked = {i for i, e in enumerate(timeline.entries) if e.pose is not None}
        for i in picked:
            guides[i] = self.retriever.guide(timeline.entries[i].pose)
        return guides, picked

    def _condition(self, timeline: Timeline, n: int, read: list[str], spans: list[tuple[int, int]], emb: np.ndarray,
                   prompt_emb: np.ndarray | None, guides: list[Guide], picked: set[int], plans: list[SubActionPlan],
                   settings: Settings, constraints: Constraints, turn_seed: int, warnings: list[str]) -> Conditioning:
        """The windows and their conditions, the pose targets (guide poses at their phase, held
        postures, keys) and the turn targets; appends what the user should hear to ``warnings``."""
        windows = plan_windows(n, self.model.max_frames, loop=settings.loop)
        cond = self._window_conditions(windows, timeline, read, spans, emb, guides, prompt_emb)
        still = [stands_still(t) for t in read]  # the body's stillness is imposed, not a pose the memory has
        times = [impositions(p, (b - a) / GENERATED_FPS, i in picked, still[i]) for i, (p, (a, b)) in enumerate(zip(plans, spans))]
        owners, at_phase = phase_frames(spans, [self.retriever.phase(g.pose_id) for g in guides], times)
        keyed = [k.frame for k in constraints.keys if k.rotations is not None]
        placed = spread_frames(at_phase, [spans[i] for i in owners], keyed, GUIDE_GAP,
                               {j for j, i in enumerate(owners) if i in picked})
        guide_frames = [next((f for f, i in zip(placed, owners) if i == k), None) for k in range(len(guides))]
        warnings += [f"sub-action {i + 1} ({timeline.entries[i].text!r}): the picked pose has no frame {GUIDE_GAP} frames clear of "
                     "the keyed poses, so it guides the motion without being imposed" for i in sorted(picked) if guide_frames[i] is None]
        holds = [holds_posture(t) for t in read]
        imposed = [self._on_seat(g, settings.seat_height) if hold else g for g, hold in zip(guides, holds)]
        targets = [self._guide_target(imposed[i], f, settings.pose_strength, SETTLE_FRAMES if holds[i] else FALLOFF_FRAMES)
                   for f, i in zip(placed, owners) if f is not None]
        held = {i: self._held_target(imposed[i], settings.pose_strength) for i, hold in enumerate(holds) if hold}
        targets += [replace(held[i], frame=f) for i, f in held_frames(guide_frames, spans, holds, keyed, GUIDE_GAP)]
        still_target = self._still_target()
        targets += [replace(still_target, frame=f) for f in still_frames(spans, still, keyed, GUIDE_GAP)]
        targets += constraints.pose_targets(self.model.normalise)
        if self.stats is None and settings.turn_strength > 0 and not all(p.turn_stated for p in plans):
            warnings.append("these assets have no action statistics (export the model folder again): how far each sub-action "
                            "turns is left to the model")
        turn_targets = turn_targets_of(spans, plans, turn_seed) if settings.turn_strength > 0 else []
        return Conditioning(windows, cond, targets, turn_targets, guide_frames, turn_seed)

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

    def _guide_target(self, guide: Guide, frame: int, strength: float, falloff: float = FALLOFF_FRAMES) -> PoseTarget:
        """The imputation target of a guide pose at ``frame``: its rotations, and its root height
        where the memory knows the height it was taken at (else the model decides the height, and a
        crouch's bent legs can end up under a standing pelvis, straightened by the foot cleanup)."""
        height = self.retriever.height(guide.pose_id)
        if not np.isfinite(height):
            return PoseTarget(frame, self.model.normalise(guide.pose), strength=strength, falloff=falloff)
        values = np.concatenate([[height], guide.pose])
        return PoseTarget(frame, self.model.normalise(values, HEIGHT_AND_ROTATIONS), HEIGHT_AND_ROTATIONS, strength, falloff)

    @staticmethod
    def _on_seat(guide: Guide, seat_height: float) -> Guide:
        """A seated posture's guide with its feet brought down to the floor in front of a seat at
        ``seat_height`` (its pose token, what the denoiser reads, stays the memory's)."""
        if seatedness(pose_positions(guide.pose)[None])[0] < 0.5:
            return guide
        return replace(guide, pose=seated_on(guide.pose, seat_height + PELVIS_ABOVE_SEAT))

    def _held_target(self, guide: Guide, strength: float) -> PoseTarget:
        """A held posture's target (at frame 0; each held frame takes a copy): the guide's, and no
        travel over the ground (a body sitting or lying does not glide along with the walk before it)."""
        target = self._guide_target(guide, 0, strength)
        columns = np.r_[GROUND_VELOCITY, target.columns]
        values = np.r_[self.model.normalise(np.zeros(2), GROUND_VELOCITY), target.values]
        return PoseTarget(0, values, columns, strength)

    def _still_target(self) -> PoseTarget:
        """A body standing still (at frame 0; each still frame takes a copy): no travel, no turn,
        both feet planted."""
        values = np.r_[np.zeros(3), np.ones(4)]
        return PoseTarget(0, self.model.normalise(values, STILL_COLUMNS), STILL_COLUMNS)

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
