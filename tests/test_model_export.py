"""The torch model, its ONNX export, and onnxruntime agreeing (a small random model)."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
ort = pytest.importorskip("onnxruntime")

from pgt2m_engine.guide_slots import interleave_guides  # noqa: E402
from pgt2m_engine.model.network import ModelConfig, PoseGuidedT2M  # noqa: E402


def test_interleaving_matches_the_paper():
    assert interleave_guides(2, 4) == [0, 0, 1, 1]
    assert interleave_guides(1, 4) == [0, 0, 0, 0]
    assert interleave_guides(3, 4) == [0, 0, 1, 2]
    assert interleave_guides(6, 4) == [0, 1, 2, 3]


@pytest.mark.parametrize("temporal", [True, False])
def test_onnx_matches_torch(tmp_path, temporal):
    from pgt2m_engine.model import export as ex

    cfg = ModelConfig(d_model=32, layers=2, heads=2, ff=64, dropout=0.0, temporal_encoder=temporal)
    model = PoseGuidedT2M(cfg).eval()
    ckpt = tmp_path / "c.pt"
    torch.save({"model": model.state_dict(), "config": {"model": cfg.__dict__, "train": {}}, "step": 1,
                "history": [{"step": 1, "loss": 1.0, "minutes": 0.1, "val_loss": 1.0}], "encoder_id": "e@1",
                "memory_sha256": "0", "norm_mean": np.zeros(140), "norm_std": np.ones(140)}, ckpt)
    out = ex.export(ckpt, tmp_path / "model")
    meta = json.loads((out / "model.json").read_text())
    assert meta["steps"] == 1 and len(meta["norm_std"]) == 140
    rng = np.random.default_rng(0)
    poses = rng.normal(size=(3, 4, 132)).astype(np.float32)
    x = rng.normal(size=(3, 57, 140)).astype(np.float32)  # another length than the export's
    t = np.array([0, 400, 999])
    text = rng.normal(size=(3, 384)).astype(np.float32)
    keep = np.array([1, 0, 1], np.float32)
    with torch.no_grad():
        fp = model.pose_feature(torch.from_numpy(poses))
        ref = model.denoiser(torch.from_numpy(x), torch.from_numpy(t), torch.from_numpy(text), fp, torch.from_numpy(keep)).numpy()
    pe = ort.InferenceSession(str(out / "pose_encoder.onnx"))
    de = ort.InferenceSession(str(out / "denoiser.onnx"))
    fp_onnx = pe.run(None, {"poses": poses})[0]
    np.testing.assert_allclose(fp_onnx, fp.numpy(), atol=1e-4)
    got = de.run(None, {"x_t": x, "t": t, "f_text": text, "f_pose": fp_onnx, "keep": keep})[0]
    np.testing.assert_allclose(got, ref, atol=1e-4)
