"""Where training runs: the device, the mixed precision it gets and the process group.

``--device auto|cpu|cuda[:N]``: under ``torchrun`` each process takes the GPU of its
``LOCAL_RANK`` (``cuda`` without an index), and the process group is ``nccl`` on GPUs, ``gloo``
on CPUs. Mixed precision: on CUDA bfloat16 autocast where the GPU supports it (Ampere and
later), else float16 with a gradient scaler (float16's narrow range underflows small
gradients); on a CPU bfloat16 autocast only where it has AMX tiles (without them it is slower
than float32). Master weights stay float32 everywhere.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import torch
import torch.distributed as dist

from ..errors import Pgt2mError

PRECISIONS = ("auto", "bf16", "fp16", "fp32")


def has_amx() -> bool:
    """Whether this CPU has AMX bfloat16 tiles (Linux ``/proc/cpuinfo``); elsewhere False."""
    try:
        return "amx_bf16" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


def resolve_device(spec: str, local_rank: int = 0, cuda_count: int | None = None) -> torch.device:
    """The device ``spec`` names for the process of ``local_rank``; ``cuda_count`` is the number of
    CUDA GPUs (default: what torch sees). ``auto`` is a GPU where there is one."""
    count = torch.cuda.device_count() if cuda_count is None else cuda_count
    match = re.fullmatch(r"(auto|cpu|cuda)(?::(\d+))?", spec)
    if match is None or (match[2] is not None and match[1] != "cuda"):
        raise Pgt2mError(f"--device {spec!r}: expected auto, cpu, cuda or cuda:N")
    kind = match[1]
    if kind == "auto":
        kind = "cuda" if count else "cpu"
    if kind == "cpu":
        return torch.device("cpu")
    if not count:
        build = "a CPU-only torch build" if torch.version.cuda is None else f"torch for CUDA {torch.version.cuda}, no GPU visible"
        raise Pgt2mError(f"--device {spec}: this machine has no CUDA GPU ({build}); use --device cpu")
    index = int(match[2]) if match[2] is not None else local_rank
    if index >= count:
        raise Pgt2mError(f"--device {spec}: GPU {index} asked for, this machine has {count} (cuda:0..cuda:{count - 1})")
    return torch.device("cuda", index)


@dataclass(frozen=True)
class Amp:
    """Autocast settings for one device: ``dtype`` None is plain float32; ``scaler`` says a
    gradient scaler is needed (float16)."""

    device_type: str = "cpu"
    dtype: torch.dtype | None = None

    @property
    def scaler(self) -> bool:
        return self.dtype == torch.float16

    def autocast(self) -> torch.autocast:
        return torch.autocast(self.device_type, dtype=self.dtype or torch.float32, enabled=self.dtype is not None)

    def describe(self) -> str:
        names = {torch.bfloat16: "bfloat16 autocast", torch.float16: "float16 autocast with a gradient scaler"}
        return names.get(self.dtype, "float32")


def choose_amp(precision: str, device: torch.device, bf16_supported: bool | None = None, amx: bool | None = None) -> Amp:
    """The :class:`Amp` for ``precision`` (``auto``, ``bf16``, ``fp16``, ``fp32``) on ``device``.
    ``bf16_supported`` (a GPU's) and ``amx`` (a CPU's) default to what this machine has."""
    if precision not in PRECISIONS:
        raise Pgt2mError(f"[train] precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if precision == "fp32":
        return Amp(device.type)
    if device.type == "cuda":
        if bf16_supported is None:
            bf16_supported = torch.cuda.is_bf16_supported()
        if precision == "bf16" and not bf16_supported:
            raise Pgt2mError("precision bf16: this GPU has no bfloat16; use fp16 or auto")
        wants_bf16 = precision == "bf16" or (precision == "auto" and bf16_supported)
        return Amp("cuda", torch.bfloat16 if wants_bf16 else torch.float16)
    if precision == "fp16":
        raise Pgt2mError("precision fp16 is for CUDA GPUs; on a CPU use bf16, fp32 or auto")
    wants_bf16 = precision == "bf16" or (precision == "auto" and (has_amx() if amx is None else amx))
    return Amp("cpu", torch.bfloat16 if wants_bf16 else None)


@dataclass(frozen=True)
class Group:
    """This process's place in the run: ``rank`` of ``world`` processes, on ``device``."""

    rank: int
    world: int
    device: torch.device

    @property
    def main(self) -> bool:
        return self.rank == 0

    def barrier(self) -> None:
        """Wait for every rank (rank 0 writing a cache the others then read)."""
        if self.world > 1:
            dist.barrier(**({"device_ids": [self.device.index]} if self.device.type == "cuda" else {}))

    def mean(self, value: torch.Tensor) -> float:
        """The mean of a scalar tensor across ranks (every rank gets it)."""
        value = value.detach().float().reshape(1).clone()  # all_reduce works in place: leave the caller's alone
        if self.world > 1:
            dist.all_reduce(value)
            value /= self.world
        return float(value)

    def decide(self, flag: bool) -> bool:
        """Rank 0's ``flag`` on every rank: one decision (e.g. out of time) that all follow, so no
        rank stops a step before the others and leaves them waiting in an all-reduce."""
        if self.world == 1:
            return flag
        value = torch.tensor([float(flag)], device=self.device)
        dist.broadcast(value, 0)
        return bool(value.item())

    def gather(self, item: object) -> list:
        """Every rank's ``item``, in rank order, on every rank."""
        if self.world == 1:
            return [item]
        out: list = [None] * self.world
        dist.all_gather_object(out, item)
        return out

    def close(self) -> None:
        if self.world > 1:
            dist.destroy_process_group()


def start_group(device_spec: str) -> Group:
    """Join the ``torchrun`` process group (``WORLD_SIZE`` > 1) with the backend the device needs,
    or stand alone."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    device = resolve_device(device_spec, local_rank)
    if device.type == "cuda":
        torch.cuda.set_device(device)
    if world == 1:
        return Group(0, 1, device)
    dist.init_process_group(backend_for(device), **({"device_id": device} if device.type == "cuda" else {}))
    return Group(dist.get_rank(), dist.get_world_size(), device)


def backend_for(device: torch.device) -> str:
    """``nccl`` between GPUs, ``gloo`` between CPU processes."""
    return "nccl" if device.type == "cuda" else "gloo"
