"""``pgt2m train --config FILE``: train the denoiser (needs the 'train' extra: torch)."""

from __future__ import annotations

import argparse
import os

from ..errors import Pgt2mError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train the pose-guided motion diffusion model",
                       description="Train on the corpus (pgt2m data build) with the pose memory, on a CPU or a GPU. "
                       "Under torchrun, data-parallel over its processes (DDP: nccl on GPUs, gloo on CPUs; docs/training.md). "
                       "Ablations: the paper's Table 5 and the MDM baseline.")
    p.add_argument("--config", help="TOML config with [model] and [train] tables (see configs/default.toml)")
    p.add_argument("--resume", action="store_true", help="continue from the run folder's checkpoint")
    p.add_argument("--init", metavar="MODEL_DIR", help="start from an exported model folder (e.g. assets/model): "
                   "fine-tune it with a fresh optimiser and schedule; its own [model] shape is used")
    p.add_argument("--out", help="run folder (overrides [train] out; relative to the current folder)")
    p.add_argument("--corpus", help="corpus folder, e.g. your library's (pgt2m data build --bvh DIR --captions FILE --out DIR)")
    p.add_argument("--memory", help="pose memory file to train with (pgt2m memory build --out FILE); default the shipped one")
    p.add_argument("--steps", type=int, help="override [train] steps")
    p.add_argument("--max-minutes", type=float, help="override [train] max_minutes")
    p.add_argument("--device", help="auto (a GPU where there is one), cpu, cuda (under torchrun: each process its "
                   "LOCAL_RANK's GPU) or cuda:N; overrides [train] device")
    p.add_argument("--batch", type=int, help="samples per micro-batch and process; overrides [train] batch")
    p.add_argument("--lr", type=float, help="peak learning rate; overrides [train] lr")
    p.add_argument("--accumulate", type=int, help="micro-batches per optimiser step (a larger effective batch "
                   "in the same memory); overrides [train] accumulate")
    p.add_argument("--workers", type=int, help="DataLoader processes assembling batches (0: in the training loop); "
                   "overrides [train] loader_workers")
    p.add_argument("--precision", help="auto, bf16, fp16 (GPUs) or fp32; overrides [train] precision (auto: bf16 on GPUs "
                   "that have it and on AMX CPUs, fp16 on older GPUs, else fp32)")
    p.add_argument("--threads", type=int, help="override [train] threads")
    p.add_argument("--no-pose", action="store_true", help="no guide poses: the plain MDM-style baseline")
    p.add_argument("--no-split", action="store_true", help="retrieve with the whole text instead of sub-actions")
    p.add_argument("--no-temporal-encoder", action="store_true", help="guide poses concatenated + linear")
    p.add_argument("--no-random-selection", action="store_true", help="a fixed pose per cluster")
    p.add_argument("--base", default="diffusion", help="diffusion (default) or masked: the MoMask-style token model "
                   "(docs/masked.md; its config: configs/masked.toml)")
    p.add_argument("--stage", default="all", help="masked only: vq (the residual VQ-VAE), tokens (the transformers, "
                   "on the VQ-VAE at [train] vq_out) or all (default)")
    p.set_defaults(func=run)
    register_export(sub)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace
    from pathlib import Path

    if args.base == "masked":
        return _run_masked(args)
    if args.base != "diffusion":
        raise Pgt2mError(f"--base {args.base!r}: use diffusion or masked")

    from ..model.train import RunConfig, load_config, train, with_ablation

    config = with_ablation(load_config(args.config), no_pose=args.no_pose, no_split=args.no_split,
                           no_temporal=args.no_temporal_encoder, no_random=args.no_random_selection)
    # paths given on the command line are the shell's (a config's relative out is under the cache)
    overrides = {k: str(Path(getattr(args, k)).resolve()) for k in ("out", "corpus", "memory") if getattr(args, k) is not None}
    overrides.update({k: v for k, v in (("steps", args.steps), ("max_minutes", args.max_minutes),
                                        ("precision", args.precision), ("threads", args.threads), ("device", args.device),
                                        ("batch", args.batch), ("lr", args.lr), ("accumulate", args.accumulate),
                                        ("loader_workers", args.workers)) if v is not None})
    config = RunConfig(model=config.model, train=replace(config.train, **overrides))
    path = train(config, resume=args.resume, init=Path(args.init) if args.init else None)
    if os.environ.get("RANK", "0") == "0":  # one line for a torchrun run, not one per process
        print(f"checkpoint: {path}")
    return 0


def _run_masked(args: argparse.Namespace) -> int:
    """``--base masked``: the stages of :mod:`pgt2m_engine.masked.train`."""
    from dataclasses import replace
    from pathlib import Path

    from ..masked.config import MaskedRunConfig, load_masked_config
    from ..masked.train import train_tokens, train_vq

    if args.stage not in ("vq", "tokens", "all"):
        raise Pgt2mError(f"--stage {args.stage!r}: use vq, tokens or all")
    unsupported = [flag for flag, value in (("--init", args.init), ("--device", args.device), ("--accumulate", args.accumulate),
                                            ("--workers", args.workers), ("--precision", args.precision)) if value is not None]
    if unsupported:
        raise Pgt2mError(f"{', '.join(unsupported)}: not for --base masked (one CPU process, float32)")
    config = load_masked_config(args.config)
    overrides = {k: str(Path(getattr(args, k)).resolve()) for k in ("out", "corpus", "memory") if getattr(args, k) is not None}
    overrides.update({k: v for k, v in (("steps", args.steps), ("max_minutes", args.max_minutes), ("threads", args.threads),
                                        ("batch", args.batch), ("lr", args.lr)) if v is not None})
    overrides.update({k: False for k, flag in (("split_text", args.no_split), ("random_selection", args.no_random_selection)) if flag})
    model = replace(config.model, **{k: False for k, flag in (("use_pose", args.no_pose),
                                                             ("temporal_encoder", args.no_temporal_encoder)) if flag})
    config = MaskedRunConfig(config.vq, model, replace(config.train, **overrides))
    if args.stage in ("vq", "all"):
        print(f"checkpoint: {train_vq(config, resume=args.resume and args.stage == 'vq')}")
    if args.stage in ("tokens", "all"):
        print(f"checkpoint: {train_tokens(config, resume=args.resume)}")
    return 0


def register_export(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export-model", help="export a training checkpoint to ONNX (assets/model, or a model folder)",
                       description="Write denoiser.onnx, pose_encoder.onnx and model.json with manifest entries into "
                       "assets/model, or with --out into DIR/model plus the text encoder and a pose memory: a model "
                       "folder for pgt2m generate --model DIR and the add-on's assets-folder preference.")
    p.add_argument("checkpoint", help="checkpoint.pt of a training run")
    p.add_argument("--out", help="model folder to write (default: the shipped assets/)")
    p.add_argument("--memory", help="with --out: the pose memory to put in it (default the shipped one)")
    p.add_argument("--base", default="diffusion", help="diffusion (default) or masked: a checkpoint of pgt2m train --base "
                   "masked, written to assets/masked (or OUT/masked)")
    p.add_argument("--action-stats", help="with --out: the action statistics to put in it (pgt2m memory action-stats --corpus DIR "
                   "--out FILE; "
                   "default the shipped one)")
    p.set_defaults(func=_export)


def _export(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..model.export import export

    if args.base == "masked":
        from ..masked.export import export_masked

        if args.memory or args.action_stats:
            raise Pgt2mError("--memory and --action-stats are for the diffusion model's folders")
        print(f"exported to {export_masked(args.checkpoint, Path(args.out) if args.out else None)}")
        return 0
    out = export(args.checkpoint, Path(args.out) if args.out else None, Path(args.memory) if args.memory else None,
                 stats=Path(args.action_stats) if args.action_stats else None)
    if args.out:
        print(f"wrote the model folder {args.out} (generate with it: pgt2m generate ... --model {args.out})")
    else:
        print(f"exported to {out}")
    return 0
