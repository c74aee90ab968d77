"""``pgt2m eval table``: the Guo et al. protocol over rows of models and settings.

Each repeat draws one caption per test sample (the same draw for every row, so rows are paired),
generates a motion of the sample's length per caption, embeds texts and motions with the
evaluator and computes the metrics: Guo et al.'s (R-precision in batches of 32, FID, MM-Dist,
Diversity, MultiModality) and what batches of 32 cannot see: R-precision against every distinct
test caption, style accuracy (:mod:`.style`), the four physical measures (:mod:`.physics`) and
the real KIT-ML sentences of :mod:`.realism`. Each row's generated embeddings and joint
positions are cached per (row, repeat, evaluator), so an interrupted table resumes, rows can be
added later and a change to the report or to a measure regenerates nothing.
"""

from __future__ import annotations

import functools
import json
import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ..motion.clip import GENERATED_FPS
from ..assets import assets_dir, sha256_file
from ..corpus.paths import cache_dir
from ..errors import Pgt2mError
from .. import defaults
from ..generate import SAMPLING_REVISION, Settings
from ..onnx_model import model_files
from . import metrics
from .evaluator import Evaluator
from .physics import physics_report
from .style import STYLES, StyleHead, caption_names_style, sample_style

MM_TEXTS, MM_REPEATS = 32, 10  # Guo et al.: 100 texts x 30 motions; fewer here for the CPU budget
SPLIT_ROWS = ("ground_truth", "ours", "baseline_no_pose", "ours_1000")  # also scored on single- / multi-action samples
# bumped when what a cache file holds or how the table draws captions changes (2: joint
# positions kept for the physical measures; captions with more sub-actions than the model's
# guide slots are not drawn)
TABLE_REVISION = 2
SENTENCE_SEEDS = 3  # as pgt2m eval realism
PHYSICS_KEYS = ("skating", "pop_p999", "pop_max", "frame0_over_3cm", "floating_over_0_6s")


@dataclass(frozen=True)
class Row:
    name: str
    label: str
    model: str = ""  # exported model folder; "" = the shipped model
    steps: int = defaults.STEPS
    split_text: bool = True
    random_selection: bool = True
    memory: str = ""  # pose memory file; "" = the model folder's, or the shipped one
    real: bool = False


def _models() -> Path:
    return Path(os.environ.get("PGT2M_EVAL_MODELS", cache_dir() / "eval" / "models"))


def _model_meta(model: str) -> dict:
    """``model.json`` of a row's model folder (``""``: the shipped model)."""
    path = model_files(Path(model) if model else None)[1] / "model.json"
    if not path.is_file():
        raise Pgt2mError(f"no model.json in {model} (a model folder from pgt2m export-model --out)")
    return json.loads(path.read_text())


def _asset_sha(rel: str) -> str | None:
    """The manifest's sha256 of a shipped asset (None if it has none)."""
    from ..assets import read_manifest

    return read_manifest()["files"].get(rel, {}).get("sha256")


def _shipped_steps() -> int:
    return int(_model_meta("")["steps"])


def default_rows() -> list[Row]:
    m = _models()
    return [
        Row("ground_truth", "Ground truth (test motion)", real=True),
        Row("ours", f"Ours (shipped, {_shipped_steps():,} steps)"),
        Row("baseline_no_pose", "MDM-style baseline, no pose (1,000 steps)", model=str(m / "no_pose")),
        Row("ours_1000", "Ours (1,000 steps, same budget)", model=str(m / "ours")),
        Row("no_temporal_encoder", "w/o temporal encoder (1,000 steps)", model=str(m / "no_temporal")),
        Row("no_random_selection", "w/o random selection (shipped)", random_selection=False),
        Row("no_text_split", "w/o text splitting (shipped)", split_text=False),
        Row("memory_k32", "pose memory k=32 (shipped)", memory=str(cache_dir() / "eval" / "memory-k32.npz")),
    ] + [Row(f"steps_{n}", f"{n} DDIM steps (shipped)", steps=n) for n in (5, 10, 20, 50) if n != defaults.STEPS]


@dataclass
class TestSet:
    """The corpus test split: raw features ``(T_i, 140)``, caption ids, MiniLM caption embeddings,
    joint positions ``(T_i, 22, 3)`` at 20 fps, style classes, and which captions can be drawn."""

    features: list[np.ndarray]
    captions: list[list[int]]
    texts: list[str]
    caption_emb: np.ndarray
    multi: np.ndarray  # (N,) bool: the sample chains several actions
    positions: list[np.ndarray] | None = None
    styles: list[str | None] | None = None  # the sample's style class (single-action Bandai samples), else None
    drawable: np.ndarray | None = None  # (C,) bool: the caption splits into no more sub-actions than the model's slots
    description: np.ndarray | None = None  # (N,) each sample's description (see descriptions())
    descriptions: list[np.ndarray] | None = None  # caption ids of each description


def descriptions(samples: list[dict], tid: dict[str, int]) -> tuple[np.ndarray, list[np.ndarray]]:
    """Which test samples the same captions describe equally well: samples whose sub-actions have
    the same verb phrases (mirrored ones say the mirrored side) from clips of the same style make
    one description, holding every caption of those samples. Returns each sample's description
    and each description's caption ids."""
    from .style import bandai_style

    keys: dict[str, int] = {}
    own = []
    for s in samples:
        key = json.dumps([[sa["texts"], bandai_style(seg["clip"])] for sa, seg in zip(s["sub_actions"], s["segments"])])
        own.append(keys.setdefault(key, len(keys)))
    members: list[set[int]] = [set() for _ in keys]
    for s, k in zip(samples, own):
        members[k].update(tid[c] for c in s["captions"])
    return np.array(own), [np.array(sorted(m)) for m in members]


def guide_slots() -> int:
    """How many sub-actions the shipped model takes at once (its guide slots)."""
    return int(_model_meta("")["config"]["model"]["guide_slots"])


def drawable_captions(texts: list[str], slots: int) -> np.ndarray:
    """``(C,)`` bool: ``texts`` the splitter cuts into at most ``slots`` sub-actions. A test sample
    lasts at most one model window, so a caption cut into more cannot be generated (the generator
    refuses it); the draw skips those, for every row alike."""
    from ..text.split import split_prompt

    return np.array([len(split_prompt(t)) <= slots for t in texts], bool)


def load_test_set(limit: int | None = None) -> TestSet:
    from ..corpus.build import Corpus
    from ..motion.features import encode
    from tqdm import tqdm
    from ..text.encoder import get_encoder

    corpus = Corpus()
    samples = [s for s in corpus.samples if s["split"] == "test"]
    if limit:
        samples = [samples[i] for i in np.random.default_rng(0).permutation(len(samples))[:limit]]
    texts = sorted({c for s in samples for c in s["captions"]})
    tid = {t: i for i, t in enumerate(texts)}
    clips = [corpus.materialize(s) for s in tqdm(samples, total=len(samples), desc="test motions", disable=None)]
    return TestSet([encode(c) for c in clips], [[tid[c] for c in s["captions"]] for s in samples], texts,
                   get_encoder().encode(texts), np.array([len(s["sub_actions"]) > 1 for s in samples]),
                   [c.positions().astype(np.float32) for c in clips], [sample_style(s) for s in samples],
                   drawable_captions(texts, guide_slots()), *descriptions(samples, tid))


def _caption_draw(test: TestSet, repeat: int) -> np.ndarray:
    """One caption id per sample, among its drawable ones (every caption when none is marked)."""
    rng = np.random.default_rng(1000 + repeat)
    ok = test.drawable if test.drawable is not None else np.ones(len(test.texts), bool)
    out = []
    for i, c in enumerate(test.captions):
        c = [k for k in c if ok[k]]
        if not c:
            raise Pgt2mError(f"test sample {i} has no caption the model can take (each splits into more than its guide slots)")
        out.append(c[int(rng.integers(len(c)))])
    return np.array(out)


def _mm_samples(test: TestSet, repeat: int, texts: int) -> np.ndarray:
    return np.random.default_rng(2000 + repeat).choice(len(test.features), min(texts, len(test.features)), replace=False)


def _row_memory(row: Row) -> Path | None:
    """The pose memory a row retrieves from: its own, else its model folder's (the one that model
    was trained with), else None for the shipped one. Every row lays prompts out and turns with
    the shipped action statistics."""
    from ..memory.default import MEMORY_ASSET

    if row.memory:
        return Path(row.memory)
    if not row.model:
        return None
    root = model_files(Path(row.model))[0]
    return root / MEMORY_ASSET if root != assets_dir() and (root / MEMORY_ASSET).is_file() else None


@functools.lru_cache(maxsize=1)  # the repeats of a row share one loaded model
def _generator(row: Row, threads: int = 2):
    from ..generate import Generator, MotionModel
    from ..memory.retrieve import Retriever
    from ..memory.store import load_memory

    model = MotionModel(Path(row.model) if row.model else None, threads=threads)
    memory = _row_memory(row)
    return Generator(model=model, retriever=Retriever(load_memory(memory)) if memory else None)


def _seconds(features: np.ndarray) -> float:
    return float(np.clip(len(features) / GENERATED_FPS, defaults.MIN_SECONDS, defaults.MAX_SECONDS))


def _settings(row: Row, seconds: float, seed: int) -> Settings:
    return Settings(seconds=seconds, seed=seed, steps=row.steps, split_text=row.split_text, random_selection=row.random_selection)


def _row_key(row: Row) -> dict:
    """What a row's generated motion depends on: the row, the model it names, its memory, the
    action statistics, every engine default it generates with and the sampling and table
    revisions; a newly exported model or a changed default must not reuse old motions."""
    from ..memory.action_stats import STATS_ASSET
    from ..memory.default import MEMORY_ASSET

    meta = _model_meta(row.model)
    return asdict(replace(row, name="", label="")) | {
        "generation": _settings(row, defaults.SECONDS, 0).provenance(), "model_id": meta["id"], "model_steps": meta["steps"],
        "memory_sha256": sha256_file(memory) if (memory := _row_memory(row)) else _asset_sha(MEMORY_ASSET),
        "action_stats_sha256": _asset_sha(STATS_ASSET), "sampling_revision": SAMPLING_REVISION,
        "table_revision": TABLE_REVISION}


def _digest(items: list) -> str:
    import hashlib

    return hashlib.sha1(json.dumps(items).encode()).hexdigest()


def _pack(positions: list[np.ndarray]) -> dict[str, np.ndarray]:
    """Joint positions of several motions as one float32 array and their frame counts."""
    return {"joints": np.concatenate(positions).astype(np.float32), "frames": np.array([len(p) for p in positions])}


def _unpack(joints: np.ndarray, frames: np.ndarray) -> list[np.ndarray]:
    return np.split(joints, np.cumsum(frames)[:-1])


def _read_cache(path: Path, key: dict) -> dict | None:
    if not path.is_file():
        return None
    with np.load(path) as z:
        if json.loads(str(z["settings"])) != key:
            return None
        return {k: z[k] for k in z.files if k != "settings"}


def _write_cache(path: Path, key: dict, arrays: dict) -> None:
    from ..atomic import atomic_path

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, suffix=".npz") as tmp, open(tmp, "wb") as fh:
        np.savez(fh, settings=np.array(json.dumps(key)), **arrays)


def generated_embeddings(row: Row, test: TestSet, evaluator: Evaluator, repeat: int, cache: Path,
                         mm: tuple[int, int] = (MM_TEXTS, MM_REPEATS), log=print, threads: int = 2) -> dict:
    """One row and repeat: motion embeddings ``(N, E)``, MultiModality groups ``(mm[0], mm[1], E)``
    (``mm[1]`` motions for each of ``mm[0]`` captions), each motion's joint positions
    ``[(F_i, 22, 3)]`` at 20 fps (``positions``) and the seconds it took. The cache file also
    records every caption, length and seed it generated, so another test set or draw misses it."""
    caps = _caption_draw(test, repeat)
    mm_idx = _mm_samples(test, repeat, mm[0])
    asked = [[test.texts[caps[i]], _seconds(test.features[i]), 100_000 * repeat + i] for i in range(len(caps))]
    asked += [[test.texts[caps[i]], _seconds(test.features[i]), 7_000_000 + 1000 * repeat + k] for i in mm_idx for k in range(mm[1])]
    key = _row_key(row) | {"asked_sha1": _digest(asked), "mm": list(mm)}
    path = cache / f"{row.name}-r{repeat}-n{len(test.features)}-mm{mm[0]}x{mm[1]}-{evaluator.sha[:10]}.npz"
    if (hit := _read_cache(path, key)) is not None:
        return {"motion": hit["motion"], "mm": hit["mm"], "seconds": float(hit["seconds"]),
                "positions": _unpack(hit["joints"], hit["frames"])}
    gen = _generator(row, threads)
    t0 = time.monotonic()

    def run(text: str, seconds: float, seed: int):
        clip = gen.generate(text, _settings(row, seconds, seed)).clip
        assert clip.fps == GENERATED_FPS  # the physical measures read 20 fps
        return clip

    clips = []
    for i, job in enumerate(asked[: len(caps)]):
        clips.append(run(*job))
        if (i + 1) % 100 == 0:
            log(f"  {row.name} r{repeat}: {i + 1}/{len(caps)} ({time.monotonic() - t0:.0f} s)")
    motion = evaluator.embed_clips(clips)
    rest = asked[len(caps):]
    groups = np.stack([evaluator.embed_clips([run(*job) for job in rest[g * mm[1] : (g + 1) * mm[1]]]) for g in range(len(mm_idx))])
    seconds = time.monotonic() - t0
    joints = _pack([c.positions() for c in clips])
    _write_cache(path, key, {"motion": motion, "mm": groups, "seconds": np.array(seconds)} | joints)
    return {"motion": motion, "mm": groups, "seconds": seconds, "positions": _unpack(joints["joints"], joints["frames"])}


def sentence_motions(row: Row, cache: Path, seeds: int = SENTENCE_SEEDS, threads: int = 2) -> list[list[np.ndarray]]:
    """Joint positions of every real KIT-ML sentence (:func:`realism.real_sentences`), generated
    as ``pgt2m eval realism`` does (5 s, seeds ``0..seeds-1``) with the row's model and settings:
    ``[sentence][seed] -> (F, 22, 3)``; cached like :func:`generated_embeddings`."""
    from .realism import SECONDS, real_sentences

    texts = [s["text"] for s in real_sentences()]
    key = _row_key(row) | {"sentences_sha1": _digest(texts), "seconds": SECONDS, "seeds": seeds}
    path = cache / f"{row.name}-sentences-s{seeds}.npz"
    if (hit := _read_cache(path, key)) is None:
        gen = _generator(row, threads)
        hit = _pack([gen.generate(t, _settings(row, SECONDS, s)).clip.positions() for t in texts for s in range(seeds)])
        _write_cache(path, key, hit)
    flat = _unpack(hit["joints"], hit["frames"])
    return [flat[i * seeds : (i + 1) * seeds] for i in range(len(texts))]


def sentence_results(motions: list[list[np.ndarray]]) -> list[dict]:
    """Each real sentence with how many seeds do what it asks (``passed`` of ``of``), by
    :func:`realism.real_sentence_passes`."""
    from .realism import real_sentence_passes, real_sentences

    return [item | {"passed": sum(real_sentence_passes(item["check"], item["value"], p) for p in seeds), "of": len(seeds)}
            for item, seeds in zip(real_sentences(), motions)]


@dataclass
class Targets:
    """What one repeat's motions are scored against beyond their paired texts: every distinct
    test caption ``all_text (C, E)``, each motion's drawn caption ``own (N,)``, the descriptions
    (``groups``, caption ids each) and each motion's ``group (N,)``, and ``styles (N,)`` the style
    index each motion's caption names (-1: none)."""

    all_text: np.ndarray
    own: np.ndarray
    groups: list[np.ndarray]
    group: np.ndarray
    styles: np.ndarray

    def subset(self, keep: np.ndarray) -> "Targets":
        return replace(self, own=self.own[keep], group=self.group[keep], styles=self.styles[keep])


def score(text: np.ndarray, motion: np.ndarray, real: np.ndarray, mm: np.ndarray | None, repeat: int,
          targets: Targets | None = None, head: StyleHead | None = None, positions: list[np.ndarray] | None = None) -> dict:
    """The metrics of one repeat; ``text, motion (N, E)`` paired, ``real (N, E)`` test motion;
    with ``targets``, R-precision against all captions and descriptions (and style accuracy by
    ``head``); with ``positions`` (the motions' joints at 20 fps) the physical measures."""
    rng = np.random.default_rng(3000 + repeat)
    out = {
        "r_precision": metrics.r_precision(text, motion, rng).tolist(),
        "fid": metrics.fid(real, motion),
        "mm_dist": metrics.mm_dist(text, motion),
        "diversity": metrics.diversity(motion, rng),
        "multimodality": None if mm is None else metrics.multimodality(mm, rng),
        "r_precision_all": None, "r_precision_described": None, "style_accuracy": None, "style_samples": 0,
    }
    if targets is not None:
        out["r_precision_all"] = metrics.r_precision_all(targets.all_text, motion, targets.own).tolist()
        out["r_precision_described"] = metrics.r_precision_all(targets.all_text, motion, targets.group, targets.groups).tolist()
        if head is not None and (named := targets.styles >= 0).any():
            out["style_accuracy"] = float((head.predict(motion[named]) == targets.styles[named]).mean())
            out["style_samples"] = int(named.sum())
    phys = asdict(physics_report([(p, GENERATED_FPS) for p in positions])) if positions else {}
    return out | {k: phys.get(k) for k in PHYSICS_KEYS}


SUMMARY_KEYS = ("r_precision", "fid", "mm_dist", "diversity", "multimodality", "r_precision_all", "r_precision_described",
                "style_accuracy", *PHYSICS_KEYS)


def summarise(name: str, label: str, runs: list[dict], seconds: float | None = None, n: int = 0) -> dict:
    """Mean and 95 % CI over repeats, in the results.json layout (a metric no run has is None)."""
    row = {"name": name, "label": label, "repeats": len(runs), "samples": n}
    ci = {}
    for key in SUMMARY_KEYS:
        vals = [r.get(key) for r in runs]
        if any(v is None for v in vals):
            row[key], ci[key] = None, None
            continue
        mean, half = np.mean(vals, axis=0), metrics.ci95(vals)
        row[key] = mean.tolist() if np.ndim(mean) else float(mean)
        ci[key] = half.tolist() if np.ndim(half) else float(half)
    row["ci95"] = ci
    if runs and "style_samples" in runs[0]:
        row["style_samples"] = float(np.mean([r["style_samples"] for r in runs]))
    if seconds is not None:
        row["generation_seconds"] = seconds
    return row


def named_styles(test: TestSet, caps: np.ndarray) -> np.ndarray:
    """``(N,)`` the style index of each sample whose drawn caption ``caps`` names its clip's
    style (:func:`style.caption_names_style`), -1 elsewhere."""
    styles = test.styles or [None] * len(caps)
    return np.array([STYLES.index(st) if st and caption_names_style(test.texts[c], st) else -1 for st, c in zip(styles, caps)])


def build_table(rows: list[Row], repeats: int, limit: int | None = None, mm: tuple[int, int] = (MM_TEXTS, MM_REPEATS),
                cache: Path | None = None, log=print, threads: int = 2, sentence_seeds: int = SENTENCE_SEEDS) -> list[dict]:
    from .realism import sentence_passed

    for row in rows:  # a missing model folder or memory fails now, not after an hour of other rows
        if not row.real:
            _row_key(row)
    evaluator = Evaluator(threads=threads)
    head = StyleHead.load(evaluator_sha=evaluator.sha)
    test = load_test_set(limit)
    cache = cache or cache_dir() / "eval" / "embeddings"
    real = evaluator.embed_features(test.features)
    caps = [_caption_draw(test, r) for r in range(repeats)]
    texts = [evaluator.embed_texts(test.caption_emb[c]) for c in caps]
    all_text = evaluator.embed_texts(test.caption_emb)
    targets = [Targets(all_text, c, test.descriptions, test.description, named_styles(test, c)) for c in caps]
    subsets = {"": np.ones(len(test.features), bool), "_single": ~test.multi, "_multi": test.multi}
    out = []
    for row in rows:
        t0 = time.monotonic()
        if row.real:
            gens = [{"motion": real, "mm": None, "seconds": 0.0, "positions": test.positions} for _ in range(repeats)]
        else:
            gens = [generated_embeddings(row, test, evaluator, r, cache, mm, log, threads) for r in range(repeats)]
        for suffix, keep in subsets.items():
            if suffix and row.name not in SPLIT_ROWS:
                continue
            runs = [score(texts[r][keep], g["motion"][keep], real[keep], g["mm"] if not suffix else None, r,
                          targets[r].subset(keep), head, [p for p, k in zip(g["positions"], keep) if k])
                    for r, g in enumerate(gens)]
            label = row.label + {"": "", "_single": ", single-action", "_multi": ", multi-action"}[suffix]
            seconds = None if suffix else float(np.mean([g["seconds"] for g in gens]))
            out.append(summarise(row.name + suffix, label, runs, seconds, int(keep.sum())))
            if not suffix:
                main = out[-1]
        if not row.real and sentence_seeds:
            main["real_sentences"] = sentence_results(sentence_motions(row, cache, sentence_seeds, threads))
            main["real_sentences_passed"] = sum(sentence_passed(s) for s in main["real_sentences"])
        log(f"{row.name}: R-precision {np.round(main['r_precision'], 3).tolist()}, against all captions "
            f"{np.round(main['r_precision_all'], 3).tolist()}, descriptions {np.round(main['r_precision_described'], 3).tolist()}, FID {main['fid']:.3f}, style {main['style_accuracy']}, "
            f"skating {main['skating']:.3f}, pops p99.9 {main['pop_p999']:.2f} ({time.monotonic() - t0:.0f} s)")
    return out
