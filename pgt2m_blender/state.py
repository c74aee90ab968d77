"""The engine side of the add-on, free of bpy: the warm generator, candidate poses, the last
result, and generation as a cancellable background job with progress.

Operators call into this module; only they touch Blender data, always on the main thread.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from pgt2m_engine.control.constraints import Constraints
from pgt2m_engine.errors import Pgt2mError
from pgt2m_engine.generate import GenerationCancelled, Generator, Result, Settings, SubActionPlan
from pgt2m_engine.onnx_model import open_model
from pgt2m_engine.settings import DEFAULT_BASE
from pgt2m_engine.memory.default import open_retriever
from pgt2m_engine.memory.overlay import add_user_pose, user_poses_path
from pgt2m_engine.memory.pose import encode_pose
from pgt2m_engine.memory.retrieve import Guide
from pgt2m_engine.text.encoder import TextEncoder
from pgt2m_engine.text.split import split_prompt
from pgt2m_engine.control.timeline import Timeline

from .thumbnails import thumbnail_pixels

CANDIDATES_PER_CLUSTER = 6
CLUSTER_CHOICES = 4  # "other clusters" cycles through this many nearest clusters
KEPT_RESULTS = 16  # generations kept for undo: an undone Generate bakes the one before
# Loading the engine, stage by stage, with the share of the load each one starts at (measured:
# spaCy's parser is about 70% of it, warm or cold).
LOAD_STAGES = (("motion model", 0.0), ("text encoder", 0.05), ("parser", 0.2), ("pose memory", 0.9))
LOAD_SHARE = 0.6  # of a job's progress bar when the job loads the engine first


def default_threads() -> int:
    """All cores but one, which Blender's UI and depsgraph keep."""
    return max(1, (os.cpu_count() or 2) - 1)


class Session:
    """Engine objects shared by all operators, loaded on first use (seconds) and kept warm."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._generator: Generator | None = None
        self.threads = default_threads()
        self.base = DEFAULT_BASE  # the base model the generator holds (use_base)
        # generations by id; a scene's ``pgt2m.result_id`` names its own, so undo brings the
        # previous one back (ids start at a random base: another file's id never matches)
        self._results: dict[int, tuple[Result, dict[str, Any]]] = {}
        self._next_id = int.from_bytes(os.urandom(3), "little") + 1

    @property
    def loaded(self) -> bool:
        return self._generator is not None

    def keep(self, result: Result, settings: dict[str, Any]) -> int:
        """Keep a generation (with the settings a bake records); returns its id."""
        rid, self._next_id = self._next_id, self._next_id + 1
        self._results[rid] = (result, settings)
        for old in sorted(self._results)[:-KEPT_RESULTS]:
            del self._results[old]
        return rid

    def result(self, rid: int) -> tuple[Result, dict[str, Any]] | None:
        """The kept generation with this id, or None (never generated, or dropped as old)."""
        return self._results.get(rid)

    @property
    def last(self) -> Result | None:
        """The newest generation in this session."""
        return self._results[max(self._results)][0] if self._results else None

    def forget(self) -> None:
        self._results.clear()

    def configure(self, threads: int | None = None) -> None:
        """New settings (preferences): the generator reloads with them on next use."""
        with self._lock:
            self.threads = threads or default_threads()
            self._generator = None

    def use_base(self, base: str) -> None:
        """Generate with base model ``base`` (Settings.base): the generator reloads when it changes."""
        with self._lock:
            if base != self.base:
                self.base, self._generator = base, None

    def generator(self, on_stage: Callable[[str, float], None] | None = None) -> Generator:
        """The warm generator (model, encoder, pose memory with the user's overlay), loaded on
        first use with ``on_stage(name, share_done)`` called as each stage begins.

        A fresh :class:`TextEncoder` rather than the engine's process-wide one, so a changed
        assets folder takes effect.
        """
        with self._lock:
            if self._generator is None:
                report = on_stage or (lambda name, share_done: None)
                model_stage, encoder_stage, parser_stage, memory_stage = LOAD_STAGES
                report(*model_stage)
                model = open_model(self.base, threads=self.threads)
                report(*encoder_stage)
                encoder = TextEncoder()
                report(*parser_stage)
                split_prompt("a person stands")  # spaCy, the longest stage
                report(*memory_stage)
                self._generator = Generator(model=model, encoder=encoder)
            return self._generator

    def split(self, prompt: str, seconds: float | None = None) -> list[SubActionPlan]:
        """The prompt's sub-actions with proposed durations and coverage warnings, as Generate
        lays them out over ``seconds`` (counts kept, a still body after counted steps); raises
        :class:`Pgt2mError` for an empty or too long prompt (before the model loads)."""
        split_prompt(prompt)
        return self.generator().plan(prompt, seconds)

    def candidates(self, text: str, seed: int, sub_index: int, draw: int, cluster: int) -> list[Guide]:
        """Guide poses to offer for one sub-action: ``CANDIDATES_PER_CLUSTER`` from its
        ``cluster``-th nearest cluster. ``draw`` counts "another pose" presses: each gives a
        new, reproducible sample."""
        gen = self.generator()
        rng = np.random.default_rng([seed, sub_index, draw, cluster])
        groups = gen.candidates(text, rng, top_clusters=cluster + 1, per_cluster=CANDIDATES_PER_CLUSTER)
        return groups[min(cluster, len(groups) - 1)]

    def guide(self, pose_id: int) -> Guide:
        """The guide pose with this id (memory or user overlay)."""
        return self.generator().retriever.guide(pose_id)

    def add_user_pose(self, text: str, rotations: np.ndarray, source: str) -> int:
        """File an armature pose ``(22, 4)`` under ``text`` in the user overlay; returns its pose id.

        The retriever is reopened so the new pose can be picked and retrieved at once.
        """
        gen = self.generator()
        emb = gen.embed([text])[0]
        index = add_user_pose(user_poses_path(), text, emb, encode_pose(rotations), source, gen.encoder.encoder_id)
        with self._lock:
            gen.retriever = open_retriever()
        return len(gen.retriever.memory.poses) + index


@dataclass
class JobOutcome:
    """How a finished job ended: exactly one of ``result`` / ``error`` / ``cancelled``."""

    result: Any = None
    error: str | None = None
    cancelled: bool = False
    seconds: float = 0.0


class Job:
    """Engine work run in a worker thread (:meth:`start`) or the caller's (:meth:`run`), so that
    Blender's main thread never waits on it: loading the engine, splitting, generating.

    Subclasses define :meth:`work` and ``label``; the main thread polls :attr:`done` and applies
    :attr:`outcome` to Blender data itself.
    """

    label = "Working"  # the progress bar's text
    noun = "job"  # what reports call it

    def __init__(self, session: Session, scene_name: str = "") -> None:
        self.session = session
        self.scene_name = scene_name  # whose panel shows it: the add-on writes the status there
        self.steps_done = 0
        self.total_steps = 1
        self.cancel_requested = False
        self.outcome: JobOutcome | None = None
        self._thread: threading.Thread | None = None
        self._loads = not session.loaded  # this job loads the engine before its own work
        self._load_stage, self._loaded = "", 0.0

    def work(self) -> Any:
        raise NotImplementedError

    def generator(self) -> Generator:
        """The session's generator, loading it (with progress) if this job is the first."""
        gen = self.session.generator(on_stage=self._on_stage)
        self._loaded = 1.0
        return gen

    def _on_stage(self, name: str, share_done: float) -> None:
        self._load_stage, self._loaded = name, share_done

    @property
    def progress(self) -> float:
        """0..1: loading the engine (when this job does) fills the first ``LOAD_SHARE``."""
        work = min(1.0, self.steps_done / max(1, self.total_steps))
        return LOAD_SHARE * self._loaded + (1 - LOAD_SHARE) * work if self._loads else work

    @property
    def text(self) -> str:
        """The progress bar's words: the loading stage while loading, else the label."""
        if self._loads and self._loaded < 1.0:
            return f"Loading {self._load_stage}" if self._load_stage else "Loading"
        return self.label

    @property
    def done(self) -> bool:
        return self.outcome is not None

    def cancel(self) -> None:
        """Ask the worker to stop at its next step (the result is discarded)."""
        self.cancel_requested = True

    def run(self) -> JobOutcome:
        """Do the work now; errors become an outcome with a one-line message, never an exception."""
        t0 = time.perf_counter()
        try:
            outcome = JobOutcome(result=self.work())
        except GenerationCancelled:
            outcome = JobOutcome(cancelled=True)
        except Exception as exc:  # noqa: BLE001
            # Everything is reported: an exception escaping a worker thread would vanish and
            # leave the panel waiting forever. Engine errors (Pgt2mError) carry a user message.
            text = str(exc).splitlines()[0] if str(exc) else ""
            outcome = JobOutcome(error=text if isinstance(exc, Pgt2mError) and text else f"{exc.__class__.__name__}: {text}")
        outcome.seconds = time.perf_counter() - t0
        self.outcome = outcome
        return outcome

    def start(self) -> None:
        """Run in a daemon thread, so quitting Blender never waits for it."""
        self._thread = threading.Thread(target=self.run, name=f"pgt2m-{self.label.lower()}", daemon=True)
        self._thread.start()


class GenerationJob(Job):
    """One generation; its result is a :class:`Result`."""

    label = "Generating"
    noun = "generation"

    def __init__(self, session: Session, prompt: str, settings: Settings, scene_name: str = "",
                 constraints: Constraints | None = None, regenerate: tuple[Result, int] | None = None,
                 timeline: Timeline | None = None) -> None:
        super().__init__(session, scene_name)
        self.prompt = prompt
        self.settings = settings
        self.constraints = constraints
        self.timeline = timeline  # the panel's own start and duration per sub-action, else the prompt's layout
        self.regenerate = regenerate  # (the result, which sub-action): vary one part, keep the rest
        self.total_steps = settings.steps

    def _on_step(self, done: int, total: int) -> bool:
        """The engine's progress hook: counts the denoising steps, False once Cancel is pressed."""
        self.steps_done, self.total_steps = done, total
        return not self.cancel_requested

    def work(self) -> Result:
        self.session.use_base(self.settings.base)
        gen = self.generator()
        if self.regenerate is not None:
            return gen.regenerate(*self.regenerate, self.settings, on_step=self._on_step)
        if self.timeline is not None:
            result = gen.generate_timeline(self.timeline, self.settings, self.constraints, on_step=self._on_step)
            result.clip.text = self.prompt
            return result
        return gen.generate(self.prompt, self.settings, self.constraints, on_step=self._on_step)


@dataclass
class Candidates:
    """Guide poses offered for one sub-action, with their thumbnails' pixels (drawn off the main
    thread; the main thread only hands them to Blender)."""

    index: int
    guides: list[Guide]
    pixels: list[np.ndarray]


@dataclass
class SplitResult:
    """``plans``: the sub-actions (None when only candidates were refreshed); ``picks``: picked
    pose ids with their guides and thumbnail pixels."""

    plans: list[SubActionPlan] | None
    candidates: list[Candidates]
    picks: list[tuple[int, Guide, np.ndarray]]


class SplitJob(Job):
    """Split a prompt and fetch each sub-action's candidate poses (``prompt`` given), or refresh
    the candidates of some sub-actions (``requests``: (index, text, draw, cluster) each) and draw
    picked poses (``picks``). The first one loads the engine, which takes seconds."""

    label = "Fetching poses"
    noun = "split"

    def __init__(self, session: Session, seed: int, prompt: str | None = None,
                 requests: list[tuple[int, str, int, int]] | None = None, picks: list[int] | None = None,
                 scene_name: str = "", seconds: float | None = None) -> None:
        super().__init__(session, scene_name)
        self.seed, self.prompt, self.requests, self.picks = seed, prompt, requests or [], picks or []
        self.seconds = seconds

    def work(self) -> SplitResult:
        self.generator()
        plans = self.session.split(self.prompt, self.seconds) if self.prompt is not None else None
        requests = [(i, p.text, 0, 0) for i, p in enumerate(plans)] if plans is not None else self.requests
        self.total_steps = len(requests)
        out = []
        for i, text, draw, cluster in requests:
            guides = self.session.candidates(text, self.seed, i, draw, cluster)
            out.append(Candidates(i, guides, [thumbnail_pixels(g.pose) for g in guides]))
            self.steps_done += 1
        picks = [(p, g, thumbnail_pixels(g.pose)) for p in self.picks for g in [self.session.guide(p)]]
        return SplitResult(plans, out, picks)


# One session per Blender process; at most one generation at a time (the panel shows its progress).
SESSION = Session()
current_job: Job | None = None
