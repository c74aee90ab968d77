"""Dynamic int8 quantization of the shipped denoiser (onnxruntime.quantization): the time of one
60 s step's batch (16 windows of 200 frames, conditional and unconditional) against float32, and
how far the x0 predictions move (docs/timeline.md). Writes nothing outside a temporary folder.

Usage: .venv/bin/python scripts/try_int8_denoiser.py [--probes]
(--probes: also the probes of `pgt2m eval probes` with the int8 denoiser, about 3 minutes)"""
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort
from onnxruntime.quantization import QuantType, quantize_dynamic

from pgt2m_engine.assets import MODEL_DIR, assets_dir
from pgt2m_engine.generate import Generator, MotionModel

BATCH, FRAMES, REPEATS = 16, 200, 5


def session(path: Path) -> ort.InferenceSession:
    opts = ort.SessionOptions()
    opts.intra_op_num_threads, opts.inter_op_num_threads = 2, 1
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


rng = np.random.default_rng(0)
feeds = {"x_t": rng.standard_normal((BATCH, FRAMES, 140)), "t": np.full(BATCH, 500, np.int64),
         "f_text": rng.standard_normal((BATCH, 384)), "sub_text": rng.standard_normal((BATCH, 6, 384)),
         "f_pose": rng.standard_normal((BATCH, 6, 256)), "frame_sub": np.zeros((BATCH, FRAMES, 6)), "keep": np.ones(BATCH)}
feeds["frame_sub"][:, :, 0] = 1
feeds = {k: v if v.dtype == np.int64 else v.astype(np.float32) for k, v in feeds.items()}
with tempfile.TemporaryDirectory() as tmp:
    fp32 = assets_dir() / MODEL_DIR / "denoiser.onnx"
    int8 = Path(tmp) / "denoiser.int8.onnx"
    quantize_dynamic(str(fp32), str(int8), weight_type=QuantType.QInt8, op_types_to_quantize=["MatMul", "Gemm"])
    out = {}
    for name, path in (("float32", fp32), ("int8", int8)):
        s = session(path)
        s.run(None, feeds)
        t0 = time.perf_counter()
        for _ in range(REPEATS):
            out[name] = s.run(None, feeds)[0]
        print(f"{name}: {(time.perf_counter() - t0) / REPEATS * 1000:.1f} ms per batch of {BATCH} windows")
    diff = np.abs(out["int8"] - out["float32"])
    print(f"x0 difference: max {diff.max():.3f}, mean relative {diff.mean() / np.abs(out['float32']).mean():.3f}")
    if "--probes" in sys.argv[1:]:
        from pgt2m_engine.evaluation.probes import run_probes

        model = MotionModel()
        model.denoiser = session(int8)
        results = run_probes(Generator(model=model))
        print(f"probes with the int8 denoiser: {sum(r.ok for r in results)}/{len(results)} pass; failing: "
              + ", ".join(r.name for r in results if not r.ok))
