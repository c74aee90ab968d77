"""``pgt2m train --config FILE``: train the pose-guided denoiser on the corpus.

x0-prediction diffusion loss (paper eq. 3) plus a velocity term against jitter, classifier-free
condition dropout, AdamW with warm-up. Checkpoints are written atomically every
``checkpoint_every`` steps and at the end (or when ``max_minutes`` runs out); ``--resume``
continues from the last one with optimiser and generator states. Under ``torchrun`` it trains
data-parallel (DDP, gloo backend on CPU); rank 0 writes checkpoints and logs.
"""

from __future__ import annotations

import math
import os
import sys
import time
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist

from ..assets import sha256_file, verify_file
from ..atomic import atomic_path
from ..corpus.build import Corpus
from ..errors import Pgt2mError
from ..memory.default import MEMORY_ASSET, load_default_memory
from ..memory.retrieve import Retriever
from ..sampling.schedule import TRAIN_TIMESTEPS, cosine_alphas_cumprod
from ..text.encoder import TextEncoder
from .data import make_batch, prepare
from .network import ModelConfig, PoseGuidedT2M


@dataclass(frozen=True)
class TrainConfig:
    batch: int = 32
    lr: float = 2e-4
    weight_decay: float = 0.01
    warmup: int = 300
    steps: int = 20000
    max_minutes: float = 0.0  # stop (with a checkpoint) after this long; 0 = no limit
    max_frames: int = 160  # training crop, 8 s
    cond_drop: float = 0.1  # classifier-free guidance dropout
    velocity_weight: float = 1.0
    seed: int = 0
    threads: int = 2
    val_every: int = 500
    val_batches: int = 8
    checkpoint_every: int = 250
    out: str = "~/.cache/pgt2m/runs/default"
    # ablations (paper Table 5 and the MDM baseline)
    split_text: bool = True  # --no-split: retrieve with the whole caption
    random_selection: bool = True  # --no-random-selection: a fixed pose per cluster
    exclude_own_clip: bool = True


@dataclass
class RunConfig:
    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)


def load_config(path: str | os.PathLike | None) -> RunConfig:
    """A TOML file with ``[model]`` and ``[train]`` tables (unknown keys are an error)."""
    if path is None:
        return RunConfig()
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise Pgt2mError(f"{path}: cannot read the training config ({exc})") from None
    parts = {}
    for name, cls in (("model", ModelConfig), ("train", TrainConfig)):
        table = data.get(name, {})
        types = {f.name: type(f.default) for f in fields(cls)}
        unknown = set(table) - set(types)
        if unknown:
            raise Pgt2mError(f"{path}: unknown [{name}] keys {sorted(unknown)}")
        for key, value in table.items():
            want = types[key]
            if not isinstance(value, want) and not (want is float and isinstance(value, int)) or (want is int and isinstance(value, bool)):
                raise Pgt2mError(f"{path}: [{name}] {key} = {value!r} should be a {want.__name__}")
        parts[name] = cls(**table)
    return RunConfig(**parts)


def _ddp() -> tuple[int, int]:
    if int(os.environ.get("WORLD_SIZE", "1")) > 1:
        dist.init_process_group("gloo")
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def train(config: RunConfig, resume: bool = False, log=print) -> Path:
    """Train; returns the checkpoint path."""
    rank, world = _ddp()
    tc, mc = config.train, config.model
    torch.set_num_threads(tc.threads)
    torch.manual_seed(tc.seed + rank)
    rng = np.random.default_rng(tc.seed + 1000 * rank)
    out = Path(os.path.expanduser(tc.out))
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / "checkpoint.pt"

    corpus = Corpus()
    with np.load(corpus.folder / "norm.npz") as norm:
        mean, std = norm["mean"], norm["std"]
    encoder = TextEncoder(threads=tc.threads)
    memory_sha = sha256_file(verify_file(MEMORY_ASSET))
    train_set = prepare(corpus, "train", encoder, memory_sha, mean, std)
    val_set = prepare(corpus, "val", encoder, memory_sha, mean, std)
    retriever = Retriever(load_default_memory()) if mc.use_pose else None

    model = PoseGuidedT2M(mc)
    opt = torch.optim.AdamW(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    step, history = 0, []
    if resume and ckpt_path.is_file():
        state = torch.load(ckpt_path, map_location="cpu", weights_only=False)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        step, history = state["step"], state["history"]
        # the checkpoint holds rank 0's generators; other ranks continue from their own seeds
        if rank == 0:
            rng.bit_generator.state = state["rng"]
            torch.set_rng_state(state["torch_rng"])
        else:
            rng = np.random.default_rng(tc.seed + 1000 * rank + step)
            torch.manual_seed(tc.seed + 1000 * rank + step)
        log(f"resumed from {ckpt_path} at step {step}")
    net = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    abar = torch.tensor(cosine_alphas_cumprod(TRAIN_TIMESTEPS), dtype=torch.float32)
    n_params = sum(p.numel() for p in model.parameters())
    if rank == 0:
        log(f"model: {n_params / 1e6:.2f} M parameters; train {len(train_set.features)} samples, val {len(val_set.features)}")

    def loss_on(batch, t, noise, keep):
        x0 = torch.from_numpy(batch.x0)
        pad = torch.from_numpy(batch.pad)
        a = abar[t][:, None, None]
        x_t = a.sqrt() * x0 + (1 - a).sqrt() * noise
        pred = net(x_t, t, torch.from_numpy(batch.text), torch.from_numpy(batch.poses), keep, pad)
        valid = (~pad).float()[..., None]
        mse = ((pred - x0) ** 2 * valid).sum() / (valid.sum() * x0.shape[-1])
        dv = valid[:, 1:] * valid[:, :-1]
        vel = (((pred[:, 1:] - pred[:, :-1]) - (x0[:, 1:] - x0[:, :-1])) ** 2 * dv).sum() / (dv.sum() * x0.shape[-1] + 1e-9)
        return mse + tc.velocity_weight * vel

    def batch_of(data, idx, r):
        return make_batch(data, idx, r, retriever, max_frames=tc.max_frames, slots=mc.guide_slots,
                          split_text=tc.split_text, random_selection=tc.random_selection, exclude_own=tc.exclude_own_clip)

    def validate() -> float:
        model.eval()
        r = np.random.default_rng(12345)
        g = torch.Generator().manual_seed(12345)
        total = 0.0
        with torch.no_grad():
            for _ in range(tc.val_batches):
                b = batch_of(val_set, r.integers(0, len(val_set.features), tc.batch), r)
                t = torch.randint(0, TRAIN_TIMESTEPS, (tc.batch,), generator=g)
                total += float(loss_on(b, t, torch.randn(b.x0.shape, generator=g), torch.ones(tc.batch)))
        model.train()
        return total / tc.val_batches

    def save() -> None:
        if rank != 0:
            return
        with atomic_path(ckpt_path, suffix=".pt") as tmp:
            torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(), "step": step, "history": history,
                        "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
                        "config": {"model": asdict(mc), "train": asdict(tc)}, "encoder_id": encoder.encoder_id,
                        "memory_sha256": memory_sha, "norm_mean": mean, "norm_std": std}, tmp)

    start, seen, last = time.monotonic(), 0, time.monotonic()
    minutes_before = history[-1]["minutes"] if history else 0.0  # training time of earlier runs
    running = None
    model.train()
    while step < tc.steps:
        lr = tc.lr * min(1.0, (step + 1) / tc.warmup) * (0.5 * (1 + math.cos(math.pi * min(step / tc.steps, 1.0))) * 0.9 + 0.1)
        for gp in opt.param_groups:
            gp["lr"] = lr
        b = batch_of(train_set, rng.integers(0, len(train_set.features), tc.batch), rng)
        t = torch.randint(0, TRAIN_TIMESTEPS, (tc.batch,))
        keep = (torch.rand(tc.batch) >= tc.cond_drop).float()
        loss = loss_on(b, t, torch.randn(b.x0.shape), keep)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        step += 1
        seen += tc.batch * world
        value = float(loss.detach())
        running = value if running is None else 0.98 * running + 0.02 * value
        now = time.monotonic()
        if rank == 0 and (now - last > 10 or step == tc.steps):
            last = now
            rate = seen / (now - start)
            sys.stderr.write(f"\rstep {step}/{tc.steps} loss {running:.4f} lr {lr:.2e} {rate:.1f} samples/s ")
            sys.stderr.flush()
        entry = {"step": step, "loss": running, "minutes": minutes_before + (now - start) / 60}
        if step % tc.val_every == 0 or step == tc.steps:
            entry["val_loss"] = validate()
            if rank == 0:
                log(f"\nstep {step}: train {running:.4f}, val {entry['val_loss']:.4f}")
        if step % 50 == 0 or "val_loss" in entry:
            history.append(entry)
        out_of_time = tc.max_minutes and (now - start) / 60 >= tc.max_minutes
        if step % tc.checkpoint_every == 0 or step == tc.steps or out_of_time:
            save()
        if out_of_time:
            if rank == 0:
                log(f"\nstopped at step {step}: max_minutes={tc.max_minutes} reached (resume with --resume)")
            break
    save()
    if world > 1:
        dist.destroy_process_group()
    return ckpt_path


def with_ablation(config: RunConfig, *, no_pose: bool, no_split: bool, no_temporal: bool, no_random: bool) -> RunConfig:
    """Apply the command-line ablation switches."""
    m, t = config.model, config.train
    if no_pose:
        m = replace(m, use_pose=False)
    if no_temporal:
        m = replace(m, temporal_encoder=False)
    if no_split:
        t = replace(t, split_text=False)
    if no_random:
        t = replace(t, random_selection=False)
    return RunConfig(model=m, train=t)

