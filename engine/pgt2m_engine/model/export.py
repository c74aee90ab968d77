"""``pgt2m export-model``: a training checkpoint -> ONNX files in ``assets/model/``.

Two graphs, because the pose feature is computed once per generation while the denoiser runs
every sampling step: ``pose_encoder.onnx`` (guide poses ``(B, S, 132)``, ``slot_mask (B, S)`` ->
``f_pose (B, S, d)``) and ``denoiser.onnx`` (``x_t (B, N, 140)``, ``t (B,)``, ``f_text (B, 384)``,
``sub_text (B, S, 384)``, ``f_pose (B, S, d)``, ``frame_sub (B, N, S)``, ``keep (B,)`` ->
``x0 (B, N, 140)``). The weights exported are the exponential moving average when the checkpoint
has one. ``model.json`` holds the config, normalisation, ids and training facts; every file gets
a manifest entry.
"""

from __future__ import annotations

import json
import shlex
import shutil
import sys
from pathlib import Path

import numpy as np
import torch

from ..assets import MODEL_DIR, assets_dir, read_manifest, sha256_file, update_manifest, verify_file
from ..atomic import atomic_path, write_text
from ..motion.clip import GENERATED_FPS
from ..corpus.build import CORPUS_VERSION, SHARED_DATA
from ..errors import Pgt2mError
from ..motion.features import FEATURE_DIM
from ..memory.action_stats import STATS_ASSET, load_action_stats
from ..memory.default import MEMORY_ASSET
from ..memory.pose import POSE_DIM
from ..memory.store import load_memory
from ..sampling.schedule import DEFAULT_SCHEDULE
from .network import ModelConfig, PoseGuidedT2M

OPSET = 17
LICENCE = SHARED_DATA["licence"]  # of what the shared corpus trains (the shipped model, the evaluator)


def read_checkpoint(path: str | Path) -> dict:
    """A training checkpoint's contents, or a one-line error. (Checkpoints are pickles: open
    only your own.)"""
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except FileNotFoundError:
        raise Pgt2mError(f"{path}: no such checkpoint") from None
    except Exception as exc:  # torch raises many kinds for a file that is not a checkpoint
        raise Pgt2mError(f"{path}: not a training checkpoint ({exc.__class__.__name__})") from None
    if not isinstance(state, dict) or not {"model", "config", "history", "step"} <= set(state):
        raise Pgt2mError(f"{path}: not a pgt2m training checkpoint")
    return state


def load_checkpoint(path: str | Path) -> tuple[PoseGuidedT2M, dict]:
    state = read_checkpoint(path)
    model = PoseGuidedT2M(ModelConfig(**state["config"]["model"]))
    model.load_state_dict(state.get("ema") or state["model"])
    model.eval()
    return model, state


def export(checkpoint: str | Path, out: Path | None = None, memory: Path | None = None, model_id: str = "pgt2m-default",
           stats: Path | None = None) -> Path:
    """Write the ONNX graphs and ``model.json`` to ``out/model`` and return that folder.

    ``out`` is an assets folder, by default the shipped ``assets/``. Any other becomes a complete
    model folder that ``pgt2m generate --model DIR`` and the add-on's assets preference use: the
    shipped text encoder, the pose memory (``memory``) and the action statistics (``stats``; both default
    the shipped ones) are copied in, and it gets its own manifest."""
    model, state = load_checkpoint(checkpoint)
    cfg = model.cfg
    shipped = assets_dir()
    root = Path(out) if out is not None else shipped
    if root.resolve() != shipped.resolve():
        if root.resolve().is_relative_to(shipped.resolve()):
            raise Pgt2mError(f"--out {out}: inside the shipped assets; leave --out out to replace the shipped model")
        _complete_folder(root, shipped, memory, stats, state)
        model_id = root.name  # a user's model is not the shipped family
    elif memory is not None or stats is not None:
        raise Pgt2mError("--memory and --action-stats go with --out: the shipped assets keep their own pose memory and action statistics")
    out = root / MODEL_DIR
    out.mkdir(parents=True, exist_ok=True)
    b, n, s = 2, 40, cfg.guide_slots
    frame_sub = torch.zeros(b, n, s)
    frame_sub[:, :20, 0], frame_sub[:, 20:, 1] = 1.0, 1.0
    den_args = (torch.randn(b, n, FEATURE_DIM), torch.tensor([10, 500]), torch.randn(b, cfg.text_dim),
                torch.randn(b, s, cfg.text_dim), torch.randn(b, s, cfg.d_model), frame_sub, torch.ones(b))
    files = {"denoiser.onnx": (model.denoiser, den_args, ["x_t", "t", "f_text", "sub_text", "f_pose", "frame_sub", "keep"], ["x0"],
                               {"x_t": {0: "batch", 1: "frames"}, "t": {0: "batch"}, "f_text": {0: "batch"},
                                "sub_text": {0: "batch"}, "f_pose": {0: "batch"}, "frame_sub": {0: "batch", 1: "frames"},
                                "keep": {0: "batch"}, "x0": {0: "batch", 1: "frames"}})}
    if model.pose_encoder is not None:
        slot_mask = torch.tensor([[1.0, 1.0] + [0.0] * (s - 2)] * b)
        files["pose_encoder.onnx"] = (model.pose_encoder, (torch.randn(b, s, POSE_DIM), slot_mask), ["poses", "slot_mask"],
                                      ["f_pose"], {"poses": {0: "batch"}, "slot_mask": {0: "batch"}, "f_pose": {0: "batch"}})
    for name, (module, args, inputs, outputs, axes) in files.items():
        with atomic_path(out / name, suffix=".onnx") as tmp:
            torch.onnx.export(module, args, str(tmp), input_names=inputs, output_names=outputs, dynamic_axes=axes,
                              opset_version=OPSET, dynamo=False)
    history = state["history"]
    steps = state["step"] + ((state.get("init") or {}).get("steps") or 0)  # counting the model it started from
    val = [h["val_loss"] for h in history if "val_loss" in h]
    meta = {
        "id": f"{model_id}@step{steps}",
        "config": state["config"],
        "encoder_id": state["encoder_id"],
        "memory_sha256": state["memory_sha256"],
        "steps": steps,
        "init": state.get("init"),
        "val_loss": val[-1] if val else None,
        "train_minutes": history[-1]["minutes"] if history else None,
        "norm_mean": np.asarray(state["norm_mean"]).tolist(),
        "norm_std": np.asarray(state["norm_std"]).tolist(),
        "fps": GENERATED_FPS,
        "schedule": DEFAULT_SCHEDULE.as_record(),  # training's (model/train.py): how the model must be sampled
        "data": trained_on(state),
    }
    write_text(out / "model.json", json.dumps(meta) + "\n")
    command = "pgt2m " + shlex.join(sys.argv[1:])
    corpus = state["config"]["train"].get("corpus") or f"corpus-v{CORPUS_VERSION}"
    data = trained_on(state)
    for name in [*files, "model.json"]:
        update_manifest("files", f"{MODEL_DIR}/{name}", {
            "sha256": sha256_file(out / name), "bytes": (out / name).stat().st_size, "made_by": command,
            "source": f"{corpus} training split; config {json.dumps(state['config'])}",
            "steps": steps, "val_loss": meta["val_loss"], "licence": data["licence"], "attribution": data["attribution"],
        }, root)
    return out


def trained_on(state: dict) -> dict:
    """The licence and attribution of the data a checkpoint was trained on: recorded by training
    from its corpus; a checkpoint from before that record trained on the shared corpus unless its
    config names another, whose terms are then unknown here."""
    if state.get("data"):
        return state["data"]
    if not state["config"]["train"].get("corpus"):
        return SHARED_DATA
    return {"licence": "unknown: as the data it was trained on", "attribution": state["config"]["train"]["corpus"]}


def _complete_folder(root: Path, shipped: Path, memory: Path | None, stats: Path | None, state: dict) -> None:
    """Copy the shipped text encoder, a pose memory and action statistics into ``root`` with their
    manifest entries, after checking the memory was made for the model and both for its text
    encoder."""
    manifest = read_manifest(shipped)
    trained_with = state["config"]["train"].get("memory")
    shipped_memory = verify_file(MEMORY_ASSET, shipped)
    memory_path = Path(memory) if memory is not None else Path(trained_with) if trained_with else shipped_memory
    load_memory(memory_path, encoder_id=state["encoder_id"])  # a one-line error for a foreign memory
    if sha256_file(memory_path) != state["memory_sha256"]:
        raise Pgt2mError(f"{memory_path}: not the pose memory this model was trained with "
                         "(pass that one with --memory)")
    if stats is not None:
        load_action_stats(stats, encoder_id=state["encoder_id"])
    own = {MEMORY_ASSET: memory_path if memory_path != shipped_memory else None, STATS_ASSET: Path(stats) if stats else None}
    root.mkdir(parents=True, exist_ok=True)
    rels = [r for r in manifest["files"] if r.startswith("text_encoder/")]
    for rel in rels + [MEMORY_ASSET, STATS_ASSET]:
        src = own.get(rel) or verify_file(rel, shipped)
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(root / rel, suffix=Path(rel).suffix) as tmp:
            shutil.copyfile(src, tmp)
        entry = dict(manifest["files"].get(rel, {}))
        if own.get(rel) is not None:
            entry = {"made_by": f"copied from {src}", "licence": "as the data it was built from"}
        entry.update(sha256=sha256_file(root / rel), bytes=(root / rel).stat().st_size)
        update_manifest("files", rel, entry, root)
    for role, entry in manifest["encoders"].items():
        update_manifest("encoders", role, entry, root)
    for name in ("LICENSE", "NOTICE"):  # the text encoder's licence travels with it
        if (shipped / "text_encoder" / name).is_file():
            shutil.copyfile(shipped / "text_encoder" / name, root / "text_encoder" / name)
