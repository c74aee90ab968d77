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

import contextlib
import functools
import hashlib
import math
import os
import sys
import time
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import torch

from ..assets import sha256_file, verify_file
from ..atomic import atomic_path
from ..corpus.build import SHARED_DATA, Corpus, corpus_licence
from ..corpus.paths import cache_dir
from ..errors import Pgt2mError
from ..memory.default import MEMORY_ASSET
from ..memory.retrieve import Retriever
from ..memory.store import load_memory
from ..sampling.schedule import DEFAULT_SCHEDULE
from ..text.encoder import TextEncoder
from .data import Batch, TrainSet, has_split, make_batch, prepare
from .device import Amp, Group, choose_amp, has_amx, start_group  # noqa: F401 (has_amx: bench train)
from .loader import StepBatches, step_noise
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
    precision: str = "auto"  # "bf16", "fp16" (CUDA), "fp32", or "auto": bf16 on GPUs that have it and AMX CPUs, else fp16 on GPUs
    device: str = "auto"  # "auto" (a GPU where there is one), "cpu", "cuda" (each torchrun process its LOCAL_RANK's) or "cuda:N"
    accumulate: int = 1  # micro-batches of `batch` per optimiser step (per rank)
    loader_workers: int = 1  # DataLoader processes assembling batches ahead of the loop (0: in the loop)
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


def run_folder(out: str) -> Path:
    """A run folder: ``out`` itself when absolute (or ``~``), else under the cache folder."""
    path = Path(os.path.expanduser(out))
    return path if path.is_absolute() else cache_dir() / path


def learning_rate(step: int, tc: TrainConfig) -> float:
    """Linear warm-up over ``warmup`` steps, then cosine decay to 10 % of ``lr`` at ``steps``."""
    warm = min(1.0, (step + 1) / tc.warmup)
    return tc.lr * warm * (0.5 * (1 + math.cos(math.pi * min(step / tc.steps, 1.0))) * 0.9 + 0.1)


def check_train_config(tc: TrainConfig) -> list[str]:
    """Raise on settings that cannot train; return warnings for ones that train badly."""
    for name in ("length_pool", "accumulate", "batch", "steps", "warmup"):
        if getattr(tc, name) < 1:
            raise Pgt2mError(f"[train] {name} must be 1 or more, got {getattr(tc, name)}")
    if tc.loader_workers < 0:
        raise Pgt2mError(f"[train] loader_workers must be 0 or more, got {tc.loader_workers}")
    if tc.lr <= 0:
        raise Pgt2mError(f"[train] lr must be positive, got {tc.lr}")
    warnings = []
    if tc.steps < tc.warmup:
        peak = max(learning_rate(s, tc) for s in range(tc.steps))
        warnings.append(f"steps = {tc.steps} ends inside the warm-up (warmup = {tc.warmup}): the learning rate peaks at "
                        f"{peak:.2e}, not lr = {tc.lr:.2e} (lower warmup or raise steps)")
    return warnings


def diffusion_loss(net: torch.nn.Module, batch: Batch, t: torch.Tensor, noise: torch.Tensor, keep: torch.Tensor,
                   abar: torch.Tensor, velocity_weight: float, amp: Amp | bool = False) -> torch.Tensor:
    """x0 MSE over the valid frames (eq. 3) plus ``velocity_weight`` x the MSE of frame-to-frame
    differences (MDM's velocity term). ``t (B,)``, ``noise`` shaped like ``batch.x0``; the batch's
    fields are arrays or tensors on ``noise``'s device. ``amp``: the autocast (True: CPU bfloat16)."""
    if not isinstance(amp, Amp):
        amp = Amp("cpu", torch.bfloat16 if amp else None)
    x0, pad, text, sub_text, poses, frame_sub = (torch.as_tensor(getattr(batch, k), device=noise.device)
                                                  for k in ("x0", "pad", "text", "sub_text", "poses", "frame_sub"))
    a = abar[t][:, None, None]
    x_t = a.sqrt() * x0 + (1 - a).sqrt() * noise
    with amp.autocast():
        pred = net(x_t, t, text, sub_text, poses, frame_sub, keep, pad)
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


def parameters_sha256(model: torch.nn.Module) -> str:
    """A hash of every parameter and buffer, in order (equal on every rank of a healthy DDP run)."""
    h = hashlib.sha256()
    for key, value in model.state_dict().items():
        h.update(key.encode())
        h.update(value.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def read_resume(ckpt_path: Path, resume: bool) -> dict | None:
    """The checkpoint ``--resume`` continues from; a missing one is an error (a typo in ``--out``
    would otherwise start a fresh run)."""
    if not resume:
        return None
    if not ckpt_path.is_file():
        raise Pgt2mError(f"--resume: no checkpoint at {ckpt_path} (check --out / [train] out, or start without --resume)")
    return torch.load(ckpt_path, map_location="cpu", weights_only=False)


def prepared_sets(group: Group, corpus: Corpus, encoder: TextEncoder, memory_sha: str, mean: np.ndarray,
                  std: np.ndarray) -> tuple[TrainSet, TrainSet | None]:
    """The train and val sets; rank 0 builds the caches while the others wait, then they read them.
    None for val where the corpus has no val split (a small library)."""
    splits = ["train"] + (["val"] if has_split(corpus, "val") else [])
    if group.main:
        sets = [prepare(corpus, s, encoder, memory_sha, mean, std) for s in splits]
    group.barrier()
    if not group.main:
        sets = [prepare(corpus, s, encoder, memory_sha, mean, std) for s in splits]
    return sets[0], sets[1] if len(sets) > 1 else None


def train(config: RunConfig, resume: bool = False, init: Path | None = None, log=print) -> Path:
    """Train; returns the checkpoint path. ``init``: an exported model folder to start from (its
    weights, config and normalisation; a fresh optimiser and schedule), ignored when resuming.
    Only rank 0 logs."""
    tc, mc = config.train, config.model
    warnings = check_train_config(tc)
    ckpt_path = run_folder(tc.out) / "checkpoint.pt"
    # a resumed run keeps the shape and normalisation it started with (from --init or the config)
    state = read_resume(ckpt_path, resume)
    group = start_group(tc.device)
    device = group.device
    say = log if group.main else (lambda *a, **k: None)
    for w in warnings if group.main else []:
        print(f"warning: {w}", file=sys.stderr)
    init_model, init_meta = None, None
    if state is not None:
        mc = ModelConfig(**state["config"]["model"])
    elif init is not None:
        init_model, init_meta = load_exported(init)
        if init_model.cfg != mc:
            say(f"--init {init}: the model's own shape is used, not the config's [model]")
        mc = init_model.cfg
    amp = choose_amp(tc.precision, device)
    torch.set_num_threads(tc.threads)
    torch.manual_seed(tc.seed)  # the same initial weights on every rank (DDP also broadcasts rank 0's)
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
        init_record = {"id": init_meta["id"], "steps": init_meta["steps"], "minutes": init_meta.get("train_minutes") or 0.0,
                       # a model exported before this record is of the shipped family, trained on the shared corpus
                       "data": init_meta.get("data") or SHARED_DATA}
    if state is not None:
        mean, std = np.asarray(state["norm_mean"], np.float32), np.asarray(state["norm_std"], np.float32)
    memory_path = Path(os.path.expanduser(tc.memory)) if tc.memory else verify_file(MEMORY_ASSET)
    memory_sha = sha256_file(memory_path)
    train_set, val_set = prepared_sets(group, corpus, encoder, memory_sha, mean, std)
    corpus.release_motions()  # the sets read features from their cache from here on
    if val_set is None and group.main:
        print(f"warning: {corpus.folder} has no val split: no validation loss (a library of ten or more clips has one)",
              file=sys.stderr)
    retriever = Retriever(load_memory(memory_path, encoder_id=encoder.encoder_id)) if mc.use_pose else None

    model = (init_model if init_model is not None else PoseGuidedT2M(mc)).to(device)
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay, fused=True)
    scaler = torch.amp.GradScaler(device.type, enabled=amp.scaler)
    ema = EMA(model, tc.ema) if tc.ema > 0 else None
    step, history = 0, []
    if state is not None:
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        if state.get("scaler"):
            scaler.load_state_dict(state["scaler"])
        step, history = state["step"], state["history"]
        init_record = state.get("init")
        if ema is not None and state.get("ema"):
            ema.state, ema.updates = {k: v.to(device) for k, v in state["ema"].items()}, state["ema_updates"]
        say(f"resumed from {ckpt_path} at step {step}")
    data_record = corpus_data(corpus, init_record)
    net = torch.nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None) \
        if group.world > 1 else model
    torch.manual_seed(tc.seed + 1000 * group.rank + step)  # dropout masks: each rank (and each resume) its own
    abar = torch.tensor(DEFAULT_SCHEDULE.alphas_cumprod(), dtype=torch.float32, device=device)  # export records it
    n_params = sum(p.numel() for p in model.parameters())
    per_step = tc.batch * tc.accumulate * group.world
    say(f"model: {n_params / 1e6:.2f} M parameters ({amp.describe()}) on {device}"
        + (f" x {group.world} ranks" if group.world > 1 else "")
        + f"; {per_step} samples per step; train {len(train_set.features)} samples, val {len(val_set.features) if val_set else 0}")

    # a partial, not a closure: DataLoader workers started by spawn or forkserver pickle it
    batch_of = functools.partial(make_batch, retriever=retriever, max_frames=tc.max_frames, slots=mc.guide_slots,
                                 split_text=tc.split_text, random_selection=tc.random_selection,
                                 exclude_own=tc.exclude_own_clip, own_pose=tc.own_pose)

    def validate() -> float:
        """Validation loss of the weights that get exported (the EMA's, when there is one)."""
        probe = model
        if ema is not None:
            probe = PoseGuidedT2M(mc).to(device)
            probe.load_state_dict(ema.state)
        probe.eval()
        r = np.random.default_rng(12345)
        g = torch.Generator().manual_seed(12345)
        total = 0.0
        with torch.no_grad():
            for _ in range(tc.val_batches):
                b = batch_of(val_set, r.integers(0, len(val_set.features), tc.batch), r)
                t = torch.randint(0, DEFAULT_SCHEDULE.train_timesteps, (tc.batch,), generator=g).to(device)
                noise = torch.randn(b.x0.shape, generator=g).to(device)
                total += float(diffusion_loss(probe, b, t, noise, torch.ones(tc.batch, device=device), abar, tc.velocity_weight, amp))
        model.train()
        return total / tc.val_batches

    def save() -> None:
        with atomic_path(ckpt_path, suffix=".pt") as tmp:
            torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(), "scaler": scaler.state_dict(),
                        "step": step, "history": history,
                        "ema": ema.state if ema is not None else None, "ema_updates": ema.updates if ema is not None else 0,
                        "config": {"model": asdict(mc), "train": asdict(tc)}, "encoder_id": encoder.encoder_id,
                        "memory_sha256": memory_sha, "norm_mean": mean, "norm_std": std, "init": init_record,
                        "data": data_record, "world": group.world}, tmp)

    loader = torch.utils.data.DataLoader(
        StepBatches(train_set, batch_of, batch=tc.batch, pool=tc.length_pool, max_frames=tc.max_frames, seed=tc.seed,
                    rank=group.rank, first=step * tc.accumulate, last=tc.steps * tc.accumulate),
        batch_size=None, num_workers=tc.loader_workers, pin_memory=device.type == "cuda",
        persistent_workers=False)
    batches = iter(loader)
    start, seen, last = time.monotonic(), 0, time.monotonic()
    # training time of earlier runs (and of the model this one started from)
    minutes_before = history[-1]["minutes"] if history else (init_record["minutes"] if init_record else 0.0)
    running = own = None
    saved_at = step
    model.train()
    while step < tc.steps:
        lr = learning_rate(step, tc)
        for gp in opt.param_groups:
            gp["lr"] = lr
        opt.zero_grad(set_to_none=True)
        total = torch.zeros((), device=device)
        for k in range(tc.accumulate):
            micro, tensors = next(batches)
            b = Batch(**{name: v.to(device, non_blocking=True) for name, v in tensors.items()})
            t, keep, noise = step_noise(tc.seed, group.rank, micro, tuple(b.x0.shape), tc.cond_drop, device)
            # gradients are all-reduced once per optimiser step, on its last micro-batch
            sync = net.no_sync() if group.world > 1 and k < tc.accumulate - 1 else contextlib.nullcontext()
            with sync:
                loss = diffusion_loss(net, b, t, noise, keep, abar, tc.velocity_weight, amp) / tc.accumulate
                scaler.scale(loss).backward()
            total += loss.detach()
        scaler.unscale_(opt)
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        scaler.step(opt)
        scaler.update()
        if ema is not None:
            ema.update(model)
        step += 1
        seen += per_step
        value, mine = group.mean(total), float(total)
        running = value if running is None else 0.98 * running + 0.02 * value
        own = mine if own is None else 0.98 * own + 0.02 * mine
        now = time.monotonic()
        if group.main and (now - last > 10 or step == tc.steps):
            last = now
            sys.stderr.write(f"\rstep {step}/{tc.steps} loss {running:.4f} lr {lr:.2e} {seen / (now - start):.1f} samples/s ")
            sys.stderr.flush()
        entry = {"step": step, "loss": running, "minutes": minutes_before + (now - start) / 60}
        if step % tc.val_every == 0 or step == tc.steps:
            ranks = group.gather(own)  # every rank's own smoothed loss: the logged one is their mean
            if val_set is not None and group.main:
                entry["val_loss"] = validate()
            group.barrier()
            parts = f" (mean of {group.world} ranks: {', '.join(f'{x:.4f}' for x in ranks)})" if group.world > 1 else ""
            say(f"\nstep {step}: train {running:.4f}{parts}" + (f", val {entry['val_loss']:.4f}" if "val_loss" in entry else ""))
        if step % 50 == 0 or "val_loss" in entry:
            history.append(entry)
        out_of_time = group.decide(bool(tc.max_minutes) and (now - start) / 60 >= tc.max_minutes)
        if group.main and (step % tc.checkpoint_every == 0 or step == tc.steps or out_of_time):
            save()
            saved_at = step
        if out_of_time:
            say(f"\nstopped at step {step}: max_minutes={tc.max_minutes} reached (resume with --resume)")
            break
    if group.main and saved_at != step:
        save()
    check_same_parameters(group, model, say)
    group.close()
    return ckpt_path


def check_same_parameters(group: Group, model: torch.nn.Module, say) -> None:
    """End of a run: every rank must hold rank 0's parameters (DDP keeps them equal; a rank that
    drifted would export a model no other rank trained)."""
    hashes = group.gather(parameters_sha256(model))
    if len(set(hashes)) > 1:
        raise Pgt2mError(f"ranks ended with different parameters: {', '.join(h[:16] for h in hashes)}")
    say(f"parameters sha256 {hashes[0][:16]}" + (f", identical on all {group.world} ranks" if group.world > 1 else ""))


def corpus_data(corpus: Corpus, init_record: dict | None) -> dict:
    """What the model is trained on, for its manifest: the corpus's licence and attribution, and
    those of the model it was fine-tuned from."""
    data = corpus_licence(corpus.folder)
    if init_record is not None and init_record.get("data"):
        base = init_record["data"]
        data = {"licence": f"{data['licence']}; fine-tuned from {init_record['id']}: {base['licence']}",
                "attribution": f"{data['attribution']}; {base['attribution']}", "corpus": data["corpus"]}
    return data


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

