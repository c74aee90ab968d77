"""``pgt2m bench memory``: speed and size of the pose memory (targets live here, not in tests)."""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from ..memory.pose import POSE_DIM

BENCH_PROMPT = "a person walks forward, then kicks with the right leg, turns around and waves with the left hand"
PAPER_K, PAPER_M_T, PAPER_M_P = 2048, 16, 12


def register(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser("bench", help="benchmarks", description="Speed and memory benchmarks.")
    bsub = bench.add_subparsers(dest="bench_command", metavar="SUBCOMMAND")
    bsub.required = True
    p = bsub.add_parser("memory", help="pose memory load and retrieval times, shipped and paper-scale",
                        description=f"Retrieval for a 4-sub-action prompt ({BENCH_PROMPT!r}) on the shipped memory "
                        f"and on a synthetic paper-scale memory (k={PAPER_K}, {PAPER_K * PAPER_M_T * PAPER_M_P:,} poses), "
                        "with that memory's file size and load time.")
    p.add_argument("--repeats", type=int, default=200)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_bench_memory)


def _timeit(fn, repeats: int) -> float:
    fn()  # warm
    t = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t) / repeats


def _synthetic_memory(d: int):
    from ..memory.store import PoseMemory

    rng = np.random.default_rng(0)
    n_t = PAPER_K * PAPER_M_T
    centres = rng.normal(size=(PAPER_K, d)).astype(np.float32)
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    key_cluster = np.repeat(np.arange(PAPER_K), PAPER_M_T)
    return PoseMemory(
        encoder_id="synthetic", centres=centres, key_emb=centres[key_cluster].astype(np.float16),
        key_text=np.array([f"sub-sentence {i}" for i in range(n_t)]), key_cluster=key_cluster,
        poses=rng.normal(size=(n_t * PAPER_M_P, POSE_DIM)).astype(np.float16),
        pose_key=np.repeat(np.arange(n_t), PAPER_M_P), pose_source=np.full(n_t * PAPER_M_P, "synthetic"),
        pose_clip=np.full(n_t * PAPER_M_P, ""), config={"k": PAPER_K},
    )


def _bench_memory(args: argparse.Namespace) -> int:
    from ..assets import verify_file
    from ..memory.default import MEMORY_ASSET
    from ..memory.retrieve import Retriever
    from ..memory.store import load_memory, save_memory
    from ..text.encoder import get_encoder
    from ..text.split import split_prompt

    encoder = get_encoder()
    subs = split_prompt(BENCH_PROMPT)
    emb = encoder.encode([s.text for s in subs])
    rng = np.random.default_rng(0)
    result: dict = {"prompt": BENCH_PROMPT, "sub_actions": len(subs)}
    result["split_ms"] = _timeit(lambda: split_prompt(BENCH_PROMPT), 20) * 1e3
    path = verify_file(MEMORY_ASSET)
    t = time.perf_counter()
    shipped = Retriever(load_memory(path))
    result["shipped"] = {
        "poses": int(len(shipped.memory.poses)), "k": shipped.memory.k, "file_mb": path.stat().st_size / 1e6,
        "load_s": time.perf_counter() - t,
        "retrieve_ms": _timeit(lambda: shipped.draw(emb, rng), args.repeats) * 1e3,
    }
    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / "paper_scale.npz"
        save_memory(_synthetic_memory(emb.shape[1]), big)
        t = time.perf_counter()
        paper = Retriever(load_memory(big))
        load_s = time.perf_counter() - t
        result["paper_scale"] = {
            "poses": int(len(paper.memory.poses)), "k": paper.memory.k, "file_mb": big.stat().st_size / 1e6,
            "load_s": load_s, "retrieve_ms": _timeit(lambda: paper.draw(emb, rng), args.repeats) * 1e3,
        }
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"prompt: {BENCH_PROMPT!r} -> {len(subs)} sub-actions (split {result['split_ms']:.1f} ms)")
    for name in ("shipped", "paper_scale"):
        r = result[name]
        print(f"  {name:11s} k={r['k']:5d} {r['poses']:8,d} poses  file {r['file_mb']:6.1f} MB  load {r['load_s']:.2f} s  "
              f"retrieve {r['retrieve_ms']:.2f} ms")
    return 0
