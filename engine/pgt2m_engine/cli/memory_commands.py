"""``pgt2m memory build | action-stats | info | show | add-images``: the pose memory and the action
statistics."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..assets import assets_dir, sha256_file, update_manifest
from ..corpus.build import CORPUS_VERSION
from ..errors import Pgt2mError
from ..memory.action_stats import STATS_ASSET
from ..memory.default import MEMORY_ASSET, default_memory_path, open_retriever
from ..memory.store import load_memory
from .memory_images import register_add_images

SHOW_CLUSTERS = 3
SHOW_PER_CLUSTER = 6


def register(sub: argparse._SubParsersAction) -> None:
    mem = sub.add_parser("memory", help="build, inspect and extend the pose memory", description="Pose memory commands.")
    msub = mem.add_subparsers(dest="memory_command", metavar="SUBCOMMAND")
    msub.required = True

    p = msub.add_parser("build", help="build the pose memory from the corpus's training split",
                        description="Split every training caption, embed the sub-sentences, k-means them and draw "
                        "guide poses from the frames each text describes. Writing to the default location also "
                        "updates assets/manifest.json.")
    p.add_argument("--k", type=int, default=None, help="clusters (default 128)")
    p.add_argument("--m-t", type=int, default=None, help="texts kept per cluster (default 16)")
    p.add_argument("--m-p", type=int, default=None, help="poses per text (default 12)")
    p.add_argument("--seed", type=int, default=0, help="k-means and pose-draw seed (default 0)")
    p.add_argument("--corpus", type=Path, help="corpus folder (default: the cached one)")
    p.add_argument("--out", type=Path, help=f"output (default assets/{MEMORY_ASSET})")
    p.set_defaults(func=_build)

    p = msub.add_parser("action-stats", help="build the action statistics (turns, durations) from the corpus's training split",
                        description="Measure the net heading change and the length per performance of every span each "
                        "training sub-sentence was said over (memory/action_stats.py). Writing to the default location "
                        "also updates assets/manifest.json.")
    p.add_argument("--corpus", type=Path, help="corpus folder (default: the cached one)")
    p.add_argument("--out", type=Path, help=f"output (default assets/{STATS_ASSET})")
    p.set_defaults(func=_action_stats)

    p = msub.add_parser("info", help="what a pose memory holds", description="Print k, texts, poses, pose sources, "
                        "encoder id and file size of a pose memory (default: the shipped one).")
    p.add_argument("--memory", type=Path, help="memory file (default: the shipped one)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_info)

    p = msub.add_parser("show", help="contact sheet of the guide poses a text retrieves",
                        description="Draw the candidate guide poses of the clusters nearest to TEXT, with their texts.")
    p.add_argument("text", help="the sub-action text to retrieve guide poses for")
    p.add_argument("--out", required=True, type=Path, help="output .png")
    p.add_argument("--clusters", type=int, default=SHOW_CLUSTERS, help=f"nearest clusters to show (default {SHOW_CLUSTERS})")
    p.add_argument("--per-cluster", type=int, default=SHOW_PER_CLUSTER, help=f"poses per cluster (default {SHOW_PER_CLUSTER})")
    p.add_argument("--seed", type=int, default=0, help="which poses are drawn (default 0)")
    p.add_argument("--memory", type=Path, help="memory file (default: the shipped one)")
    p.set_defaults(func=_show)

    register_add_images(msub)


def _build(args: argparse.Namespace) -> int:
    from ..corpus.build import Corpus
    from ..memory.build import MemoryConfig, build_memory
    from ..memory.store import save_memory
    from ..text.encoder import TextEncoder

    overrides = {k: v for k, v in (("k", args.k), ("m_t", args.m_t), ("m_p", args.m_p)) if v is not None}
    config = replace(MemoryConfig(), seed=args.seed, **overrides)
    memory, stats = build_memory(Corpus(args.corpus), TextEncoder(threads=2), config)
    out = args.out or default_memory_path()
    save_memory(memory, out)
    if out.resolve() == default_memory_path().resolve():
        _record_asset(MEMORY_ASSET, out, memory.encoder_id, config=memory.config, stats=stats)
    print(f"wrote {out}: k={stats['k']}, {stats['texts']} texts, {stats['poses']} poses from "
          f"{stats['unique_sub_sentences']} unique sub-sentences ({stats['occurrences']} occurrences); "
          f"cluster sizes min/median/max {stats['cluster_size_min_median_max']}; {stats['build_seconds']} s")
    return 0


def _record_asset(rel: str, path: Path, encoder_id: str, **extra) -> None:
    """The manifest entry of a shipped asset built from the corpus by this command line."""
    update_manifest("files", rel, {
        "sha256": sha256_file(path), "bytes": path.stat().st_size, "made_by": "pgt2m " + shlex.join(sys.argv[1:]),
        "source": f"corpus-v{CORPUS_VERSION} training split (Bandai-Namco Research Motion dataset, CMU Graphics Lab mocap)",
        "licence": "CC BY-NC 4.0 (trained on CC BY-NC 4.0 data; attribution: Kobayashi et al. 2023, arXiv:2306.08861; "
                   "CMU Graphics Lab Motion Capture Database)",
        "encoder_id": encoder_id, **extra,
    })


def _action_stats(args: argparse.Namespace) -> int:
    from ..corpus.build import Corpus
    from ..memory.action_stats import build_action_stats, save_action_stats
    from ..text.encoder import TextEncoder

    model = build_action_stats(Corpus(args.corpus), TextEncoder(threads=2))
    default = assets_dir() / STATS_ASSET
    out = save_action_stats(model, args.out or default)
    if out.resolve() == default.resolve():
        _record_asset(STATS_ASSET, out, model.encoder_id)
    known = sum(t is not None for t in model.turn_of(model.emb))
    print(f"wrote {out}: {len(model.text)} sub-sentences, {len(model.occ_turn)} occurrences; "
          f"{known} sub-sentences have an agreed turn; median {np.median(model.occ_seconds):.2f} s per performance")
    return 0


def memory_info(path: Path) -> dict:
    memory = load_memory(path)
    kinds = Counter(s.split(":", 1)[0] if ":" in s else "dataset keyframes" for s in memory.pose_source.astype(str))
    sizes = np.bincount(memory.key_cluster[memory.pose_key], minlength=memory.k)
    return {
        "path": str(path), "file_bytes": path.stat().st_size, "encoder_id": memory.encoder_id, "k": memory.k,
        "texts": int(len(memory.key_text)), "poses": int(len(memory.poses)), "pose_sources": dict(kinds),
        "poses_per_cluster_min_median_max": [int(sizes.min()), int(np.median(sizes)), int(sizes.max())],
        "config": memory.config,
    }


def _info(args: argparse.Namespace) -> int:
    path = args.memory or default_memory_path()
    if args.memory is None:
        from ..assets import verify_file

        verify_file(MEMORY_ASSET)
    info = memory_info(path)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    rel = path.relative_to(assets_dir()) if path.is_relative_to(assets_dir()) else path
    print(f"{rel}: {info['file_bytes'] / 1e6:.1f} MB, encoder {info['encoder_id']}")
    print(f"  k={info['k']} clusters, {info['texts']} texts, {info['poses']} poses "
          f"(per cluster min/median/max {info['poses_per_cluster_min_median_max']})")
    print("  pose sources: " + ", ".join(f"{k} {v}" for k, v in info["pose_sources"].items()))
    cfg = info["config"]
    print(f"  built with m_t={cfg.get('m_t')}, m_p={cfg.get('m_p')}, seed={cfg.get('seed')}, split={cfg.get('split')}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from ..memory.pose import pose_positions
    from ..render.png import write_png
    from ..render.sheet import make_pose_sheet
    from ..text.encoder import get_encoder
    from ..text.split import clean_prompt
    from ..text.stated_turns import without_circles

    if args.out.suffix.lower() != ".png":
        raise Pgt2mError(f"--out {args.out}: the sheet is a .png")
    if args.clusters < 1 or args.per_cluster < 1:
        raise Pgt2mError("--clusters and --per-cluster must be at least 1")
    clean_prompt(args.text)
    retriever = open_retriever(args.memory)
    text = without_circles(args.text)  # as generation reads it
    groups = retriever.candidates(get_encoder().encode([text])[0], np.random.default_rng(args.seed), args.clusters,
                                  args.per_cluster, text)
    rows = [
        (f'"{args.text}" -> cluster {g[0].cluster}  cos {g[0].similarity:.2f}',
         [(pose_positions(c.pose), f"#{c.pose_id} {c.text}") for c in g])
        for g in groups
    ]
    write_png(args.out, make_pose_sheet(rows))
    print(f"wrote {args.out}: {len(groups)} clusters x up to {args.per_cluster} poses for {args.text!r}")
    return 0
