"""The torch model, its ONNX export, and onnxruntime agreeing (a small random model)."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
ort = pytest.importorskip("onnxruntime")

from pgt2m_engine.assets import current_encoder_id, sha256_file, verify_file  # noqa: E402
from pgt2m_engine.memory.default import MEMORY_ASSET  # noqa: E402
from pgt2m_engine.model.network import ModelConfig, PoseGuidedT2M  # noqa: E402
from pgt2m_engine.control.spans import frame_weights  # noqa: E402


@pytest.mark.parametrize("temporal", [True, False])
def test_onnx_matches_torch(tmp_path, temporal):
    from pgt2m_engine.model import export as ex

    cfg = ModelConfig(d_model=32, layers=2, heads=2, ff=64, dropout=0.0, temporal_encoder=temporal)
    model = PoseGuidedT2M(cfg).eval()
    ckpt = tmp_path / "c.pt"
    ema = {k: v + 0.01 for k, v in model.state_dict().items()}  # the export must take these weights
    model.load_state_dict(ema)
    torch.save({"model": {k: v * 0 for k, v in ema.items()}, "ema": ema, "config": {"model": cfg.__dict__, "train": {}}, "step": 1,
                "history": [{"step": 1, "loss": 1.0, "minutes": 0.1, "val_loss": 1.0}], "encoder_id": current_encoder_id(),
                "memory_sha256": sha256_file(verify_file(MEMORY_ASSET)), "norm_mean": np.zeros(140), "norm_std": np.ones(140)}, ckpt)
    out = ex.export(ckpt, tmp_path / "folder")
    assert (tmp_path / "folder" / "text_encoder" / "model.int8.onnx").is_file()  # a complete model folder
    meta = json.loads((out / "model.json").read_text())
    assert meta["steps"] == 1 and len(meta["norm_std"]) == 140
    from pgt2m_engine.sampling.schedule import DEFAULT_SCHEDULE

    assert meta["schedule"] == DEFAULT_SCHEDULE.as_record()  # the folder says how it must be sampled
    rng = np.random.default_rng(0)
    s = cfg.guide_slots
    poses = rng.normal(size=(3, s, 132)).astype(np.float32)
    slot_mask = np.array([[1, 1] + [0] * (s - 2), [1] + [0] * (s - 1), [1] * s], np.float32)
    x = rng.normal(size=(3, 57, 140)).astype(np.float32)  # another length than the export's
    t = np.array([0, 400, 999])
    text = rng.normal(size=(3, 384)).astype(np.float32)
    sub_text = rng.normal(size=(3, s, 384)).astype(np.float32)
    frame_sub = np.stack([frame_weights([(0, 30), (20, 57)], 57, s), frame_weights([(0, 57)], 57, s),
                          frame_weights([(i * 9, i * 9 + 9) for i in range(s)], 57, s)])
    keep = np.array([1, 0, 1], np.float32)
    with torch.no_grad():
        fp = model.pose_feature(torch.from_numpy(poses), torch.from_numpy(slot_mask))
        ref = model.denoiser(torch.from_numpy(x), torch.from_numpy(t), torch.from_numpy(text), torch.from_numpy(sub_text), fp,
                             torch.from_numpy(frame_sub), torch.from_numpy(keep)).numpy()
    pe = ort.InferenceSession(str(out / "pose_encoder.onnx"))
    de = ort.InferenceSession(str(out / "denoiser.onnx"))
    fp_onnx = pe.run(None, {"poses": poses, "slot_mask": slot_mask})[0]
    np.testing.assert_allclose(fp_onnx, fp.numpy(), atol=1e-4)
    got = de.run(None, {"x_t": x, "t": t, "f_text": text, "sub_text": sub_text, "f_pose": fp_onnx, "frame_sub": frame_sub,
                        "keep": keep})[0]
    np.testing.assert_allclose(got, ref, atol=1e-4)
    # and back: --init reads the exported folder into the same network
    from pgt2m_engine.model.onnx_weights import load_exported

    back, back_meta = load_exported(out)
    assert back.cfg == cfg and back_meta["id"] == meta["id"]
    for k, v in model.state_dict().items():
        torch.testing.assert_close(back.state_dict()[k], v)


def test_shipped_model_reads_back_into_torch():
    """The shipped ONNX weights -> torch (pgt2m train --init assets/model) give what onnxruntime gives."""
    from pgt2m_engine.assets import MODEL_DIR, assets_dir
    from pgt2m_engine.model.onnx_weights import load_exported

    folder = assets_dir() / MODEL_DIR
    model, meta = load_exported(folder)
    s, rng = model.cfg.guide_slots, np.random.default_rng(2)
    x = rng.normal(size=(1, 30, 140)).astype(np.float32)
    feed = {"x_t": x, "t": np.array([300]), "f_text": rng.normal(size=(1, 384)).astype(np.float32),
            "sub_text": rng.normal(size=(1, s, 384)).astype(np.float32),
            "f_pose": rng.normal(size=(1, s, model.cfg.d_model)).astype(np.float32),
            "frame_sub": frame_weights([(0, 30)], 30, s)[None], "keep": np.ones(1, np.float32)}
    got = ort.InferenceSession(str(folder / "denoiser.onnx")).run(None, feed)[0]
    with torch.no_grad():
        ref = model.denoiser(*(torch.from_numpy(feed[k]) for k in feed)).numpy()
    np.testing.assert_allclose(got, ref, atol=1e-4)


def test_init_from_a_folder_that_is_not_a_model(tmp_path):
    from pgt2m_engine.errors import Pgt2mError
    from pgt2m_engine.model.onnx_weights import load_exported

    with pytest.raises(Pgt2mError, match="not a model folder"):
        load_exported(tmp_path)
    (tmp_path / "model.json").write_text(json.dumps({"config": {"model": {"d_model": 32, "layers": 1, "heads": 2, "ff": 64}}}))
    with pytest.raises(Pgt2mError, match="denoiser.onnx is missing"):
        load_exported(tmp_path)


def test_each_sub_action_conditions_only_its_own_frames():
    """Changing the second sub-action's text moves the prediction only where that sub-action is
    (through attention it may reach a little further, but the first frames stay nearly put)."""
    cfg = ModelConfig(d_model=32, layers=0, heads=2, ff=64, dropout=0.0)
    model = PoseGuidedT2M(cfg).eval()
    rng = np.random.default_rng(1)
    s = cfg.guide_slots
    x = torch.from_numpy(rng.normal(size=(1, 40, 140)).astype(np.float32))
    sub_text = torch.from_numpy(rng.normal(size=(1, s, 384)).astype(np.float32))
    other = sub_text.clone()
    other[0, 1] = torch.from_numpy(rng.normal(size=384).astype(np.float32))
    frame_sub = torch.from_numpy(frame_weights([(0, 20), (20, 40)], 40, s)[None])
    poses = torch.zeros(1, s, 132)
    args = (torch.tensor([500]), torch.zeros(1, 384))
    with torch.no_grad():
        a = model(x, *args, sub_text, poses, frame_sub, torch.ones(1))
        b = model(x, *args, other, poses, frame_sub, torch.ones(1))
    diff = (a - b).abs().amax(dim=-1)[0]
    assert float(diff[:20].max()) < 1e-6 < float(diff[20:].min())
