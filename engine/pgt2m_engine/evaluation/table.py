"""``pgt2m eval table``: the Guo et al. protocol over rows of models and settings.

Each repeat draws one caption per test sample (the same draw for every row, so rows are paired),
generates a motion of the sample's length per caption, embeds texts and motions with the
evaluator and computes the metrics. Generated embeddings are cached per (row, repeat, evaluator),
so an interrupted table resumes and rows can be added later.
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

MM_TEXTS, MM_REPEATS = 32, 10  # Guo et al.: 100 texts x 30 motions; fewer here for the CPU budget
SPLIT_ROWS = ("ground_truth", "ours", "baseline_no_pose", "ours_1000")  # also scored on single- / multi-action samples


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
    """The corpus test split: raw features ``(T_i, 140)``, caption ids, MiniLM caption embeddings."""

    features: list[np.ndarray]
    captions: list[list[int]]
    texts: list[str]
    caption_emb: np.ndarray
    multi: np.ndarray  # (N,) bool: the sample chains several actions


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
    feats = [encode(corpus.materialize(s)) for s in tqdm(samples, total=len(samples), desc="test motions", disable=None)]
    return TestSet(feats, [[tid[c] for c in s["captions"]] for s in samples], texts, get_encoder().encode(texts),
                   np.array([len(s["sub_actions"]) > 1 for s in samples]))


def _caption_draw(test: TestSet, repeat: int) -> np.ndarray:
    rng = np.random.default_rng(1000 + repeat)
    return np.array([c[int(rng.integers(len(c)))] for c in test.captions])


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


def generated_embeddings(row: Row, test: TestSet, evaluator: Evaluator, repeat: int, cache: Path,
                         mm: tuple[int, int] = (MM_TEXTS, MM_REPEATS), log=print, threads: int = 2) -> dict:
    """Motion embeddings ``(N, E)`` of one row and repeat, MultiModality groups ``(mm[0], mm[1], E)``
    (``mm[1]`` motions for each of ``mm[0]`` captions), and the seconds it took."""
    key = f"{row.name}-r{repeat}-n{len(test.features)}-mm{mm[0]}x{mm[1]}-{evaluator.sha[:10]}.npz"
    path = cache / key
    # the row, the model it names and every engine default it generates with: a newly exported
    # model or a changed default must not reuse old motions
    from ..memory.action_stats import STATS_ASSET
    from ..memory.default import MEMORY_ASSET

    meta = _model_meta(row.model)
    settings = asdict(replace(row, name="", label="")) | {
        "generation": _settings(row, defaults.SECONDS, 0).provenance(), "model_id": meta["id"], "model_steps": meta["steps"],
        "memory_sha256": sha256_file(memory) if (memory := _row_memory(row)) else _asset_sha(MEMORY_ASSET),
        "action_stats_sha256": _asset_sha(STATS_ASSET), "sampling_revision": SAMPLING_REVISION}
    if path.is_file():
        with np.load(path) as z:
            if json.loads(str(z["settings"])) == settings:
                return {"motion": z["motion"], "mm": z["mm"], "seconds": float(z["seconds"])}
    gen = _generator(row, threads)
    caps = _caption_draw(test, repeat)
    t0 = time.monotonic()

    def run(i: int, seed: int):
        return gen.generate(test.texts[caps[i]], _settings(row, _seconds(test.features[i]), seed)).clip

    clips = []
    for i in range(len(test.features)):
        clips.append(run(i, 100_000 * repeat + i))
        if (i + 1) % 100 == 0:
            log(f"  {row.name} r{repeat}: {i + 1}/{len(test.features)} ({time.monotonic() - t0:.0f} s)")
    motion = evaluator.embed_clips(clips)
    groups = np.stack([evaluator.embed_clips([run(int(i), 7_000_000 + 1000 * repeat + k) for k in range(mm[1])])
                       for i in _mm_samples(test, repeat, mm[0])])
    seconds = time.monotonic() - t0
    cache.mkdir(parents=True, exist_ok=True)
    from ..atomic import atomic_path

    with atomic_path(path, suffix=".npz") as tmp, open(tmp, "wb") as fh:
        np.savez(fh, motion=motion, mm=groups, seconds=seconds, settings=np.array(json.dumps(settings)))
    return {"motion": motion, "mm": groups, "seconds": seconds}


def score(text: np.ndarray, motion: np.ndarray, real: np.ndarray, mm: np.ndarray | None, repeat: int) -> dict:
    """The metrics of one repeat; ``text, motion (N, E)`` paired, ``real (N, E)`` test motion."""
    rng = np.random.default_rng(3000 + repeat)
    return {
        "r_precision": metrics.r_precision(text, motion, rng).tolist(),
        "fid": metrics.fid(real, motion),
        "mm_dist": metrics.mm_dist(text, motion),
        "diversity": metrics.diversity(motion, rng),
        "multimodality": None if mm is None else metrics.multimodality(mm, rng),
    }


def summarise(name: str, label: str, runs: list[dict], seconds: float | None = None, n: int = 0) -> dict:
    """Mean and 95 % CI over repeats, in the results.json layout."""
    row = {"name": name, "label": label, "repeats": len(runs), "samples": n}
    ci = {}
    for key in ("r_precision", "fid", "mm_dist", "diversity", "multimodality"):
        vals = [r[key] for r in runs]
        if vals[0] is None:
            row[key], ci[key] = None, None
            continue
        mean, half = np.mean(vals, axis=0), metrics.ci95(vals)
        row[key] = mean.tolist() if np.ndim(mean) else float(mean)
        ci[key] = half.tolist() if np.ndim(half) else float(half)
    row["ci95"] = ci
    if seconds is not None:
        row["generation_seconds"] = seconds
    return row


def build_table(rows: list[Row], repeats: int, limit: int | None = None, mm: tuple[int, int] = (MM_TEXTS, MM_REPEATS),
                cache: Path | None = None, log=print, threads: int = 2) -> list[dict]:
    evaluator = Evaluator(threads=threads)
    test = load_test_set(limit)
    cache = cache or cache_dir() / "eval" / "embeddings"
    real = evaluator.embed_features(test.features)
    texts = [evaluator.embed_texts(test.caption_emb[_caption_draw(test, r)]) for r in range(repeats)]
    subsets = {"": np.ones(len(test.features), bool), "_single": ~test.multi, "_multi": test.multi}
    out = []
    for row in rows:
        t0 = time.monotonic()
        if row.real:
            gens = [{"motion": real, "mm": None, "seconds": 0.0} for _ in range(repeats)]
        else:
            gens = [generated_embeddings(row, test, evaluator, r, cache, mm, log, threads) for r in range(repeats)]
        for suffix, keep in subsets.items():
            if suffix and row.name not in SPLIT_ROWS:
                continue
            runs = [score(texts[r][keep], g["motion"][keep], real[keep], g["mm"] if not suffix else None, r)
                    for r, g in enumerate(gens)]
            label = row.label + {"": "", "_single": ", single-action", "_multi": ", multi-action"}[suffix]
            seconds = None if suffix else float(np.mean([g["seconds"] for g in gens]))
            out.append(summarise(row.name + suffix, label, runs, seconds, int(keep.sum())))
            if not suffix:
                main = out[-1]
        log(f"{row.name}: R-precision {np.round(main['r_precision'], 3).tolist()}, FID {main['fid']:.3f}, "
            f"MM-Dist {main['mm_dist']:.3f}, diversity {main['diversity']:.3f} ({time.monotonic() - t0:.0f} s)")
    return out
