"""Training batches assembled in DataLoader workers, each one a function of its step alone.

Crops and guide-pose retrieval (:func:`~.data.make_batch`) take a good share of a CPU step and
would leave a GPU waiting, so they run in worker processes ahead of the training loop. Every
micro-batch, and the timesteps and noise that go with it, is drawn from generators seeded by
``(seed, rank, micro-step)``: a resumed run sees exactly the batches an uninterrupted one would
have, whatever the number of workers, with no generator state to carry in the checkpoint.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import torch
from torch.utils.data import IterableDataset, get_worker_info

from .data import Batch, TrainSet


def length_sorted_batches(lengths: np.ndarray, batch: int, pool: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``pool`` batches ``(batch,)`` of uniformly drawn sample ids, grouped by their ``lengths (N,)``
    (frames after cropping), in random order.

    Each sample is drawn as often as with plain random batches, but a batch's members have
    similar lengths, so it pads less: a third fewer frames per step on the corpus (random batches
    of 32 almost always hold one full-length crop)."""
    idx = rng.integers(0, len(lengths), batch * pool)
    groups = idx[np.argsort(lengths[idx], kind="stable")].reshape(pool, batch)
    return [groups[k] for k in rng.permutation(pool)]


def step_rng(seed: int, rank: int, micro: int, stream: int) -> np.random.Generator:
    """The generator of one micro-step's ``stream`` (0: which samples, 1: crops and guides)."""
    return np.random.default_rng([seed, rank, micro, stream])


def step_noise(seed: int, rank: int, micro: int, shape: tuple[int, ...], cond_drop: float,
               device: torch.device) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Timesteps ``(B,)``, condition keep flags ``(B,)`` and noise ``shape`` of one micro-step,
    drawn on ``device``."""
    from ..sampling.schedule import TRAIN_TIMESTEPS

    g = torch.Generator(device=device).manual_seed(int(np.random.SeedSequence([seed, rank, micro, 2]).generate_state(1)[0]))
    b = shape[0]
    t = torch.randint(0, TRAIN_TIMESTEPS, (b,), generator=g, device=device)
    keep = (torch.rand(b, generator=g, device=device) >= cond_drop).float()
    return t, keep, torch.randn(shape, generator=g, device=device)


def as_tensors(batch: Batch) -> dict[str, torch.Tensor]:
    """A batch's arrays as tensors (what crosses from a worker to the loop, pinned for a GPU)."""
    return {k: torch.from_numpy(v) for k, v in vars(batch).items()}


class StepBatches(IterableDataset):
    """Micro-batches ``first .. last - 1`` of one rank as ``(micro, tensors)``; worker ``w`` of
    ``n`` makes every ``n``-th, and the DataLoader hands them out in step order."""

    def __init__(self, data: TrainSet, assemble: Callable[[TrainSet, np.ndarray, np.random.Generator], Batch], *,
                 batch: int, pool: int, max_frames: int, seed: int, rank: int, first: int, last: int):
        self.data, self.assemble = data, assemble
        self.batch, self.pool, self.seed, self.rank, self.first, self.last = batch, pool, seed, rank, first, last
        self.lengths = np.minimum(data.features.lengths, max_frames)

    def indices(self, micro: int) -> np.ndarray:
        """Sample ids of micro-batch ``micro``: one of the length-sorted pool it belongs to."""
        pool = length_sorted_batches(self.lengths, self.batch, self.pool, step_rng(self.seed, self.rank, micro // self.pool, 0))
        return pool[micro % self.pool]

    def __iter__(self) -> Iterator[tuple[int, dict[str, torch.Tensor]]]:
        info = get_worker_info()
        worker, workers = (info.id, info.num_workers) if info is not None else (0, 1)
        for micro in range(self.first + worker, self.last, workers):
            batch = self.assemble(self.data, self.indices(micro), step_rng(self.seed, self.rank, micro, 1))
            yield micro, as_tensors(batch)
