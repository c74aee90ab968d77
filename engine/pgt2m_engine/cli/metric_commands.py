"""``pgt2m eval train-evaluator | table``: the Guo et al. 2022 evaluation protocol."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path


def register_metrics(esub: argparse._SubParsersAction) -> None:
    p = esub.add_parser("train-evaluator", help="train the text/motion evaluator on the corpus's train split",
                        description="Train the contrastive text and motion encoders (movement encoder + BiGRU) that "
                        "R-precision, FID, MM-Dist, Diversity and MultiModality are computed with; validation picks the "
                        "epoch, test clips are never seen. Writing to the default folder updates assets/manifest.json.")
    p.add_argument("--epochs", type=int, default=None, help="training epochs (default: the config's)")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: the config's, 2)")
    p.add_argument("--out", type=Path, help="output folder (default assets/evaluator)")
    p.set_defaults(func=_train_evaluator)

    p = esub.add_parser("table", help="metrics table of the model, the baseline and the ablations",
                        description="Generate the corpus's test captions with each row's model and settings, score them "
                        "with the evaluator and write docs/results.md, docs/results.json and bar charts. Generated "
                        "embeddings are cached, so an interrupted run resumes.")
    p.add_argument("--repeats", type=int, default=2, help="repeated runs for the 95%% confidence interval (default 2)")
    p.add_argument("--samples", type=int, default=None, help="test samples per run (default: all)")
    p.add_argument("--rows", help="comma-separated row names (default: all)")
    p.add_argument("--threads", type=int, default=2, help="inference threads (default 2; 1 leaves a core to other jobs)")
    p.add_argument("--out", type=Path, default=Path("docs"), help="folder for results.md/json and charts (default docs)")
    p.set_defaults(func=_table)


def _train_evaluator(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ..assets import assets_dir, sha256_file, update_manifest
    from ..evaluation.evaluator import EVALUATOR_DIR
    from ..evaluation.evaluator_net import EvaluatorConfig, build_evaluator
    from ..model.export import LICENCE

    cfg = EvaluatorConfig()
    cfg = replace(cfg, epochs=args.epochs or cfg.epochs, threads=args.threads or cfg.threads)
    default = assets_dir() / EVALUATOR_DIR
    out = build_evaluator(args.out or default, cfg)
    if out.resolve() == default.resolve():
        command = "pgt2m " + shlex.join(sys.argv[1:])
        for f in sorted(out.iterdir()):
            update_manifest("files", f"{EVALUATOR_DIR}/{f.name}", {
                "sha256": sha256_file(f), "bytes": f.stat().st_size, "made_by": command,
                "source": "corpus-v1 train split (epoch chosen on val; test never seen)", "licence": LICENCE})
    print(f"wrote {out}")
    return 0


def _table(args: argparse.Namespace) -> int:
    from ..errors import Pgt2mError
    from ..evaluation.report import write_report
    from ..evaluation.table import build_table, default_rows

    rows = default_rows()
    if args.rows:
        names = args.rows.split(",")
        unknown = sorted(set(names) - {r.name for r in rows})
        if unknown:
            raise Pgt2mError(f"unknown rows {unknown}; rows are {', '.join(r.name for r in rows)}")
        rows = [r for r in rows if r.name in names]
    t0 = time.monotonic()
    results = build_table(rows, args.repeats, args.samples, threads=args.threads)
    command = "pgt2m " + shlex.join(sys.argv[1:])
    write_report(results, args.out, command=command, repeats=args.repeats, minutes=(time.monotonic() - t0) / 60)
    print(json.dumps({"wrote": [str(args.out / n) for n in ("results.md", "results.json")]}))
    return 0
