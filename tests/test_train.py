"""Training: config parsing, and a real 2-process DDP (gloo) run that checkpoints and resumes."""

import os
import subprocess
import sys

import pytest

torch = pytest.importorskip("torch")

from pgt2m_engine.errors import Pgt2mError  # noqa: E402
from pgt2m_engine.model.train import load_config, with_ablation  # noqa: E402

TINY = """
[model]
d_model = 32
layers = 1
heads = 2
ff = 64
pose_layers = 1
[train]
batch = 4
steps = {steps}
max_frames = 40
val_every = 2
val_batches = 1
checkpoint_every = 2
threads = 1
out = "{out}"
"""


def test_config_file_and_ablations(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(TINY.format(steps=3, out=tmp_path))
    cfg = load_config(path)
    assert cfg.model.d_model == 32 and cfg.train.steps == 3
    abl = with_ablation(cfg, no_pose=True, no_split=True, no_temporal=True, no_random=True)
    assert not abl.model.use_pose and not abl.model.temporal_encoder
    assert not abl.train.split_text and not abl.train.random_selection
    path.write_text("[train]\nbatchsize = 3\n")
    with pytest.raises(Pgt2mError, match="unknown"):
        load_config(path)


@pytest.mark.data
@pytest.mark.slow
def test_two_process_ddp_run_checkpoints_and_resumes(tmp_path, shared_data):
    from pgt2m_engine.corpus.build import build_corpus

    build_corpus(data_dir=shared_data)
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY.format(steps=2, out=tmp_path / "run"))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    torchrun = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "-m", "pgt2m_engine", "train", "--config", str(cfg)]
    done = subprocess.run(torchrun, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    assert state["step"] == 2 and any("val_loss" in h for h in state["history"])
    cfg.write_text(TINY.format(steps=4, out=tmp_path / "run"))
    done = subprocess.run(torchrun + ["--resume"], env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "resumed from" in done.stdout
    assert torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)["step"] == 4


def test_bench_train_reports_both_precisions(tmp_path, capsys):
    import json

    from pgt2m_engine.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(TINY.format(steps=3, out=tmp_path))
    assert main(["bench", "train", "--config", str(cfg), "--steps", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["train_fp32_samples_s"] > 0 and out["train_bf16_samples_s"] > 0 and out["batch"] == 4


def test_learning_rate_schedule_and_ema():
    from pgt2m_engine.model.network import ModelConfig, PoseGuidedT2M
    from pgt2m_engine.model.train import EMA, TrainConfig, learning_rate

    tc = TrainConfig(lr=1e-3, warmup=10, steps=100)
    assert learning_rate(0, tc) == pytest.approx(1e-4) and learning_rate(9, tc) == pytest.approx(1e-3, rel=0.02)
    assert learning_rate(100, tc) == pytest.approx(1e-4)  # cosine down to 10 %
    model = PoseGuidedT2M(ModelConfig(d_model=16, layers=1, heads=2, ff=32, pose_layers=1))
    ema = EMA(model, decay=0.5)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(1.0)
    ema.update(model)  # warm-up decay min(0.5, 2/11): mostly the new weights
    key = next(k for k, v in model.state_dict().items() if v.dtype.is_floating_point)
    d = min(0.5, 2 / 11)
    torch.testing.assert_close(ema.state[key], model.state_dict()[key] - d)
