"""Read an exported model folder's ONNX weights back into the torch network.

``pgt2m train --init DIR`` starts from a model folder (the shipped ``assets/model`` or one that
``pgt2m export-model --out DIR`` wrote), which holds ONNX graphs and ``model.json`` but no torch
checkpoint. Each parameter is recovered from the scope of the node that reads it
(``/blocks.0/ff/ff.0/MatMul`` -> ``blocks.0.ff.0.weight``): the TorchScript exporter stores
weights of linear layers applied to 3-d input as transposed copies named ``onnx::MatMul_N``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import onnx
import torch
from onnx import numpy_helper

from ..assets import MODEL_DIR
from ..errors import Pgt2mError
from .network import ModelConfig, PoseGuidedT2M

GRAPHS = {"denoiser": "denoiser.onnx", "pose_encoder": "pose_encoder.onnx"}


def scope_name(node_name: str) -> str:
    """``/blocks.0/ff/ff.0/MatMul`` -> ``blocks.0.ff.0``: the module path of an exported node
    (a Sequential child's scope repeats its parent's name: ``ff`` then ``ff.0``)."""
    parts = [re.sub(r"_\d+$", "", p) for p in node_name.split("/")[:-1] if p]  # "text.0_1": a second call
    path: list[str] = []
    for part in parts:
        if path and part.startswith(path[-1] + "."):
            path[-1] = part
        else:
            path.append(part)
    return ".".join(path)


def _role(node: onnx.NodeProto, position: int) -> tuple[str, bool] | None:
    """Which parameter of the node's module an initialiser input is, and whether it is stored
    transposed (MatMul and Gemm without transB hold ``W.T``)."""
    if node.op_type == "MatMul" and position == 1:
        return "weight", True
    if node.op_type == "Gemm":
        trans_b = any(a.name == "transB" and a.i for a in node.attribute)
        return {1: ("weight", not trans_b), 2: ("bias", False)}.get(position)
    if node.op_type == "LayerNormalization":
        return {1: ("weight", False), 2: ("bias", False)}.get(position)
    if node.op_type == "Add":
        return "bias", False
    return None


def graph_weights(path: Path) -> dict[str, np.ndarray]:
    """Parameter name (relative to the exported module) -> array, for one ONNX graph.

    Names come from the node that reads each initialiser, not from the initialiser's own name,
    because the exporter shares one initialiser among parameters with equal values (as an
    ``Identity`` of the first)."""
    graph = onnx.load(str(path)).graph
    inits = {i.name: numpy_helper.to_array(i) for i in graph.initializer}
    for node in graph.node:
        if node.op_type == "Identity" and node.input[0] in inits:
            inits[node.output[0]] = inits[node.input[0]]
    weights = {}
    for node in graph.node:
        for position, name in enumerate(node.input):
            role = _role(node, position) if name in inits else None
            if role is not None:
                value = inits[name].T if role[1] else inits[name]
                weights.setdefault(f"{scope_name(node.name)}.{role[0]}", value)
    return weights


def read_model_json(folder: Path) -> dict:
    """A model folder's ``model.json`` (config, normalisation, ids), or a one-line error."""
    try:
        return json.loads((folder / "model.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise Pgt2mError(f"{folder}: not a model folder (no model.json)") from None
    except json.JSONDecodeError as exc:
        raise Pgt2mError(f"{folder / 'model.json'}: not JSON ({exc.msg}, line {exc.lineno})") from None


def load_exported(folder: str | Path) -> tuple[PoseGuidedT2M, dict]:
    """The network of an exported model folder with its weights, and its ``model.json``.

    Every parameter of the network must be found with its shape, so a folder from another
    architecture fails with one line instead of training from half-random weights."""
    folder = Path(folder)
    if not (folder / "model.json").is_file() and (folder / MODEL_DIR / "model.json").is_file():
        folder = folder / MODEL_DIR  # a model folder from export-model --out, or assets/
    meta = read_model_json(folder)
    model = PoseGuidedT2M(ModelConfig(**meta["config"]["model"]))
    state = {}
    for prefix, file in GRAPHS.items():
        if getattr(model, prefix, None) is None:
            continue
        if not (folder / file).is_file():
            raise Pgt2mError(f"{folder}: {file} is missing")
        state.update({f"{prefix}.{k}": v for k, v in graph_weights(folder / file).items()})
    expected = model.state_dict()
    missing = [k for k in expected if k not in state]
    wrong = [k for k in expected if k in state and tuple(state[k].shape) != tuple(expected[k].shape)]
    if missing or wrong:
        raise Pgt2mError(f"{folder}: weights do not fit the config in model.json "
                         f"({len(missing)} missing, {len(wrong)} of another shape, e.g. {(missing + wrong)[0]})")
    model.load_state_dict({k: torch.from_numpy(np.array(state[k], dtype=np.float32)) for k in expected})
    model.eval()
    return model, meta
