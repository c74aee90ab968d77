"""``pgt2m eval probes | curve | hml263``: kinematic probes of the shipped model; the training curve;
HumanML3D feature vectors of clips (for the Guo et al. 2022 evaluator)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def register(sub: argparse._SubParsersAction) -> None:
    ev = sub.add_parser("eval", help="evaluate the model", description="Evaluation commands.")
    esub = ev.add_subparsers(dest="eval_command", metavar="SUBCOMMAND")
    esub.required = True
    p = esub.add_parser("probes", help="kinematic checks: does the motion do what the prompt says?",
                        description="Generate probe prompts over the corpus's actions with several seeds and check "
                        "kinematics (walking moves forward, raised hand above head, kick height, turning, bowing, style "
                        "speed, two actions in order, ground contact, foot sliding, seed determinism).")
    p.add_argument("--seeds", type=int, default=3, help="seeds per probe (default 3)")
    p.add_argument("--steps", type=int, default=None, help="sampling steps (default: the engine's)")
    p.add_argument("--sampler", default=None, help="sampler (default: the engine's)")
    p.add_argument("--start-pose", metavar="CLIP.npz[:FRAME]", help="every generation continues from this pose "
                   "(default the clip's last frame), as pgt2m generate --start-pose: does the text still decide?")
    p.add_argument("--out", type=Path, help="also write the Markdown table here")
    p.add_argument("--on-data", action="store_true", help="also measure each probe on real corpus clips of its action "
                   "(needs the corpus: pgt2m data build)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=_probes)
    p = esub.add_parser("curve", help="plot a training run's loss curve", description="Draw train and validation "
                        "loss of a checkpoint's history as a PNG.")
    p.add_argument("checkpoint", type=Path, help="checkpoint.pt of a training run")
    p.add_argument("--out", type=Path, required=True, help="output .png")
    p.set_defaults(func=_curve)
    p = esub.add_parser("hml263", help="HumanML3D 263-dim feature vectors of clips (Guo et al. evaluator input)",
                        description="Compute each clip's HumanML3D new_joint_vecs (T-1, 263) as HumanML3D's "
                        "motion_representation does, and write OUT/<name>.npy per clip.")
    p.add_argument("clips", nargs="+", type=Path, metavar="IN.npz", help="motion clips")
    p.add_argument("--out", type=Path, required=True, metavar="FOLDER", help="output folder for <name>.npy")
    p.set_defaults(func=_hml263)
    p = esub.add_parser("picks", help="distance of picked guide poses to the motion at their frames",
                        description="Pick N guide poses (candidates the panel would offer) for the probe prompts, "
                        "generate, and report the mean joint distance (cm) at each guide's frame, heading-free with "
                        "the pelvis fixed.")
    p.add_argument("--n", type=int, default=20, help="how many picks (default 20)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=_picks)
    p = esub.add_parser("control", help="seams, keyed frames, paths and loops of controlled generation",
                        description="Generate a 40 s timeline, a continued clip, loops, a walk along an S-shaped path and "
                        "in-betweens of real test-clip poses; report velocity jumps at seams (against the corpus's 99th "
                        "percentile), errors at keyed frames and the distance to the path (docs/timeline.md).")
    p.add_argument("--seeds", type=int, default=3, help="seeds per case (default 3)")
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.set_defaults(func=_control)
    p = esub.add_parser("realism", help="could it pass for motion capture? ground, feet, pops, sides, counts, picks",
                        description="Generate the realism prompts, the side, count, seat, jump and picked-pose checks and "
                        "the real KIT-ML sentences (5 s, several seeds); measure foot skating, pops, frame-0 feet and "
                        "floating on them and on the real test clips (evaluation/realism.py, docs/realism.md).")
    p.add_argument("--seeds", type=int, default=3, help="seeds per prompt (default 3)")
    p.add_argument("--out", type=Path, help="also write the Markdown tables here")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=_realism)
    p = esub.add_parser("train-style", help="fit the style head that eval table's style accuracy uses",
                        description="Fit a logistic-regression head over the 15 Bandai-Namco styles on the evaluator's "
                        "motion embeddings of the corpus's real train clips (L2 strength chosen on val) and report its "
                        "accuracy on the real test clips (evaluation/style.py). Writing to the default folder updates "
                        "assets/manifest.json.")
    p.add_argument("--threads", type=int, default=1, help="evaluator threads (default 1)")
    p.add_argument("--out", type=Path, help="output folder (default assets/evaluator)")
    p.set_defaults(func=_train_style)
    from .metric_commands import register_metrics

    register_metrics(esub)


def _train_style(args: argparse.Namespace) -> int:
    import shlex
    import sys

    from ..assets import assets_dir, sha256_file, update_manifest
    from ..evaluation.evaluator import EVALUATOR_DIR, Evaluator
    from ..evaluation.style import HEAD_FILES, train_style_head
    from ..model.export import LICENCE

    head = train_style_head(Evaluator(threads=args.threads))
    default = assets_dir() / EVALUATOR_DIR
    out = args.out or default
    head.save(out)
    if out.resolve() == default.resolve():
        command = "pgt2m " + shlex.join(sys.argv[1:])
        for name in HEAD_FILES:
            f = out / name
            update_manifest("files", f"{EVALUATOR_DIR}/{name}", {
                "sha256": sha256_file(f), "bytes": f.stat().st_size, "made_by": command,
                "source": "logistic regression on the shipped evaluator's embeddings of the corpus's real Bandai-Namco "
                          "train clips (L2 chosen on val; test only measured)", "licence": LICENCE})
    print(json.dumps({"wrote": [str(out / n) for n in HEAD_FILES], "test": head.meta["test"],
                      "test_content_only_accuracy": head.meta["test_content_only_accuracy"]}))
    return 0


def _realism(args: argparse.Namespace) -> int:
    from ..atomic import write_text
    from ..evaluation.realism import format_realism, run_realism
    from ..generate import Generator

    result = run_realism(Generator(), seeds=args.seeds)
    table = format_realism(result)
    if args.out:
        write_text(args.out, table + "\n")
    if args.json:
        print(json.dumps({"physics": result.physics.as_dict(), "real": result.real.as_dict(), "checks": result.checks,
                          "sentences": result.sentences}, indent=1))
    else:
        print(table)
    return 0


def _control(args: argparse.Namespace) -> int:
    from ..evaluation.control import format_rows, run_control
    from ..generate import Generator

    rows = run_control(Generator(), seeds=tuple(range(args.seeds)))
    print(json.dumps(rows, indent=1) if args.json else format_rows(rows))
    return 0


def _probes(args: argparse.Namespace) -> int:
    from ..atomic import write_text
    from ..evaluation.probes import format_table, measure_data, run_probes
    from .. import defaults
    from ..control.constraints import Constraints
    from ..generate import Generator, Settings
    from ..control.keys import start_pose

    base = Settings(sampler=args.sampler or defaults.SAMPLER, steps=args.steps or defaults.STEPS)
    constraints = None
    if args.start_pose:
        start, before = start_pose(args.start_pose)
        constraints = Constraints([start], before=before)
    results = run_probes(Generator(), seeds=tuple(range(args.seeds)), base=base, constraints=constraints)
    if args.on_data:
        from ..corpus.build import Corpus

        measure_data(results, Corpus())
    table = format_table(results)
    if args.out:
        write_text(args.out, table + "\n")
    if args.json:
        print(json.dumps([r.__dict__ | {"ok": r.ok} for r in results], indent=2))
    else:
        print(table)
        print(f"{sum(r.ok for r in results)}/{len(results)} probes pass")
    return 0


def _picks(args: argparse.Namespace) -> int:
    from ..evaluation.guide_distance import pick_distance, sample_picks
    from ..evaluation.probes import PROBES
    from ..generate import Generator, Settings

    gen = Generator()
    prompts = list(dict.fromkeys(p for probe in PROBES for p in probe.prompts))
    rows = [pick_distance(gen, prompt, i, pose, Settings(seconds=5.0, seed=k))
            for k, (prompt, i, pose) in enumerate(sample_picks(gen, prompts, args.n))]
    if args.json:
        print(json.dumps([r.__dict__ for r in rows], indent=2))
        return 0
    for r in rows:
        print(f"{r.distance_cm:5.2f} cm  frame {r.frame:3d}  pose {r.pose_id:5d}  sub-action {r.sub_action + 1}  {r.prompt}")
    d = [r.distance_cm for r in rows]
    print(f"{len(d)} picks: mean {np.mean(d):.2f} cm, max {np.max(d):.2f} cm")
    return 0


def _curve(args: argparse.Namespace) -> int:
    import numpy as np

    from ..model.export import read_checkpoint
    from ..render.plot import line_chart

    state = read_checkpoint(args.checkpoint)
    hist = state["history"]
    train = [(h["step"], h["loss"]) for h in hist]
    val = [(h["step"], h["val_loss"]) for h in hist if "val_loss" in h]
    series = {"train loss (smoothed)": tuple(np.array(v) for v in zip(*train))}
    if val:
        series["validation loss"] = tuple(np.array(v) for v in zip(*val))
    line_chart(args.out, series, title=f"training: {state['step']} steps, {hist[-1]['minutes']:.0f} min on this CPU",
               xlabel="step")
    print(f"wrote {args.out}")
    return 0


def _hml263(args: argparse.Namespace) -> int:
    import numpy as np

    from ..atomic import atomic_path
    from ..motion.clip import load_clip
    from ..errors import Pgt2mError
    from ..evaluation.hml_vectors import hml263_from_clip

    names = [p.stem for p in args.clips]
    if len(set(names)) < len(names):
        raise Pgt2mError("two input clips have the same name; their .npy files would overwrite each other")
    # every clip is computed before anything is written: a bad input leaves no partial output
    vectors = [hml263_from_clip(load_clip(p)) for p in args.clips]
    for name, vec in zip(names, vectors):
        out = args.out / f"{name}.npy"
        with atomic_path(out) as tmp, open(tmp, "wb") as fh:
            np.save(fh, vec)
        print(f"wrote {out} ({vec.shape[0]} x {vec.shape[1]})")
    return 0
