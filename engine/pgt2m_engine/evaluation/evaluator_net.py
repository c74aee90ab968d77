"""The evaluator's networks and their contrastive training (torch; training and export only).

Guo et al. 2022's layout on the motion side: a movement encoder (two stride-2 1-D convolutions, so
one vector per 4 frames) feeding a bidirectional GRU whose final states make the motion
embedding. On the text side Guo et al. run a BiGRU over GloVe word vectors, which cannot be had
here; we use the frozen MiniLM sentence embedding through an MLP instead (as TMR uses a frozen
language model), trained with a symmetric InfoNCE loss whose negatives skip near-duplicate texts
(TMR's filtering: the corpus repeats captions like "a person walks").
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn.utils.rnn import pack_padded_sequence

from ..atomic import atomic_path, write_text
from .metrics import r_precision


@dataclass(frozen=True)
class EvaluatorConfig:
    feature_dim: int = 136  # the 140-d motion features without the 4 foot contacts (as Guo et al.)
    text_dim: int = 384
    movement: int = 256
    hidden: int = 256
    text_hidden: int = 512
    embed: int = 256
    dropout: float = 0.2
    max_frames: int = 200
    batch: int = 64
    lr: float = 5e-4
    epochs: int = 25
    temperature: float = 0.07
    duplicate_cosine: float = 0.95  # texts this close to the positive are not negatives
    seed: int = 0
    threads: int = 2


class MotionEncoder(nn.Module):
    def __init__(self, cfg: EvaluatorConfig):
        super().__init__()
        self.movement = nn.Sequential(
            nn.Conv1d(cfg.feature_dim, cfg.movement, 4, 2, 1), nn.Dropout(cfg.dropout), nn.LeakyReLU(0.2),
            nn.Conv1d(cfg.movement, cfg.movement, 4, 2, 1), nn.Dropout(cfg.dropout), nn.LeakyReLU(0.2),
        )
        self.gru = nn.GRU(cfg.movement, cfg.hidden, batch_first=True, bidirectional=True)
        self.out = nn.Sequential(nn.Linear(2 * cfg.hidden, cfg.hidden), nn.LeakyReLU(0.2), nn.Linear(cfg.hidden, cfg.embed))

    def forward(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        """``x (B, T, F)`` normalised features -> unit embeddings ``(B, E)``; ``lengths (B,)`` in frames."""
        h = self.movement(x.transpose(1, 2)).transpose(1, 2)  # (B, T/4, M)
        if lengths is None:
            _, last = self.gru(h)
        else:
            steps = torch.clamp(lengths // 4, 1, h.shape[1])
            _, last = self.gru(pack_padded_sequence(h, steps, batch_first=True, enforce_sorted=False))
        return nn.functional.normalize(self.out(torch.cat([last[0], last[1]], dim=-1)), dim=-1)


class TextEncoder(nn.Module):
    def __init__(self, cfg: EvaluatorConfig):
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(cfg.text_dim, cfg.text_hidden), nn.LeakyReLU(0.2), nn.Dropout(cfg.dropout),
                                 nn.Linear(cfg.text_hidden, cfg.embed))

    def forward(self, emb: torch.Tensor) -> torch.Tensor:
        """``emb (B, 384)`` MiniLM sentence embeddings -> unit embeddings ``(B, E)``."""
        return nn.functional.normalize(self.mlp(emb), dim=-1)


@dataclass
class PairSet:
    """Motions ``features[i] (T_i, F)`` (normalised) with caption ids ``captions[i]`` into
    ``caption_emb (C, 384)``."""

    features: list[np.ndarray]
    captions: list[list[int]]
    caption_emb: np.ndarray


def _batch(data: PairSet, idx: np.ndarray, rng: np.random.Generator, max_frames: int, crop: bool):
    crops = []
    for i in idx:
        f = data.features[i]
        start = int(rng.integers(0, len(f) - max_frames + 1)) if crop and len(f) > max_frames else 0
        crops.append(f[start : start + max_frames])
    x = np.zeros((len(idx), max(len(c) for c in crops), crops[0].shape[1]), np.float32)
    for b, c in enumerate(crops):
        x[b, : len(c)] = c
    caps = np.array([data.captions[i][int(rng.integers(len(data.captions[i])))] for i in idx])
    return torch.from_numpy(x), torch.tensor([len(c) for c in crops]), torch.from_numpy(data.caption_emb[caps]), caps


def contrastive_loss(m: torch.Tensor, t: torch.Tensor, text_raw: torch.Tensor, cfg: EvaluatorConfig) -> torch.Tensor:
    """Symmetric InfoNCE over ``m, t (B, E)``; near-duplicate texts are masked out as negatives."""
    logits = m @ t.T / cfg.temperature
    raw = nn.functional.normalize(text_raw, dim=-1)
    dup = (raw @ raw.T > cfg.duplicate_cosine) & ~torch.eye(len(m), dtype=torch.bool)
    logits = logits.masked_fill(dup, float("-inf"))
    target = torch.arange(len(m))
    return 0.5 * (nn.functional.cross_entropy(logits, target) + nn.functional.cross_entropy(logits.T, target))


def embed_pairs(motion: MotionEncoder, text: TextEncoder, data: PairSet, rng: np.random.Generator, max_frames: int,
                batch: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Embeddings of every motion and one random caption each: ``(N, E), (N, E)``."""
    motion.eval(), text.eval()
    ms, ts = [], []
    with torch.no_grad():
        for a in range(0, len(data.features), batch):
            x, lengths, emb, _ = _batch(data, np.arange(a, min(a + batch, len(data.features))), rng, max_frames, crop=False)
            ms.append(motion(x, lengths).numpy())
            ts.append(text(emb).numpy())
    motion.train(), text.train()
    return np.concatenate(ms), np.concatenate(ts)


def train_evaluator(train: PairSet, val: PairSet, cfg: EvaluatorConfig, log=print) -> tuple[MotionEncoder, TextEncoder, list[dict]]:
    """Train both encoders; keeps the epoch with the best validation R-precision (mean of top-1/2/3:
    top-3 alone saturates near 1 on this corpus)."""
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    motion, text = MotionEncoder(cfg), TextEncoder(cfg)
    params = list(motion.parameters()) + list(text.parameters())
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=0.01)
    per_epoch = len(train.features) // cfg.batch
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, cfg.lr, total_steps=cfg.epochs * per_epoch, pct_start=0.1)
    best, best_state, history = -1.0, None, []
    t0 = time.monotonic()
    for epoch in range(cfg.epochs):
        order = rng.permutation(len(train.features))
        total = 0.0
        for s in range(per_epoch):
            x, lengths, emb, _ = _batch(train, order[s * cfg.batch : (s + 1) * cfg.batch], rng, cfg.max_frames, crop=True)
            loss = contrastive_loss(motion(x, lengths), text(emb), emb, cfg)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(params, 1.0)
            opt.step()
            sched.step()
            total += loss.item()
        m, t = embed_pairs(motion, text, val, np.random.default_rng(123), cfg.max_frames)
        top = r_precision(t, m, np.random.default_rng(123))
        entry = {"epoch": epoch + 1, "loss": total / per_epoch, "val_r_precision": [float(v) for v in top],
                 "minutes": (time.monotonic() - t0) / 60}
        history.append(entry)
        log(f"epoch {epoch + 1}: loss {entry['loss']:.3f}, val R-precision top-1/2/3 "
            f"{top[0]:.3f}/{top[1]:.3f}/{top[2]:.3f} ({entry['minutes']:.1f} min)")
        if top.mean() > best:
            best = float(top.mean())
            best_state = ({k: v.clone() for k, v in motion.state_dict().items()}, {k: v.clone() for k, v in text.state_dict().items()})
    motion.load_state_dict(best_state[0])
    text.load_state_dict(best_state[1])
    return motion.eval(), text.eval(), history


def export_evaluator(motion: MotionEncoder, text: TextEncoder, cfg: EvaluatorConfig, meta: dict, out: Path) -> None:
    """``motion_encoder.onnx`` (one motion ``(1, T, F)`` per call, any T >= 4), ``text_encoder.onnx``
    (``(B, 384)``) and ``evaluator.json`` (config, training history, the data it saw)."""
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "motion_encoder.onnx", suffix=".onnx") as tmp:
        torch.onnx.export(motion, (torch.zeros(1, 40, cfg.feature_dim),), str(tmp), input_names=["features"],
                          output_names=["embedding"], dynamic_axes={"features": {1: "frames"}}, opset_version=17, dynamo=False)
    with atomic_path(out / "text_encoder.onnx", suffix=".onnx") as tmp:
        torch.onnx.export(text, (torch.zeros(2, cfg.text_dim),), str(tmp), input_names=["text"], output_names=["embedding"],
                          dynamic_axes={"text": {0: "batch"}}, opset_version=17, dynamo=False)
    write_text(out / "evaluator.json", json.dumps({"config": asdict(cfg)} | meta, indent=1) + "\n")


def pair_set(split: str) -> tuple[PairSet, dict, tuple[np.ndarray, np.ndarray]]:
    """The corpus split as evaluator pairs, a record of what it holds, and the corpus's feature
    mean and std the motions were normalised with."""
    import hashlib

    from ..assets import sha256_file, verify_file
    from ..corpus.build import Corpus
    from ..memory.default import MEMORY_ASSET
    from ..model.data import prepare
    from ..text.encoder import get_encoder

    corpus = Corpus()
    with np.load(corpus.folder / "norm.npz") as norm:
        mean, std = norm["mean"], norm["std"]
    data = prepare(corpus, split, get_encoder(), sha256_file(verify_file(MEMORY_ASSET)), mean, std)
    clips = sorted({c for s in data.clips for c in s})
    record = {"corpus_build_sha1": hashlib.sha1((corpus.folder / "build.json").read_bytes()).hexdigest(), "split": split,
              "samples": len(data.features), "source_clips": clips}
    return PairSet([f[:, :-4] for f in data.features], data.captions, data.caption_emb), record, (mean, std)


def build_evaluator(out: Path, cfg: EvaluatorConfig = EvaluatorConfig(), log=print) -> Path:
    """Train on the corpus's train split (model selection on val; test is never seen) and export."""
    train, seen, (mean, std) = pair_set("train")
    val, val_seen, _ = pair_set("val")
    log(f"evaluator: train {len(train.features)} motions ({len(seen['source_clips'])} clips), val {len(val.features)}")
    motion, text, history = train_evaluator(train, val, cfg, log)
    export_evaluator(motion, text, cfg, {"trained_on": seen, "selected_on": {k: v for k, v in val_seen.items() if k != "source_clips"},
                                         "history": history}, out)
    with atomic_path(out / "norm.npz", suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, mean=mean, std=std)
    return out
