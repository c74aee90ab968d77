"""``pgt2m train --base masked``: train the residual VQ-VAE, then the token transformers.

Stage ``vq``: reconstruction (smooth L1 on the standardised features plus an L1 of their
frame-to-frame differences) and the commitment loss, on short crops; the codebooks learn by
moving averages (:mod:`.rvq`). Stage ``tokens``: with the VQ-VAE frozen, every batch's crops are
tokenised and the base transformer learns to fill masked base codes (MoMask: a cosine-scheduled
share of the tokens masked, 80 % of them by the mask id, 10 % by a random code, 10 % kept; cross
entropy on them), the residual transformer a random residual layer from the layers below it.
Batches, guide-pose draws, classifier-free condition dropout and ``own_pose`` come from the
diffusion model's data pipeline (:func:`~..model.data.make_batch`, :class:`~..model.loader.StepBatches`).

Checkpoints are written atomically every ``checkpoint_every`` steps and at the end (or when
``max_minutes`` runs out); ``resume`` continues from the last one. A resumed run sees the batches
an uninterrupted one would (they are functions of the step), and the masking draws are seeded by
the step too. One thread by default: these runs share the machine.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch

from ..assets import sha256_file, verify_file
from ..atomic import atomic_path
from ..corpus.build import Corpus
from ..errors import Pgt2mError
from ..memory.default import MEMORY_ASSET
from ..memory.retrieve import Retriever
from ..memory.store import load_memory
from ..model.data import Batch, TrainSet, make_batch, prepare
from ..model.loader import StepBatches
from ..model.train import corpus_data, learning_rate, read_resume, run_folder
from ..text.encoder import TextEncoder
from .config import MaskedRunConfig, MaskedTrainConfig
from .network import MaskedT2M, TokenConfig
from .rvq import ResidualVQVAE, VQConfig
from .tokens import padded_frames, token_pad, token_weights


@dataclass
class Data:
    """What both stages train from: the sets, the retriever (None without pose guidance) and the
    facts a checkpoint records."""

    train: TrainSet
    val: TrainSet
    retriever: Retriever | None
    record: dict  # encoder id, memory hash, normalisation, data licence


def open_data(tc: MaskedTrainConfig, use_pose: bool) -> Data:
    """The corpus's train and val sets (cached next to the corpus, shared with the diffusion
    model's training), normalised by the corpus's statistics."""
    corpus = Corpus(os.path.expanduser(tc.corpus) if tc.corpus else None)
    with np.load(corpus.folder / "norm.npz") as norm:
        mean, std = norm["mean"], norm["std"]
    encoder = TextEncoder(threads=tc.threads)
    memory_path = Path(os.path.expanduser(tc.memory)) if tc.memory else verify_file(MEMORY_ASSET)
    memory_sha = sha256_file(memory_path)
    sets = [prepare(corpus, split, encoder, memory_sha, mean, std) for split in ("train", "val")]
    corpus.release_motions()
    retriever = Retriever(load_memory(memory_path, encoder_id=encoder.encoder_id)) if use_pose else None
    record = {"encoder_id": encoder.encoder_id, "memory_sha256": memory_sha, "norm_mean": mean, "norm_std": std,
              "data": corpus_data(corpus, None)}
    return Data(sets[0], sets[1], retriever, record)


def _tensors(batch: Batch) -> dict[str, torch.Tensor]:
    """A batch padded to whole tokens, with per-token weights and padding: ``x0 (B, 4T, 140)``,
    ``valid (B, T)``, ``token_sub (B, T, S)``, ``tpad (B, T)`` and the conditions."""
    x0, pad = padded_frames(batch.x0, batch.pad)
    frame_sub, _ = padded_frames(batch.frame_sub)
    tpad = token_pad(pad)
    return {"x0": torch.from_numpy(x0), "valid": torch.from_numpy(~tpad).float(), "tpad": torch.from_numpy(tpad),
            "token_sub": torch.from_numpy(token_weights(frame_sub)), "text": torch.from_numpy(batch.text),
            "sub_text": torch.from_numpy(batch.sub_text), "poses": torch.from_numpy(batch.poses),
            "slot_mask": torch.from_numpy((batch.frame_sub.sum(axis=1) > 0).astype(np.float32))}


def vq_loss(vq: ResidualVQVAE, t: dict[str, torch.Tensor], tc: MaskedTrainConfig) -> tuple[torch.Tensor, float]:
    """Training loss and the plain reconstruction MSE (what validation reports)."""
    recon, _, commit = vq(t["x0"], t["valid"])
    valid = t["valid"].repeat_interleave(4, dim=1)[..., None]
    n = valid.sum() * recon.shape[-1] + 1e-9
    rec = (torch.nn.functional.smooth_l1_loss(recon, t["x0"], reduction="none") * valid).sum() / n
    dv = valid[:, 1:] * valid[:, :-1]
    vel = ((recon.diff(dim=1) - t["x0"].diff(dim=1)).abs() * dv).sum() / (dv.sum() * recon.shape[-1] + 1e-9)
    mse = float((((recon - t["x0"]) ** 2) * valid).sum().detach() / n)
    return rec + tc.velocity_weight * vel + tc.commit * commit, mse


def mask_base(codes: torch.Tensor, valid: torch.Tensor, k: int, g: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """MoMask's masking of base codes ``(B, T)``: each sample masks a share ``cos(u * pi / 2)``,
    ``u ~ U(0, 1)``, of its valid tokens (at least one); masked positions get the mask id ``k``
    (80 %), a random code (10 %) or keep theirs (10 %). Returns the inputs and the masked flags."""
    b, t = codes.shape
    ratio = torch.cos(torch.rand(b, generator=g) * math.pi / 2)
    score = torch.rand(b, t, generator=g).masked_fill(valid < 0.5, 2.0)
    rank = score.argsort(dim=1).argsort(dim=1)  # 0 = lowest score
    count = torch.clamp((ratio * valid.sum(1)).ceil(), min=1)
    masked = (rank < count[:, None]) & (valid > 0.5)
    r = torch.rand(b, t, generator=g)
    inputs = torch.where(masked & (r < 0.8), torch.full_like(codes, k), codes)
    inputs = torch.where(masked & (r >= 0.8) & (r < 0.9), torch.randint(0, k, (b, t), generator=g), inputs)
    return inputs, masked


def token_losses(net: MaskedT2M, vq: ResidualVQVAE, t: dict[str, torch.Tensor], keep: torch.Tensor,
                 g: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, float, float]:
    """Cross entropies of the base (masked positions) and residual (valid positions of a random
    layer ``1..Q-1``) predictions, and their accuracies."""
    codes = vq.encode(t["x0"])  # (B, T, Q)
    k, q = net.codes, net.code_layers
    f_pose = net.pose_feature(t["poses"], t["slot_mask"])
    cond = (t["text"], t["sub_text"], f_pose, t["token_sub"], keep)
    inputs, masked = mask_base(codes[..., 0], t["valid"], k, g)
    logits = net.base(inputs, *cond, t["tpad"])
    ce = torch.nn.functional.cross_entropy(logits[masked], codes[..., 0][masked])
    acc = float((logits[masked].argmax(-1) == codes[..., 0][masked]).float().mean())
    layer = torch.randint(1, q, (codes.shape[0],), generator=g)
    target = codes.gather(2, layer[:, None, None].expand(-1, codes.shape[1], 1))[..., 0]
    rlogits = net.residual(codes, layer, *cond, t["tpad"])
    valid = t["valid"] > 0.5
    rce = torch.nn.functional.cross_entropy(rlogits[valid], target[valid])
    racc = float((rlogits[valid].argmax(-1) == target[valid]).float().mean())
    return ce, rce, acc, racc


class Loop:
    """The shared loop of both stages: learning rate, clipping, logging, validation, checkpoints."""

    def __init__(self, tc: MaskedTrainConfig, steps: int, lr: float, ckpt: Path, state: dict | None, params, log):
        self.tc, self.steps, self.ckpt, self.log = tc, steps, ckpt, log
        self.sched = replace(tc, steps=steps, lr=lr)  # learning_rate reads steps, lr, warmup
        self.opt = torch.optim.AdamW(params, lr=lr, weight_decay=tc.weight_decay)
        self.step, self.history = 0, []
        if state is not None:
            self.opt.load_state_dict(state["optimizer"])
            self.step, self.history = state["step"], state["history"]
            log(f"resumed from {ckpt} at step {self.step}")
        self.minutes_before = self.history[-1]["minutes"] if self.history else 0.0

    def run(self, batches, loss_fn, validate, save) -> None:
        start, last, running, first = time.monotonic(), 0.0, None, self.step
        params = [p for group in self.opt.param_groups for p in group["params"]]
        while self.step < self.steps:
            for group in self.opt.param_groups:
                group["lr"] = learning_rate(self.step, self.sched)
            micro, tensors = next(batches)
            self.opt.zero_grad(set_to_none=True)
            loss, shown = loss_fn(micro, tensors)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, 1.0)
            self.opt.step()
            self.step += 1
            running = shown if running is None else {k: 0.98 * running[k] + 0.02 * v for k, v in shown.items()}
            now = time.monotonic()
            if now - last > 10:
                last = now
                rate = (self.step - first) / (now - start)
                sys.stderr.write(f"\rstep {self.step}/{self.steps} " + " ".join(f"{k} {v:.4f}" for k, v in running.items())
                                 + f" {rate:.2f} steps/s ")
                sys.stderr.flush()
            entry = {"step": self.step, **running, "minutes": self.minutes_before + (now - start) / 60}
            if self.step % self.tc.val_every == 0 or self.step == self.steps:
                entry["val"] = validate()
                self.log(f"\nstep {self.step}: " + " ".join(f"{k} {v:.4f}" for k, v in running.items())
                         + " | val " + " ".join(f"{k} {v:.4f}" for k, v in entry["val"].items()))
            if self.step % 50 == 0 or "val" in entry:
                self.history.append(entry)
            out_of_time = bool(self.tc.max_minutes) and (now - start) / 60 >= self.tc.max_minutes
            if self.step % self.tc.checkpoint_every == 0 or self.step == self.steps or out_of_time:
                self.save(save)
            if out_of_time:
                self.log(f"\nstopped at step {self.step}: max_minutes={self.tc.max_minutes} reached (resume with --resume)")
                return

    def save(self, extra) -> None:
        with atomic_path(self.ckpt, suffix=".pt") as tmp:
            torch.save({"optimizer": self.opt.state_dict(), "step": self.step, "history": self.history, **extra()}, tmp)


def _batches(data: TrainSet, tc: MaskedTrainConfig, retriever, slots: int, batch: int, frames: int, first: int, steps: int):
    assemble = functools.partial(make_batch, retriever=retriever, max_frames=frames, slots=slots, split_text=tc.split_text,
                                 random_selection=tc.random_selection, own_pose=tc.own_pose)
    for micro, b in StepBatches(data, assemble, batch=batch, pool=tc.length_pool, max_frames=frames, seed=tc.seed,
                                rank=0, first=first, last=steps):
        yield micro, _tensors(Batch(**{k: v.numpy() for k, v in b.items()}))


def _val_batches(data: TrainSet, retriever, slots: int, batch: int, frames: int, count: int):
    """The same ``count`` validation batches every time (fixed generator)."""
    r = np.random.default_rng(12345)
    return [_tensors(make_batch(data, r.integers(0, len(data.features), batch), r, retriever, max_frames=frames, slots=slots))
            for _ in range(count)]


def train_vq(config: MaskedRunConfig, resume: bool = False, log=print) -> Path:
    """Stage 1; returns the checkpoint path (``[train] vq_out``/checkpoint.pt)."""
    tc = config.train
    ckpt = run_folder(tc.vq_out) / "checkpoint.pt"
    state = read_resume(ckpt, resume)
    vc = VQConfig(**state["config"]["vq"]) if state else config.vq
    torch.set_num_threads(tc.threads)
    torch.manual_seed(tc.seed)
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    data = open_data(tc, use_pose=False)
    if state:
        data.record.update(norm_mean=state["norm_mean"], norm_std=state["norm_std"])
    vq = ResidualVQVAE(vc)
    if state:
        vq.load_state_dict(state["vq"])
    loop = Loop(tc, tc.vq_steps, tc.vq_lr, ckpt, state, vq.parameters(), log)
    log(f"residual VQ-VAE: {sum(p.numel() for p in vq.parameters()) / 1e6:.2f} M parameters, {vc.layers} x {vc.codes} codes; "
        f"train {len(data.train.features)} samples, val {len(data.val.features)}")
    val = _val_batches(data.val, None, 1, tc.vq_batch, tc.vq_frames, tc.val_batches)
    torch.manual_seed(tc.seed + loop.step)  # quantiser dropout and code restarts: each resume its own

    def loss_fn(micro, t):
        loss, mse = vq_loss(vq, t, tc)
        return loss, {"loss": float(loss), "mse": mse}

    @torch.no_grad()
    def validate() -> dict:
        vq.eval()
        mse = [vq_loss(vq, t, tc)[1] for t in val]
        used = [len(torch.unique(torch.cat([vq(t["x0"], t["valid"])[1][..., q].flatten() for t in val]))) for q in range(vc.layers)]
        vq.train()
        return {"mse": float(np.mean(mse)), **{f"codes_used_{q}": float(u) for q, u in enumerate(used)}}

    def extra() -> dict:
        return {"vq": vq.state_dict(), "config": {"vq": asdict(vc), "train": asdict(tc)}, **data.record}

    vq.train()
    loop.run(_batches(data.train, tc, None, 1, tc.vq_batch, tc.vq_frames, loop.step, tc.vq_steps), loss_fn, validate, extra)
    return ckpt


def train_tokens(config: MaskedRunConfig, resume: bool = False, log=print) -> Path:
    """Stage 2 on the stage-1 checkpoint at ``[train] vq_out``; returns the checkpoint path
    (``[train] out``/checkpoint.pt). The checkpoint carries the VQ-VAE, so export needs only it."""
    tc = config.train
    ckpt = run_folder(tc.out) / "checkpoint.pt"
    state = read_resume(ckpt, resume)
    vq_ckpt = run_folder(tc.vq_out) / "checkpoint.pt"
    if state is None and not vq_ckpt.is_file():
        raise Pgt2mError(f"no VQ-VAE checkpoint at {vq_ckpt}: train stage vq first (pgt2m train --base masked --stage vq)")
    vq_state = state["vq_checkpoint"] if state else torch.load(vq_ckpt, map_location="cpu", weights_only=False)
    vc = VQConfig(**vq_state["config"]["vq"])
    mc = TokenConfig(**state["config"]["model"]) if state else config.model
    torch.set_num_threads(tc.threads)
    torch.manual_seed(tc.seed)
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    data = open_data(tc, use_pose=mc.use_pose)
    if vq_state["memory_sha256"] != data.record["memory_sha256"] and mc.use_pose:
        log("warning: the VQ-VAE was trained with another pose memory (it reads no poses, so this only records it)")
    # the tokens are the VQ-VAE's: its normalisation, whatever this corpus's statistics
    data.record.update(norm_mean=vq_state["norm_mean"], norm_std=vq_state["norm_std"])
    vq = ResidualVQVAE(vc)
    vq.load_state_dict(vq_state["vq"])
    vq.eval()
    net = MaskedT2M(mc, vc.codes, vc.layers)
    if state:
        net.load_state_dict(state["model"])
    loop = Loop(tc, tc.steps, tc.lr, ckpt, state, net.parameters(), log)
    log(f"token transformers: {sum(p.numel() for p in net.parameters()) / 1e6:.2f} M parameters "
        f"({'with' if mc.use_pose else 'without'} pose guidance); train {len(data.train.features)} samples")
    val = _val_batches(data.val, data.retriever, mc.guide_slots, tc.batch, tc.max_frames, tc.val_batches)
    torch.manual_seed(tc.seed + loop.step)

    def loss_fn(micro, t):
        g = torch.Generator().manual_seed(int(np.random.SeedSequence([tc.seed, micro, 3]).generate_state(1)[0]))
        keep = (torch.rand(t["x0"].shape[0], generator=g) >= tc.cond_drop).float()
        ce, rce, acc, racc = token_losses(net, vq, t, keep, g)
        return ce + rce, {"base_ce": float(ce), "res_ce": float(rce), "base_acc": acc}

    @torch.no_grad()
    def validate() -> dict:
        net.eval()
        g = torch.Generator().manual_seed(54321)
        rows = [token_losses(net, vq, t, torch.ones(t["x0"].shape[0]), g) for t in val]
        net.train()
        return {k: float(np.mean([float(r[i]) for r in rows])) for i, k in enumerate(("base_ce", "res_ce", "base_acc", "res_acc"))}

    def extra() -> dict:
        return {"model": net.state_dict(), "config": {"model": asdict(mc), "vq": asdict(vc), "train": asdict(tc)},
                "vq_checkpoint": {k: vq_state[k] for k in ("vq", "config", "step", "history", "norm_mean", "norm_std",
                                                             "memory_sha256", "encoder_id")},
                **data.record}

    net.train()
    loop.run(_batches(data.train, tc, data.retriever, mc.guide_slots, tc.batch, tc.max_frames, loop.step, tc.steps),
             loss_fn, validate, extra)
    return ckpt
