"""``pgt2m train --config FILE``: train the pose-guided denoiser on the corpus.

x0-prediction diffusion loss (paper eq. 3) plus a velocity term against jitter, classifier-free
condition dropout, AdamW with warm-up and cosine decay, an exponential moving average of the
weights (what gets exported), and bfloat16 autocast where the CPU has AMX (float32 master
weights; ``precision = "fp32"`` turns it off). Checkpoints are written atomically every
``checkpoint_every`` steps and at the end (or when ``max_minutes`` runs out); ``--resume``
continues from the last one with optimiser, EMA and generator states. Under ``torchrun`` it
trains data-parallel (DDP, gloo backend on CPU); rank 0 writes checkpoints and logs.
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
from ..corpus.paths import cache_dir
from ..errors import Pgt2mError
from ..memory.default import MEMORY_ASSET
from ..memory.retrieve import Retriever
from ..memory.store import load_memory
from ..sampling.schedule import TRAIN_TIMESTEPS, cosine_alphas_cumprod
from ..text.encoder import TextEncoder
from .data import Batch, TrainSet, make_batch, prepare
from .network import ModelConfig, PoseGuidedT2M
from .onnx_weights import load_exported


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
    ema: float = 0.999  # EMA decay of the exported weights; 0 = export the raw weights
    precision: str = "auto"  # "bf16" (autocast), "fp32", or "auto": bf16 where the CPU has AMX
    seed: int = 0
    threads: int = 2
    val_every: int = 500
    val_batches: int = 8
    checkpoint_every: int = 250
    length_pool: int = 4  # draw this many batches at once and group them by length (1: plain random batches)
    out: str = "runs/default"  # relative: under the cache folder ($PGT2M_CACHE, else the platform's)
    corpus: str = ""  # corpus folder (pgt2m data build --out); "" = the cached default corpus
    memory: str = ""  # pose memory file (pgt2m memory build --out); "" = the shipped one
    # ablations (paper Table 5 and the MDM baseline)
    split_text: bool = True  # --no-split: retrieve with the whole caption
    random_selection: bool = True  # --no-random-selection: a fixed pose per cluster
    exclude_own_clip: bool = True
    own_pose: float = 0.0  # share of guide poses taken from the sample's own sub-action span (a picked pose it must follow)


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


def run_folder(out: str) -> Path:
    """A run folder: ``out`` itself when absolute (or ``~``), else under the cache folder."""
    path = Path(os.path.expanduser(out))
    return path if path.is_absolute() else cache_dir() / path


def has_amx() -> bool:
    """Whether this CPU has AMX bfloat16 tiles (Linux ``/proc/cpuinfo``); elsewhere False."""
    try:
        return "amx_bf16" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


def use_bf16(precision: str) -> bool:
    if precision not in ("auto", "bf16", "fp32"):
        raise Pgt2mError(f"[train] precision must be 'auto', 'bf16' or 'fp32', got {precision!r}")
    return precision == "bf16" or (precision == "auto" and has_amx())


def learning_rate(step: int, tc: TrainConfig) -> float:
    """Linear warm-up over ``warmup`` steps, then cosine decay to 10 % of ``lr`` at ``steps``."""
    warm = min(1.0, (step + 1) / tc.warmup)
    return tc.lr * warm * (0.5 * (1 + math.cos(math.pi * min(step / tc.steps, 1.0))) * 0.9 + 0.1)


def length_sorted_batches(lengths: np.ndarray, batch: int, pool: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``pool`` batches ``(batch,)`` of uniformly drawn sample ids, grouped by their ``lengths (N,)``
    (frames after cropping), in random order.

    Each sample is drawn as often as with plain random batches, but a batch's members have
    similar lengths, so it pads less: a third fewer frames per step on the corpus (random batches
    of 32 almost always hold one full-length crop)."""
    idx = rng.integers(0, len(lengths), batch * pool)
    groups = idx[np.argsort(lengths[idx], kind="stable")].reshape(pool, batch)
    return [groups[k] for k in rng.permutation(pool)]


def diffusion_loss(net: torch.nn.Module, batch: Batch, t: torch.Tensor, noise: torch.Tensor, keep: torch.Tensor,
                   abar: torch.Tensor, velocity_weight: float, bf16: bool = False) -> torch.Tensor:
    """x0 MSE over the valid frames (eq. 3) plus ``velocity_weight`` x the MSE of frame-to-frame
    differences (MDM's velocity term). ``t (B,)``, ``noise`` shaped like ``batch.x0``."""
    x0 = torch.from_numpy(batch.x0)
    pad = torch.from_numpy(batch.pad)
    a = abar[t][:, None, None]
    x_t = a.sqrt() * x0 + (1 - a).sqrt() * noise
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        pred = net(x_t, t, torch.from_numpy(batch.text), torch.from_numpy(batch.sub_text), torch.from_numpy(batch.poses),
                   torch.from_numpy(batch.frame_sub), keep, pad)
    pred = pred.float()
    valid = (~pad).float()[..., None]
    mse = ((pred - x0) ** 2 * valid).sum() / (valid.sum() * x0.shape[-1])
    dv = valid[:, 1:] * valid[:, :-1]
    vel = (((pred[:, 1:] - pred[:, :-1]) - (x0[:, 1:] - x0[:, :-1])) ** 2 * dv).sum() / (dv.sum() * x0.shape[-1] + 1e-9)
    return mse + velocity_weight * vel


class EMA:
    """Exponential moving average of a model's parameters (buffers are copied): the weights a
    diffusion model samples best with. The decay warms up as ``min(decay, (1 + n) / (10 + n))``
    so early averages are not dominated by the random initialisation."""

    def __init__(self, model: torch.nn.Module, decay: float, updates: int = 0):
        self.decay, self.updates = decay, updates
        self.state = {k: v.detach().clone().float() for k, v in model.state_dict().items()}

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        self.updates += 1
        d = min(self.decay, (1 + self.updates) / (10 + self.updates))
        for k, v in model.state_dict().items():
            if v.dtype.is_floating_point:
                self.state[k].mul_(d).add_(v.detach().float(), alpha=1 - d)
            else:
                self.state[k].copy_(v)


def train(config: RunConfig, resume: bool = False, init: Path | None = None, log=print) -> Path:
    """Train; returns the checkpoint path. ``init``: an exported model folder to start from (its
    weights, config and normalisation; a fresh optimiser and schedule), ignored when resuming."""
    rank, world = _ddp()
    tc, mc = config.train, config.model
    if tc.length_pool < 1:
        raise Pgt2mError(f"[train] length_pool must be 1 or more, got {tc.length_pool}")
    ckpt_path = run_folder(tc.out) / "checkpoint.pt"
    # a resumed run keeps the shape and normalisation it started with (from --init or the config)
    state = torch.load(ckpt_path, map_location="cpu", weights_only=False) if resume and ckpt_path.is_file() else None
    init_model, init_meta = None, None
    if state is not None:
        mc = ModelConfig(**state["config"]["model"])
    elif init is not None:
        init_model, init_meta = load_exported(init)
        if init_model.cfg != mc:
            log(f"--init {init}: the model's own shape is used, not the config's [model]")
        mc = init_model.cfg
    bf16 = use_bf16(tc.precision)
    torch.set_num_threads(tc.threads)
    torch.manual_seed(tc.seed + rank)
    rng = np.random.default_rng(tc.seed + 1000 * rank)
    ckpt_path.parent.mkdir(parents=True, exist_ok=True)

    corpus = Corpus(os.path.expanduser(tc.corpus) if tc.corpus else None)
    with np.load(corpus.folder / "norm.npz") as norm:
        mean, std = norm["mean"], norm["std"]
    encoder = TextEncoder(threads=tc.threads)
    init_record = None
    if init_meta is not None:
        if init_meta["encoder_id"] != encoder.encoder_id:
            raise Pgt2mError(f"--init {init}: trained with text encoder {init_meta['encoder_id']}, "
                             f"this install has {encoder.encoder_id}")
        # the model's features are normalised as it learned them, whatever this corpus's statistics
        mean = np.asarray(init_meta["norm_mean"], np.float32)
        std = np.asarray(init_meta["norm_std"], np.float32)
        init_record = {"id": init_meta["id"], "steps": init_meta["steps"], "minutes": init_meta.get("train_minutes") or 0.0}
    if state is not None:
        mean, std = np.asarray(state["norm_mean"], np.float32), np.asarray(state["norm_std"], np.float32)
    memory_path = Path(os.path.expanduser(tc.memory)) if tc.memory else verify_file(MEMORY_ASSET)
    memory_sha = sha256_file(memory_path)
    train_set = prepare(corpus, "train", encoder, memory_sha, mean, std)
    val_set = prepare(corpus, "val", encoder, memory_sha, mean, std)
    retriever = Retriever(load_memory(memory_path, encoder_id=encoder.encoder_id)) if mc.use_pose else None

    model = init_model if init_model is not None else PoseGuidedT2M(mc)
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay, fused=True)
    ema = EMA(model, tc.ema) if tc.ema > 0 else None
    step, history = 0, []
    if state is not None:
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        step, history = state["step"], state["history"]
        init_record = state.get("init")
        if ema is not None and state.get("ema"):
            ema.state, ema.updates = state["ema"], state["ema_updates"]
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
        log(f"model: {n_params / 1e6:.2f} M parameters ({'bfloat16 autocast' if bf16 else 'float32'}); "
            f"train {len(train_set.features)} samples, val {len(val_set.features)}")

    def batch_of(data: TrainSet, idx: np.ndarray, r: np.random.Generator) -> Batch:
        return make_batch(data, idx, r, retriever, max_frames=tc.max_frames, slots=mc.guide_slots,
                          split_text=tc.split_text, random_selection=tc.random_selection, exclude_own=tc.exclude_own_clip,
                          own_pose=tc.own_pose)

    def validate() -> float:
        """Validation loss of the weights that get exported (the EMA's, when there is one)."""
        probe = model
        if ema is not None:
            probe = PoseGuidedT2M(mc)
            probe.load_state_dict(ema.state)
        probe.eval()
        r = np.random.default_rng(12345)
        g = torch.Generator().manual_seed(12345)
        total = 0.0
        with torch.no_grad():
            for _ in range(tc.val_batches):
                b = batch_of(val_set, r.integers(0, len(val_set.features), tc.batch), r)
                t = torch.randint(0, TRAIN_TIMESTEPS, (tc.batch,), generator=g)
                total += float(diffusion_loss(probe, b, t, torch.randn(b.x0.shape, generator=g), torch.ones(tc.batch),
                                              abar, tc.velocity_weight, bf16))
        model.train()
        return total / tc.val_batches

    def save() -> None:
        if rank != 0:
            return
        with atomic_path(ckpt_path, suffix=".pt") as tmp:
            torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(), "step": step, "history": history,
                        "ema": ema.state if ema is not None else None, "ema_updates": ema.updates if ema is not None else 0,
                        "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
                        "config": {"model": asdict(mc), "train": asdict(tc)}, "encoder_id": encoder.encoder_id,
                        "memory_sha256": memory_sha, "norm_mean": mean, "norm_std": std, "init": init_record}, tmp)

    start, seen, last = time.monotonic(), 0, time.monotonic()
    # training time of earlier runs (and of the model this one started from)
    minutes_before = history[-1]["minutes"] if history else (init_record["minutes"] if init_record else 0.0)
    running = None
    lengths = np.array([min(len(f), tc.max_frames) for f in train_set.features])
    queue: list[np.ndarray] = []
    model.train()
    while step < tc.steps:
        lr = learning_rate(step, tc)
        for gp in opt.param_groups:
            gp["lr"] = lr
        if not queue:
            queue = length_sorted_batches(lengths, tc.batch, tc.length_pool, rng)
        b = batch_of(train_set, queue.pop(), rng)
        t = torch.randint(0, TRAIN_TIMESTEPS, (tc.batch,))
        keep = (torch.rand(tc.batch) >= tc.cond_drop).float()
        loss = diffusion_loss(net, b, t, torch.randn(b.x0.shape), keep, abar, tc.velocity_weight, bf16)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        if ema is not None:
            ema.update(model)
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

