"""``pgt2m data build``: the training corpus from ../shared/data."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from ..corpus.build import CORPUS_VERSION, BuildConfig, build_corpus
from ..errors import Pgt2mError

SHOWN_SKIPS = 10  # a HumanML3D folder can leave out thousands: the first ones, then a count


def register(sub: argparse._SubParsersAction) -> None:
    data = sub.add_parser("data", help="build the training corpus", description="Training data commands.")
    dsub = data.add_subparsers(dest="data_command", metavar="SUBCOMMAND")
    dsub.required = True
    p = dsub.add_parser("build", help="import, caption, mirror, chain and split the real data (cached, idempotent)",
                        description="Turn ../shared/data (or $PGT2M_SHARED_DATA) into the cached training corpus "
                        f"($PGT2M_CACHE, else the user cache folder: ~/.cache/pgt2m/corpus-v{CORPUS_VERSION} on Linux) and print its stats.")
    p.add_argument("--data", type=Path, help="shared data folder (default ../shared/data)")
    p.add_argument("--humanml3d", type=Path, metavar="DIR", help="build from a HumanML3D folder you own instead "
                   f"(new_joints/, texts/, train/val/test.txt; captions of sub-ranges become samples of their own); cached as "
                   f"corpus-humanml3d-HASH-v{CORPUS_VERSION}, one per folder (docs/training.md)")
    p.add_argument("--bvh", type=Path, metavar="DIR", help="build from your own BVH library instead (any rig, through "
                   "the joint mapper), captioned by --captions; cached as corpus-library-v1 unless --out")
    p.add_argument("--captions", type=Path, metavar="FILE", help="with --bvh: CSV (file,caption[,start,end]) or JSON "
                   "captions of the library's files (docs/own-mocap.md)")
    p.add_argument("--out", type=Path, help="corpus folder (default in the cache)")
    p.add_argument("--seed", type=int, default=0, help="seed for splits, captions and multi-action samples")
    p.add_argument("--workers", type=int, default=2, help="import processes")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.add_argument("--json", action="store_true", help="print the stats as JSON")
    p.set_defaults(func=_build)


def _build(args: argparse.Namespace) -> int:
    if (args.bvh is None) != (args.captions is None):
        raise Pgt2mError("--bvh DIR and --captions FILE go together")
    if sum(x is not None for x in (args.bvh, args.humanml3d, args.data)) > 1:
        raise Pgt2mError("give one source: --bvh DIR --captions FILE, --humanml3d DIR or --data DIR")
    config = replace(BuildConfig(), seed=args.seed, workers=args.workers)
    library = (args.bvh, args.captions) if args.bvh is not None else None
    stats = build_corpus(args.out, args.data, config, force=args.force, humanml3d=args.humanml3d, library=library)
    if args.json:
        print(json.dumps(stats, indent=2))
        return 0
    print(("corpus up to date" if stats["up_to_date"] else f"corpus built in {stats['build_seconds']} s") + ":")
    print(f"  clips {stats['clips']} of {stats['source_files']} files, {stats['hours']} h; samples {stats['samples']} "
          f"({stats['mirrored_samples']} mirrored, {stats['multi_action_samples']} multi-action); captions {stats['captions']}")
    for name, d in sorted(stats["splits"].items()):
        print(f"  {name:5s}: {d['source_clips']} source clips, {d['hours']} h, {d['samples']} samples ({d['multi_action']} multi-action)")
    for name, d in sorted(stats["retarget"].items()):
        print(f"  retarget {name}: {d['clips']} clips, joint error mean {d['error_mean_cm']} cm, max {d['error_max_cm']} cm")
    for f in stats["failed"][:SHOWN_SKIPS]:
        print(f"    skipped {f}")
    if len(stats["failed"]) > SHOWN_SKIPS:
        print(f"    ... and {len(stats['failed']) - SHOWN_SKIPS} more (all in {Path(stats['folder']) / 'stats.json'})")
    print(f"  {len(stats['failed'])} clips or files skipped; corpus folder {stats['folder']}")
    return 0
