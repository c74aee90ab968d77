"""``pgt2m generate``: text to motion, one prompt or a file of prompts (clips: docs/clip-format.md)."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from .. import defaults
from ..atomic import atomic_outputs
from ..motion.clip import GENERATED_FPS
from ..errors import Pgt2mError
from ..control.constraints import Constraints, load_path
from ..generate import Settings
from ..settings import BASE_GUIDANCE, BASE_STEPS, BASES, DEFAULT_BASE, check_base
from ..wording import describe_turn
from ..control.keys import load_keys, start_pose
from ..limits import MAX_SECONDS, shown
from ..render.preview import PREVIEW_SUFFIXES
from ..sampling import SAMPLERS
from ..control.timeline import load_timeline, to_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("generate", help="generate motion from a text prompt",
                       description="Generate a motion clip from a prompt with the shipped model. Single form: "
                       "PROMPT --out FILE.npz; batch form: --prompts FILE.txt|FILE.jsonl --out-dir DIR (DIR/0000.npz, ... for the "
                       "file's non-empty lines, in order; docs/training.md, 'Batch generation').")
    p.add_argument("prompt", nargs="?", help="what the character does, e.g. 'a person walks forward, then waves'")
    p.add_argument("--prompts", type=Path, help="batch form: a text file, one prompt per line, or JSON Lines (.jsonl), one "
                   "{\"prompt\", \"seconds\", \"seed\", \"variations\", \"fps\"} object per line; - for standard input")
    p.add_argument("--out", type=Path, help="output clip .npz (single form)")
    p.add_argument("--out-dir", type=Path, help="output folder (batch form)")
    p.add_argument("--bvh", type=Path, nargs="?", const=True, help="also write this BVH (single form); batch form: "
                   "a bare --bvh writes DIR/NNNN.bvh beside each clip")
    p.add_argument("--preview", type=Path, nargs="?", const=True, help="also write a preview: a contact sheet .png "
                   "or an animated .gif (single form); batch form: a bare --preview writes DIR/NNNN.png")
    p.add_argument("--seconds", type=float, default=None,
                   help=f"length, {defaults.MIN_SECONDS:g}..{defaults.MAX_SECONDS:g} s (default {defaults.SECONDS:g}; "
                   "a --timeline has its own)")
    p.add_argument("--timeline", type=Path, metavar="FILE.json", help="generate this timeline of sub-actions (texts, start/end "
                   "seconds, optional guide pose ids; docs/timeline.md) instead of a prompt")
    p.add_argument("--start-pose", metavar="CLIP.npz[:FRAME]", help="start from this pose (default the clip's last frame): "
                   "the new motion continues that clip, at the velocity it arrives with, without a pop")
    p.add_argument("--keys", type=Path, metavar="FILE.npz", help="keyed poses and/or root positions the motion passes through "
                   "at their times (in-betweening; docs/timeline.md)")
    p.add_argument("--path", type=Path, metavar="FILE.json", help="ground path the root follows: {\"points\": [[x, y], ...], "
                   "\"times\": [...]} (times optional: without them the text decides the speed)")
    p.add_argument("--loop", action="store_true", help="a cycle: the last frame runs into the first (one closing frame "
                   "equal to the first is added, for the F-curve Cycles modifier)")
    p.add_argument("--in-place", action="store_true", help="remove the root's ground motion (kept in the clip as root_motion)")
    p.add_argument("--fps", type=float, default=GENERATED_FPS, help="frame rate of the written clip and BVH: "
                   f"{', '.join(f'{f:g}' for f in defaults.FPS_CHOICES)} (default {GENERATED_FPS:g})")
    p.add_argument("--seed", type=int, default=0, help="random seed: the same seed and settings give the same motion (default 0)")
    p.add_argument("--base", default=DEFAULT_BASE, help=f"base model: {' or '.join(BASES)} (default {DEFAULT_BASE}; "
                   "docs/masked.md)")
    p.add_argument("--steps", type=int, help=f"sampling steps (diffusion, default {BASE_STEPS['diffusion']}) or unmasking "
                   f"iterations (masked, default {BASE_STEPS['masked']})")
    p.add_argument("--guidance", type=float, help="classifier-free guidance scale (default "
                   f"{BASE_GUIDANCE['diffusion']:g} diffusion, {BASE_GUIDANCE['masked']:g} masked)")
    p.add_argument("--sampler", default=defaults.SAMPLER, help=f"{', '.join(SAMPLERS)} (default {defaults.SAMPLER})")
    p.add_argument("--durations", metavar="S1,S2,...", help="seconds of each sub-action, in order (scaled to fill --seconds); "
                   "default: how long one performance of each action lasts in the training data")
    p.add_argument("--pose-strength", type=float, default=defaults.POSE_STRENGTH,
                   help=f"0..1: how hard each guide pose is imposed at its frame (default {defaults.POSE_STRENGTH:g}; 0 = the model alone)")
    p.add_argument("--turn-strength", type=float, default=defaults.TURN_STRENGTH,
                   help=f"0..1: how hard each sub-action's net turn is steered to the one its words state or its training texts turn "
                   f"(default {defaults.TURN_STRENGTH:g}; 0 = the model alone)")
    p.add_argument("--seat-height", type=float, default=defaults.SEAT_HEIGHT, metavar="M",
                   help=f"what a sitting body sits on, in metres (default {defaults.SEAT_HEIGHT:g}: a chair; 0: the floor)")
    p.add_argument("--model", type=Path, metavar="DIR", help="a model folder from pgt2m export-model --out DIR "
                   "(your own fine-tuned model) instead of the shipped one")
    p.add_argument("--json", action="store_true", help="print one JSON object per clip written (paths, frames, sub-actions, warnings)")
    p.add_argument("--pick", action="append", default=[], metavar="I:POSE",
                   help="use memory pose POSE as the guide of sub-action I (1-based); repeatable")
    p.add_argument("--no-cleanup", action="store_true", help="skip foot contact cleanup")
    p.add_argument("--skip-existing", action="store_true", help="batch form: keep clips already in --out-dir (a rerun "
                   "after an interruption generates only the missing ones)")
    p.add_argument("--shard", metavar="I/N", help="batch form: only jobs I, I+N, I+2N, ... (task I of N in a job array, "
                   "numbered from 0); names do not depend on it")
    p.add_argument("--threads", type=int, default=2, help="ONNX Runtime threads for the model (default 2; one process per "
                   "core pair is usually fastest for batches)")
    p.set_defaults(func=run)


def _picks(items: list[str]) -> dict[int, int]:
    out = {}
    for item in items:
        try:
            i, pose = (int(x) for x in item.split(":"))
        except ValueError:
            raise Pgt2mError(f"--pick {item!r}: expected I:POSE, e.g. 2:1534") from None
        if i < 1:
            raise Pgt2mError(f"--pick {item!r}: sub-actions are numbered from 1")
        out[i - 1] = pose
    return out


def _durations(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        out = [float(x) for x in text.split(",")]
    except ValueError:
        raise Pgt2mError(f"--durations {text!r}: expected seconds separated by commas, e.g. 2.5,3.5") from None
    bad = next((d for d in out if not -MAX_SECONDS <= d <= MAX_SECONDS), None)  # nan too; the sign: Settings.check
    if bad is not None:
        raise Pgt2mError(f"--durations {text!r}: {bad:g} is not a duration; each is 0..{MAX_SECONDS:g} s")
    return out


def _report(result, paths: dict[str, Path], as_json: bool) -> None:
    """One line (or JSON object) per clip written; warnings go to stderr as well."""
    clip = result.clip
    if as_json:
        print(json.dumps({"written": {k: str(v) for k, v in paths.items()}, "frames": clip.num_frames, "seconds": clip.seconds,
                          "seed": clip.seed, "model": clip.model, "generation": clip.generation,
                          "sub_actions": [{"text": s, "guide": g.text, "pose": g.pose_id, "frames": rec["frames"], "turn": turn}
                                          for s, g, rec, turn in zip(clip.sub_actions, result.guides, clip.guides,
                                                                     clip.generation["turns"])],
                          "timeline": to_json(result.timeline), "warnings": result.warnings}))
    else:
        turns = [f", turns {words}" if (words := describe_turn(t)) else "" for t in clip.generation["turns"]]
        subs = "; ".join(f"{e.text} [{g.text}, {e.start:.1f}-{e.end:.1f} s{turn}]"
                         for e, g, turn in zip(result.timeline.entries, result.guides, turns))
        print(f"wrote {', '.join(map(str, paths.values()))}: {clip.seconds:.1f} s, seed {clip.seed}, {clip.generation['steps']} "
              f"steps; sub-actions: {subs}")
    for w in result.warnings:
        print(f"warning: {w}", file=sys.stderr)


def _write_outputs(result, paths: dict[str, Path]) -> None:
    """The clip and, where named, its BVH and contact sheet."""
    from ..rig.bvh.writer import write_bvh
    from ..motion.clip import save_clip
    from ..render.preview import write_preview

    save_clip(result.clip, paths["clip"])
    if "bvh" in paths:
        write_bvh(result.clip, paths["bvh"])
    if "preview" in paths:
        write_preview(result.clip, paths["preview"])


def _write_all(result, paths: dict[str, Path], as_json: bool) -> None:
    """All of ``paths`` written, or none (an existing file is kept when a later one fails)."""
    with atomic_outputs(paths, {"clip": ".npz"}) as tmp:
        _write_outputs(result, tmp)
    _report(result, paths, as_json)


def _folder_exists(path: Path, what: str) -> None:
    """Checked before the model loads, so a bad output path costs nothing and writes nothing."""
    if not path.parent.resolve().is_dir():
        raise Pgt2mError(f"{what} {path}: folder {path.parent} does not exist")
    if path.is_dir() and what != "--out-dir":
        raise Pgt2mError(f"{what} {path}: is a folder, not a file")


def model_folder(folder: Path | None) -> contextlib.AbstractContextManager:
    """Generate with the model folder ``folder`` (its model, text encoder and pose memory) inside
    the block; None: the shipped model."""
    import os

    from .. import places
    from ..assets import MANIFEST_NAME, MODEL_DIR

    if folder is None:
        return contextlib.nullcontext()
    if not (folder / MANIFEST_NAME).is_file() or not (folder / MODEL_DIR / "model.json").is_file():
        raise Pgt2mError(f"--model {folder}: not a model folder (make one with pgt2m export-model CHECKPOINT --out DIR)")
    if os.environ.get(places.ENV["assets"]):
        raise Pgt2mError(f"--model {folder} and ${places.ENV['assets']} both name the assets: give one")
    return places.using("assets", folder)


def run(args: argparse.Namespace) -> int:
    seconds = defaults.SECONDS if args.seconds is None else args.seconds
    base = check_base(args.base)
    steps = BASE_STEPS[base] if args.steps is None else args.steps
    guidance = BASE_GUIDANCE[base] if args.guidance is None else args.guidance
    settings = Settings(seconds=seconds, seed=args.seed, steps=steps, guidance=guidance,
                        sampler=args.sampler, cleanup=not args.no_cleanup, picks=_picks(args.pick),
                        durations=_durations(args.durations), pose_strength=args.pose_strength,
                        turn_strength=args.turn_strength, loop=args.loop, in_place=args.in_place, fps=args.fps,
                        seat_height=args.seat_height, base=base)
    settings.check()
    with model_folder(args.model):
        return _generate(args, settings)


def _constraints(args: argparse.Namespace) -> Constraints:
    """The keys and path the options name, read and checked before the model loads."""
    keys = load_keys(args.keys) if args.keys else []
    before = None
    if args.start_pose:
        start, before = start_pose(args.start_pose)
        keys = [start] + [k for k in keys if k.frame != 0]
    return Constraints(keys, load_path(str(args.path)) if args.path else None, before)


def _generate(args: argparse.Namespace, settings: Settings) -> int:
    from ..text.split import clean_prompt

    constraints = _constraints(args)
    if args.timeline and (args.prompt or args.prompts):
        raise Pgt2mError("--timeline replaces the prompt: give one of PROMPT, --prompts, --timeline")
    if args.timeline and (args.durations or args.pick):
        raise Pgt2mError("--timeline gives each sub-action its times and pose: --durations and --pick do not apply")
    if args.prompts:
        return _batch(args, settings, constraints)
    if args.bvh is True or args.preview is True or args.shard:
        raise Pgt2mError("a bare --bvh or --preview, and --shard, are for the batch form (--prompts FILE --out-dir DIR)")
    if not (args.prompt or args.timeline) or not args.out:
        raise Pgt2mError("give PROMPT (or --timeline FILE.json) and --out FILE.npz (or --prompts FILE --out-dir DIR)")
    for path, what, suffixes in ((args.out, "--out", (".npz",)), (args.bvh, "--bvh", (".bvh",)),
                                 (args.preview, "--preview", PREVIEW_SUFFIXES)):
        if path is not None and path.suffix.lower() not in suffixes:
            raise Pgt2mError(f"{what} {path}: must end in {' or '.join(suffixes)}")
    for path, what in ((args.out, "--out"), (args.bvh, "--bvh"), (args.preview, "--preview")):
        if path is not None:
            _folder_exists(path, what)
    if args.timeline:
        timeline = load_timeline(args.timeline)  # a bad timeline is reported before the model loads
        if args.seconds is not None and args.seconds != timeline.seconds:
            raise Pgt2mError(f"--seconds {args.seconds:g}: the timeline {shown(args.timeline)} lasts {timeline.seconds:g} s; "
                             "change its \"seconds\" and end times, or leave --seconds out")
        run = lambda: _generator(args).generate_timeline(timeline, settings, constraints)  # noqa: E731
    else:
        clean_prompt(args.prompt)  # a bad prompt is reported before the model loads
        run = lambda: _generator(args).generate(args.prompt, settings, constraints)  # noqa: E731
    paths = {k: v for k, v in (("clip", args.out), ("bvh", args.bvh), ("preview", args.preview)) if v is not None}
    # the temporaries are made first: an output that cannot be created fails before the model runs
    with atomic_outputs(paths, {"clip": ".npz"}) as tmp:
        result = run()
        _write_outputs(result, tmp)
    _report(result, paths, args.json)
    return 0


def _generator(args: argparse.Namespace):
    """The generator, its model on ``--threads`` ONNX Runtime threads."""
    from ..generate import Generator
    from ..onnx_model import open_model

    if args.threads < 1:
        raise Pgt2mError(f"--threads must be 1 or more, got {args.threads}")
    return Generator(open_model(args.base, threads=args.threads))


def _batch(args: argparse.Namespace, settings: Settings, constraints: Constraints) -> int:
    """The batch form (:mod:`pgt2m_engine.batch`): every job checked, then generated in turn."""
    from .. import batch

    if args.prompt or args.out or args.timeline or isinstance(args.bvh, Path) or isinstance(args.preview, Path):
        raise Pgt2mError("batch form takes --prompts FILE --out-dir DIR (no PROMPT, --out, --timeline; "
                         "--bvh and --preview without a file: each clip gets its own beside it)")
    if not args.out_dir:
        raise Pgt2mError("--prompts needs --out-dir DIR")
    index, count = batch.parse_shard(args.shard)
    jobs = batch.shard(batch.read_jobs(str(args.prompts), settings), index, count)  # every line checked first
    _folder_exists(args.out_dir, "--out-dir")
    args.out_dir.mkdir(exist_ok=True)
    gen = _generator(args)

    done = batch.run_jobs(jobs, args.out_dir, lambda job: gen.generate(job.prompt, job.settings, constraints),
                          lambda result, paths: _write_all(result, paths, args.json),
                          bvh=args.bvh is True, preview=args.preview is True, skip_existing=args.skip_existing)
    if done < len(jobs):
        print(json.dumps({"skipped": len(jobs) - done, "of": len(jobs), "out_dir": str(args.out_dir)}) if args.json else
              f"skipped {len(jobs) - done} of {len(jobs)} clips already in {args.out_dir} (--skip-existing)")
    return 0
