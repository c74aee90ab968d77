"""Batch generation: many prompts through one loaded model (``pgt2m generate --prompts FILE``).

The prompts file is plain text (one prompt per line) or JSON Lines (``.jsonl``, or standard
input whose first line is an object), each line ``{"prompt": ..., "seconds": ..., "seed": ...,
"variations": ..., "fps": ...}`` with all but ``prompt`` optional (the command line's values
otherwise). Each line gives ``variations`` jobs. A job's seed is the line's ``seed`` plus the
variation number, or, where the line names none, ``--seed`` plus the job's number in the file:
a prompt repeated on several lines, or in several variations, gets different clips unless a seed
is given twice. Outputs are ``DIR/NNNN.npz`` (``DIR/NNNN-V.npz`` for a line of several
variations), with ``.bvh`` and ``.png`` beside them when asked. ``--shard I/N`` keeps the jobs
whose number is ``I`` modulo ``N`` (a job array's task ``I`` of ``N``): the names are the same
whatever the sharding, and no two shards write one file.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from .errors import Pgt2mError
from .generate import Settings
from .limits import MAX_TEXT_BYTES, read_text
from .text.split import PromptError, clean_prompt

LINE_KEYS = {"prompt": str, "seconds": (int, float), "seed": int, "variations": int, "fps": (int, float)}
MAX_VARIATIONS = 1000


@dataclass(frozen=True)
class Job:
    """One clip to generate: output ``name`` (without suffix), its prompt and settings, and the
    prompts file's ``line`` it came from."""

    name: str
    prompt: str
    settings: Settings
    line: int


def parse_shard(text: str | None) -> tuple[int, int]:
    """``"I/N"`` -> ``(I, N)`` with ``0 <= I < N``; None -> ``(0, 1)`` (every job)."""
    if text is None:
        return 0, 1
    try:
        index, count = (int(x) for x in text.split("/"))
    except ValueError:
        raise Pgt2mError(f"--shard {text!r}: expected I/N, e.g. 0/8 (task 0 of 8)") from None
    if not 0 <= index < count:
        raise Pgt2mError(f"--shard {text}: I must be 0..N-1 (tasks are numbered from 0)")
    return index, count


def is_jsonl(path: str, text: str) -> bool:
    """JSON Lines by name, or (standard input) by a first line that is an object."""
    if path != "-":
        return Path(path).suffix.lower() == ".jsonl"
    return next((line.lstrip() for line in text.split("\n") if line.strip()), "").startswith("{")


def jsonl_lines(path: str, text: str) -> list[tuple[int, dict]]:
    """``(line number, object)`` of each non-empty line, checked against :data:`LINE_KEYS`."""
    out = []
    for number, line in enumerate(text.split("\n"), start=1):
        if not line.strip():
            continue
        where = f"{path}:{number}"
        try:
            entry = json.loads(line)
        except json.JSONDecodeError as exc:
            raise Pgt2mError(f"{where}: not JSON ({exc.msg})") from None
        if not isinstance(entry, dict) or not isinstance(entry.get("prompt"), str):
            raise Pgt2mError(f"{where}: each line is an object with a \"prompt\" string")
        unknown = sorted(set(entry) - set(LINE_KEYS))
        if unknown:
            raise Pgt2mError(f"{where}: unknown keys {unknown} (known: {', '.join(LINE_KEYS)})")
        for key, want in LINE_KEYS.items():
            if key in entry and (not isinstance(entry[key], want) or isinstance(entry[key], bool)):
                raise Pgt2mError(f"{where}: \"{key}\" must be a {'number' if want != int and want != str else want.__name__}")
        if not 1 <= entry.get("variations", 1) <= MAX_VARIATIONS:
            raise Pgt2mError(f"{where}: \"variations\" must be 1..{MAX_VARIATIONS}")
        out.append((number, entry))
    return out


def plain_lines(text: str) -> list[tuple[int, dict]]:
    """A plain prompts file's non-empty lines as ``{"prompt"}`` entries. Only "\\n" ends a line
    (str.splitlines would also split at form feeds and U+2028, turning one prompt into several)."""
    return [(n, {"prompt": line}) for n, line in enumerate(text.split("\n"), start=1) if line.strip()]


def read_jobs(path: str, base: Settings) -> list[Job]:
    """Every job of the prompts file ``path``, each prompt and its settings checked (errors name
    the line) before anything is generated; ``base`` holds the command line's settings."""
    text = read_text(path, MAX_TEXT_BYTES, "prompts file")
    entries = jsonl_lines(path, text) if is_jsonl(path, text) else plain_lines(text)
    if not entries:
        raise PromptError(f"{path}: no prompts in it (one per line)")
    jobs: list[Job] = []
    for index, (number, entry) in enumerate(entries):
        try:
            clean_prompt(entry["prompt"])
        except PromptError as exc:
            raise PromptError(f"{path}:{number}: {exc}") from None
        variations = entry.get("variations", 1)
        for v in range(variations):
            seed = entry["seed"] + v if "seed" in entry else base.seed + len(jobs)
            settings = replace(base, seed=seed, seconds=float(entry.get("seconds", base.seconds)),
                               fps=float(entry.get("fps", base.fps)))
            try:
                settings.check()
            except Pgt2mError as exc:
                raise Pgt2mError(f"{path}:{number}: {exc}") from None
            name = f"{index:04d}" if variations == 1 else f"{index:04d}-{v}"
            jobs.append(Job(name, entry["prompt"], settings, number))
    return jobs


def shard(jobs: list[Job], index: int, count: int) -> list[Job]:
    """The jobs of task ``index`` of ``count``: every ``count``-th, from ``index``."""
    return jobs[index::count]


def job_paths(out_dir: Path, job: Job, bvh: bool, preview: bool) -> dict[str, Path]:
    """What one job writes: its clip, and its BVH and contact sheet where asked."""
    wanted = {"clip": ".npz", "bvh": ".bvh" if bvh else None, "preview": ".png" if preview else None}
    return {kind: out_dir / f"{job.name}{suffix}" for kind, suffix in wanted.items() if suffix}


def run_jobs(jobs: list[Job], out_dir: Path, generate: Callable[[Job], object], write: Callable[[object, dict[str, Path]], None],
             *, bvh: bool = False, preview: bool = False, skip_existing: bool = False) -> int:
    """Generate and write each job in turn; returns how many were generated. ``skip_existing``:
    a job whose outputs are all there is done (a rerun after an interruption)."""
    from .atomic import remove_stale_temporaries

    done = 0
    for job in jobs:
        paths = job_paths(out_dir, job, bvh, preview)
        for path in paths.values():
            remove_stale_temporaries(path)  # left by a run of this job that was killed (no other shard writes it)
        if skip_existing and all(p.is_file() for p in paths.values()):
            continue
        write(generate(job), paths)
        done += 1
    return done
