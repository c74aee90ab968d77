"""The masked model's training config: one TOML file with ``[vq]``, ``[model]`` and ``[train]``
tables (``configs/masked.toml``); unknown keys and wrong types are one-line errors."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from ..errors import Pgt2mError
from .network import TokenConfig
from .rvq import VQConfig


@dataclass(frozen=True)
class MaskedTrainConfig:
    # stage 1: the residual VQ-VAE (text-free, so the pose-guided model and its no-pose twin share it)
    vq_steps: int = 2000
    vq_batch: int = 64
    vq_frames: int = 64  # training crops, 3.2 s
    vq_lr: float = 3e-4
    vq_out: str = "runs/masked-vq"
    commit: float = 0.02  # commitment loss weight
    velocity_weight: float = 0.5  # L1 of frame-to-frame differences, against jitter
    # stage 2: the base and residual transformers, trained together
    steps: int = 4000
    batch: int = 64
    lr: float = 5e-4
    weight_decay: float = 0.01
    warmup: int = 200
    max_frames: int = 160  # training crops, 8 s (40 tokens)
    cond_drop: float = 0.1  # classifier-free guidance dropout
    own_pose: float = 0.5  # as the diffusion model's default config: learn to follow a picked pose
    out: str = "runs/masked-pose"
    # both stages
    max_minutes: float = 0.0  # stop (with a checkpoint) after this long; 0 = no limit
    seed: int = 0
    threads: int = 1
    val_every: int = 250
    val_batches: int = 8
    checkpoint_every: int = 250
    length_pool: int = 4  # batches grouped by length (model/loader.py)
    corpus: str = ""  # "" = the cached default corpus
    memory: str = ""  # "" = the shipped pose memory
    # ablations (paper Table 10)
    split_text: bool = True  # --no-split: retrieve with the whole caption
    random_selection: bool = True  # --no-random-selection: a fixed pose per cluster


@dataclass(frozen=True)
class MaskedRunConfig:
    vq: VQConfig = field(default_factory=VQConfig)
    model: TokenConfig = field(default_factory=TokenConfig)
    train: MaskedTrainConfig = field(default_factory=MaskedTrainConfig)


def _table(path: Path, name: str, cls: type, table: dict):
    types = {f.name: type(f.default) for f in fields(cls)}
    for key, value in table.items():
        want = types.get(key)
        if want is None:
            raise Pgt2mError(f"{path}: unknown [{name}] key {key!r}")
        ok = isinstance(value, want) or (want is float and isinstance(value, int) and not isinstance(value, bool))
        if not ok or (want is int and isinstance(value, bool)):
            raise Pgt2mError(f"{path}: [{name}] {key} = {value!r} should be a {want.__name__}")
    return cls(**table)


def load_masked_config(path: str | Path | None) -> MaskedRunConfig:
    """The config in ``path`` (None: the defaults)."""
    if path is None:
        return MaskedRunConfig()
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise Pgt2mError(f"{path}: cannot read the training config ({exc})") from None
    unknown = set(data) - {"vq", "model", "train"}
    if unknown:
        raise Pgt2mError(f"{path}: unknown tables {sorted(unknown)} (a masked config has [vq], [model], [train])")
    return MaskedRunConfig(*(_table(path, n, c, data.get(n, {}))
                             for n, c in (("vq", VQConfig), ("model", TokenConfig), ("train", MaskedTrainConfig))))
