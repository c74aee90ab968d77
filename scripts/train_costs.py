"""What one training step of a config costs, for estimating wall times on other hardware
(docs/training.md): FLOPs per sample (torch's counter, forward + backward), samples/s on this
machine, the aten ops one step dispatches (each at least one kernel launch on a GPU) and, with
--corpus, the rate of one DataLoader worker assembling batches (crops + guide-pose retrieval).

    python scripts/train_costs.py configs/humanml3d.toml --batch 8 --steps 4 [--corpus DIR] [--loader-batches 20]
"""

from __future__ import annotations

import argparse
import functools
import json
import time

import numpy as np
import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import FlopCounterMode

from pgt2m_engine.model.data import Batch
from pgt2m_engine.model.network import PoseGuidedT2M
from pgt2m_engine.model.train import EMA, RunConfig, diffusion_loss, load_config
from pgt2m_engine.sampling.schedule import TRAIN_TIMESTEPS, cosine_alphas_cumprod


class OpCount(TorchDispatchMode):
    """Counts the aten calls dispatched inside the block."""

    def __init__(self):
        super().__init__()
        self.calls = 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        self.calls += 1
        return func(*args, **(kwargs or {}))


def random_batch(cfg: RunConfig, b: int) -> Batch:
    """A batch of the config's full training shape (every sample a whole crop)."""
    mc, n = cfg.model, cfg.train.max_frames
    rng = np.random.default_rng(0)
    frame_sub = np.zeros((b, n, mc.guide_slots), np.float32)
    for k, chunk in enumerate(np.array_split(np.arange(n), mc.guide_slots)):
        frame_sub[:, chunk, k] = 1.0
    return Batch(rng.standard_normal((b, n, 140), dtype=np.float32), np.zeros((b, n), bool),
                 rng.standard_normal((b, mc.text_dim), dtype=np.float32),
                 rng.standard_normal((b, mc.guide_slots, mc.text_dim), dtype=np.float32),
                 rng.standard_normal((b, mc.guide_slots, 132), dtype=np.float32), frame_sub)


def step_costs(cfg: RunConfig, b: int, steps: int) -> dict:
    """FLOPs per sample, dispatched ops per step and CPU samples/s (float32) of the config."""
    model = PoseGuidedT2M(cfg.model).train()
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.train.lr, fused=True)
    ema = EMA(model, 0.999)
    batch = random_batch(cfg, b)
    abar = torch.tensor(cosine_alphas_cumprod(TRAIN_TIMESTEPS), dtype=torch.float32)

    def step() -> None:
        t = torch.randint(0, TRAIN_TIMESTEPS, (b,))
        loss = diffusion_loss(model, batch, t, torch.randn(batch.x0.shape), torch.ones(b), abar, cfg.train.velocity_weight)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        ema.update(model)

    with FlopCounterMode(display=False) as flops:
        step()
    ops = OpCount()
    with ops:
        step()
    times = []
    for _ in range(steps):
        t0 = time.perf_counter()
        step()
        times.append(time.perf_counter() - t0)
    per_step = float(np.median(times))
    per_sample = flops.get_total_flops() / b
    return {"parameters_m": round(sum(p.numel() for p in model.parameters()) / 1e6, 2), "batch": b,
            "frames": cfg.train.max_frames, "gflop_per_sample": round(per_sample / 1e9, 2), "ops_per_step": ops.calls,
            "cpu_samples_s": round(b / per_step, 2), "cpu_gflop_s": round(per_sample * b / per_step / 1e9, 1)}


def loader_rate(cfg: RunConfig, corpus_dir: str, batches: int) -> float:
    """Samples/s of one worker's batch assembly on the corpus's train split, the shipped memory."""
    from pgt2m_engine.assets import sha256_file, verify_file
    from pgt2m_engine.corpus.build import Corpus
    from pgt2m_engine.memory.default import MEMORY_ASSET
    from pgt2m_engine.memory.retrieve import Retriever
    from pgt2m_engine.memory.store import load_memory
    from pgt2m_engine.model.data import make_batch, prepare
    from pgt2m_engine.model.loader import StepBatches
    from pgt2m_engine.text.encoder import TextEncoder

    tc, mc = cfg.train, cfg.model
    corpus, encoder, memory = Corpus(corpus_dir), TextEncoder(), verify_file(MEMORY_ASSET)
    with np.load(corpus.folder / "norm.npz") as norm:
        data = prepare(corpus, "train", encoder, sha256_file(memory), norm["mean"], norm["std"])
    assemble = functools.partial(make_batch, retriever=Retriever(load_memory(memory, encoder_id=encoder.encoder_id)),
                                 max_frames=tc.max_frames, slots=mc.guide_slots, own_pose=tc.own_pose)
    dataset = StepBatches(data, assemble, batch=tc.batch, pool=tc.length_pool, max_frames=tc.max_frames, seed=0, rank=0,
                          first=0, last=batches)
    t0 = time.perf_counter()
    done = sum(1 for _ in dataset)
    return round(done * tc.batch / (time.perf_counter() - t0), 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("config")
    ap.add_argument("--batch", type=int, default=8, help="batch of the timed steps (the config's may not fit a CPU's patience)")
    ap.add_argument("--steps", type=int, default=4)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--corpus", help="also time batch assembly on this corpus (at the config's batch)")
    ap.add_argument("--loader-batches", type=int, default=20)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = load_config(args.config)
    out = {"config": args.config, **step_costs(cfg, args.batch, args.steps)}
    if args.corpus:
        out["loader_samples_s_per_worker"] = loader_rate(cfg, args.corpus, args.loader_batches)
        out["loader_batch"] = cfg.train.batch
    print(json.dumps(out))


if __name__ == "__main__":
    main()
