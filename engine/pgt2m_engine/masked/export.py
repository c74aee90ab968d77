"""``pgt2m export-model --base masked CHECKPOINT``: a token-stage checkpoint -> ONNX files in
``assets/masked/`` (or ``OUT/masked/`` for another assets folder).

Five graphs: ``pose_encoder.onnx`` (as the diffusion model's: poses ``(B, S, 132)``, ``slot_mask
(B, S)`` -> ``f_pose (B, S, d)``), ``base.onnx`` (codes ``(B, T)`` with the mask id ``K``,
``f_text (B, E)``, ``sub_text (B, S, E)``, ``f_pose``, ``token_sub (B, T, S)``, ``keep (B,)`` ->
``logits (B, T, K)``), ``residual.onnx`` (codes ``(B, T, Q)``, ``layer (B,)`` and the same
condition -> the logits of layer ``layer``), ``decoder.onnx`` (codes ``(B, T, Q)`` -> features
``(B, 4T, 140)``) and ``encoder.onnx`` (features -> codes: keyed poses are re-encoded).
``model.json`` holds the configs, normalisation, ids and training facts (the sampling defaults
are :data:`~..settings.BASE_STEPS` and ``BASE_GUIDANCE``); every file gets a manifest entry.
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import torch

from ..assets import assets_dir, sha256_file, update_manifest
from ..atomic import atomic_path, write_text
from ..corpus.build import CORPUS_VERSION
from ..memory.pose import POSE_DIM
from ..motion.features import FEATURE_DIM
from ..model.export import OPSET, read_checkpoint, trained_on
from ..motion.clip import GENERATED_FPS
from .network import MaskedT2M, TokenConfig
from .rvq import CodeDecoder, CodeEncoder, ResidualVQVAE, VQConfig
from .runtime import MASKED_DIR



def load_masked_checkpoint(path: str | Path) -> tuple[MaskedT2M, ResidualVQVAE, dict]:
    state = read_checkpoint(path)
    vc = VQConfig(**state["config"]["vq"])
    net = MaskedT2M(TokenConfig(**state["config"]["model"]), vc.codes, vc.layers)
    net.load_state_dict(state["model"])
    vq = ResidualVQVAE(vc)
    vq.load_state_dict(state["vq_checkpoint"]["vq"])
    return net.eval(), vq.eval(), state


def export_masked(checkpoint: str | Path, root: Path | None = None, model_id: str = "pgt2m-masked") -> Path:
    """Write the graphs and ``model.json`` to ``root/masked`` (default the shipped assets) and
    return that folder."""
    net, vq, state = load_masked_checkpoint(checkpoint)
    cfg, k, q = net.cfg, net.codes, net.code_layers
    root = Path(root) if root is not None else assets_dir()
    out = root / MASKED_DIR
    out.mkdir(parents=True, exist_ok=True)
    b, t, s = 2, 10, cfg.guide_slots
    token_sub = torch.zeros(b, t, s)
    token_sub[:, :5, 0], token_sub[:, 5:, 1] = 1.0, 1.0
    cond = (torch.randn(b, cfg.text_dim), torch.randn(b, s, cfg.text_dim), torch.randn(b, s, cfg.d_model), token_sub, torch.ones(b))
    cond_names = ["f_text", "sub_text", "f_pose", "token_sub", "keep"]
    cond_axes = {"f_text": {0: "batch"}, "sub_text": {0: "batch"}, "f_pose": {0: "batch"}, "token_sub": {0: "batch", 1: "tokens"},
                 "keep": {0: "batch"}, "logits": {0: "batch", 1: "tokens"}}
    codes = torch.randint(0, k, (b, t, q))
    files = {
        "base.onnx": (net.base, (codes[..., 0], *cond), ["codes", *cond_names], ["logits"],
                      cond_axes | {"codes": {0: "batch", 1: "tokens"}}),
        "residual.onnx": (net.residual, (codes, torch.tensor([1, q - 1]), *cond), ["codes", "layer", *cond_names], ["logits"],
                          cond_axes | {"codes": {0: "batch", 1: "tokens"}, "layer": {0: "batch"}}),
        "decoder.onnx": (CodeDecoder(vq), (codes,), ["codes"], ["features"],
                         {"codes": {0: "batch", 1: "tokens"}, "features": {0: "batch", 1: "frames"}}),
        "encoder.onnx": (CodeEncoder(vq), (torch.randn(b, 4 * t, FEATURE_DIM),), ["features"], ["codes"],
                         {"features": {0: "batch", 1: "frames"}, "codes": {0: "batch", 1: "tokens"}}),
    }
    if net.pose_encoder is not None:
        slot_mask = torch.tensor([[1.0, 1.0] + [0.0] * (s - 2)] * b)
        files["pose_encoder.onnx"] = (net.pose_encoder, (torch.randn(b, s, POSE_DIM), slot_mask), ["poses", "slot_mask"],
                                      ["f_pose"], {"poses": {0: "batch"}, "slot_mask": {0: "batch"}, "f_pose": {0: "batch"}})
    for name, (module, args, inputs, outputs, axes) in files.items():
        with atomic_path(out / name, suffix=".onnx") as tmp, torch.no_grad():
            torch.onnx.export(module, args, str(tmp), input_names=inputs, output_names=outputs, dynamic_axes=axes,
                              opset_version=OPSET, dynamo=False)
    history, vq_history = state["history"], state["vq_checkpoint"]["history"]
    val = [h["val"] for h in history if "val" in h]
    vq_val = [h["val"] for h in vq_history if "val" in h]
    data = trained_on(state)
    meta = {
        "id": f"{model_id}@step{state['step']}", "base": "masked", "config": state["config"],
        "encoder_id": state["encoder_id"], "memory_sha256": state["memory_sha256"],
        "steps": state["step"], "vq_steps": state["vq_checkpoint"]["step"],
        "val": val[-1] if val else None, "vq_val": vq_val[-1] if vq_val else None,
        "train_minutes": history[-1]["minutes"] if history else None,
        "vq_train_minutes": vq_history[-1]["minutes"] if vq_history else None,
        "norm_mean": [float(x) for x in state["norm_mean"]], "norm_std": [float(x) for x in state["norm_std"]],
        "fps": GENERATED_FPS, "codes": k, "code_layers": q, "data": data,
    }
    write_text(out / "model.json", json.dumps(meta) + "\n")
    command = "pgt2m " + shlex.join(sys.argv[1:])
    corpus = state["config"]["train"].get("corpus") or f"corpus-v{CORPUS_VERSION}"
    for name in [*files, "model.json"]:
        update_manifest("files", f"{MASKED_DIR}/{name}", {
            "sha256": sha256_file(out / name), "bytes": (out / name).stat().st_size, "made_by": command,
            "source": f"{corpus} training split; config {json.dumps(state['config'])}",
            "steps": state["step"], "vq_steps": meta["vq_steps"], "val": meta["val"],
            "licence": data["licence"], "attribution": data["attribution"],
        }, root)
    return out


def linked_assets(root: Path) -> Path:
    """A new assets folder at ``root`` with every shipped asset but the masked model linked (not
    copied) and a manifest of its own: where a second masked model (the no-pose twin, a test's
    tiny model) is exported beside the shipped one."""
    import os

    shipped = assets_dir()
    manifest = json.loads((shipped / "manifest.json").read_text())
    manifest["files"] = {k: v for k, v in manifest["files"].items() if not k.startswith(f"{MASKED_DIR}/")}
    for rel in manifest["files"]:
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        os.symlink(shipped / rel, root / rel)
    write_text(root / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    return root
