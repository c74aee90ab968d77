"""``pgt2m eval probes | curve | hml263``: kinematic probes of the shipped model; the training curve;
HumanML3D feature vectors of clips (for the Guo et al. 2022 evaluator)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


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
    p.add_argument("--out", type=Path, help="also write the Markdown table here")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_probes)
    p = esub.add_parser("curve", help="plot a training run's loss curve", description="Draw train and validation "
                        "loss of a checkpoint's history as a PNG.")
    p.add_argument("checkpoint", type=Path)
    p.add_argument("--out", type=Path, required=True)
    p.set_defaults(func=_curve)
    p = esub.add_parser("hml263", help="HumanML3D 263-dim feature vectors of clips (Guo et al. evaluator input)",
                        description="Compute each clip's HumanML3D new_joint_vecs (T-1, 263) as HumanML3D's "
                        "motion_representation does, and write OUT/<name>.npy per clip.")
    p.add_argument("clips", nargs="+", type=Path, metavar="IN.npz")
    p.add_argument("--out", type=Path, required=True, metavar="FOLDER")
    p.set_defaults(func=_hml263)
    from .metric_commands import register_metrics

    register_metrics(esub)


def _probes(args: argparse.Namespace) -> int:
    from ..atomic import write_text
    from ..evaluation.probes import format_table, run_probes
    from ..generate import Generator

    from ..generate import DEFAULT_STEPS

    results = run_probes(Generator(), seeds=tuple(range(args.seeds)), steps=args.steps or DEFAULT_STEPS)
    table = format_table(results)
    if args.out:
        write_text(args.out, table + "\n")
    if args.json:
        print(json.dumps([r.__dict__ | {"ok": r.ok} for r in results], indent=2))
    else:
        print(table)
        print(f"{sum(r.ok for r in results)}/{len(results)} probes pass")
    return 0


def _curve(args: argparse.Namespace) -> int:
    import numpy as np

    from ..model.export import read_checkpoint
    from ..render.plot import line_chart
    from ..render.png import write_png

    state = read_checkpoint(args.checkpoint)
    hist = state["history"]
    train = [(h["step"], h["loss"]) for h in hist]
    val = [(h["step"], h["val_loss"]) for h in hist if "val_loss" in h]
    series = {"train loss (smoothed)": tuple(np.array(v) for v in zip(*train))}
    if val:
        series["validation loss"] = tuple(np.array(v) for v in zip(*val))
    write_png(args.out, line_chart(series, title=f"training: {state['step']} steps, "
                                   f"{hist[-1]['minutes']:.0f} min on this CPU", xlabel="step"))
    print(f"wrote {args.out}")
    return 0


def _hml263(args: argparse.Namespace) -> int:
    import numpy as np

    from ..atomic import atomic_path
    from ..clip import load_clip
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
