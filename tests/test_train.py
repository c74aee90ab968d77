"""Training: config parsing, devices and precisions (the CUDA path without a GPU), and a real
2-process DDP (gloo) run on a small corpus whose ranks end equal, whose log shows the mean loss
across ranks, and which resumes."""

import os
import re
import subprocess
import sys

import pytest

torch = pytest.importorskip("torch")

from humanml3d_folder import SAMPLES, make_humanml3d_folder  # noqa: E402
from pgt2m_engine.errors import Pgt2mError  # noqa: E402
from pgt2m_engine.model.device import choose_amp, resolve_device  # noqa: E402
from pgt2m_engine.model.train import check_train_config, load_config, parameters_sha256, with_ablation  # noqa: E402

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
warmup = 2
max_frames = 40
val_every = 2
val_batches = 1
checkpoint_every = 2
threads = 1
loader_workers = 1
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


def test_device_selection():
    assert resolve_device("auto", cuda_count=0) == torch.device("cpu")
    assert resolve_device("auto", local_rank=3, cuda_count=8) == torch.device("cuda", 3)  # torchrun: LOCAL_RANK's GPU
    assert resolve_device("cuda", local_rank=1, cuda_count=2) == torch.device("cuda", 1)
    assert resolve_device("cuda:5", local_rank=1, cuda_count=8) == torch.device("cuda", 5)
    assert resolve_device("cpu", cuda_count=8) == torch.device("cpu")
    with pytest.raises(Pgt2mError, match="no CUDA GPU.*use --device cpu"):
        resolve_device("cuda", cuda_count=0)
    with pytest.raises(Pgt2mError, match="GPU 2 asked for, this machine has 2"):
        resolve_device("cuda:2", cuda_count=2)
    with pytest.raises(Pgt2mError, match="expected auto, cpu, cuda or cuda:N"):
        resolve_device("gpu")


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the message on a machine without CUDA")
def test_device_cuda_without_a_gpu_is_one_line_exit_2(capsys):
    from pgt2m_engine.cli import main

    assert main(["train", "--device", "cuda", "--steps", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no CUDA GPU" in err


def test_autocast_choice():
    cuda, cpu = torch.device("cuda", 0), torch.device("cpu")
    amp = choose_amp("auto", cuda, bf16_supported=True)
    assert (amp.device_type, amp.dtype, amp.scaler) == ("cuda", torch.bfloat16, False)
    amp = choose_amp("auto", cuda, bf16_supported=False)  # a pre-Ampere GPU: float16 needs the grad scaler
    assert (amp.dtype, amp.scaler) == (torch.float16, True)
    assert choose_amp("fp16", cuda, bf16_supported=True).scaler
    assert choose_amp("fp32", cuda, bf16_supported=True).dtype is None
    with pytest.raises(Pgt2mError, match="no bfloat16"):
        choose_amp("bf16", cuda, bf16_supported=False)
    assert choose_amp("auto", cpu, amx=True).dtype == torch.bfloat16  # the AMX CPU path is kept
    assert choose_amp("auto", cpu, amx=False).dtype is None
    assert choose_amp("bf16", cpu, amx=False).dtype == torch.bfloat16
    with pytest.raises(Pgt2mError, match="fp16 is for CUDA"):
        choose_amp("fp16", cpu)
    with torch.device("cpu"):
        assert not choose_amp("fp32", cpu).autocast().fast_dtype == torch.float16


def test_quiet_mistakes_are_said(tmp_path, capsys):
    from dataclasses import replace

    from pgt2m_engine.cli import main
    from pgt2m_engine.model.train import TrainConfig

    warnings = check_train_config(replace(TrainConfig(), steps=30, warmup=50, lr=1e-4))
    assert len(warnings) == 1 and "peaks at 1.80e-05, not lr = 1.00e-04" in warnings[0]
    assert check_train_config(replace(TrainConfig(), steps=100, warmup=50)) == []
    with pytest.raises(Pgt2mError, match="accumulate must be 1 or more"):
        check_train_config(replace(TrainConfig(), accumulate=0))
    assert main(["train", "--resume", "--out", str(tmp_path / "typo")]) == 2
    assert "--resume: no checkpoint at" in capsys.readouterr().err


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


def test_batches_are_a_function_of_the_step(tmp_path):
    """A resumed run draws the batches and noise an uninterrupted one would, with any worker count."""
    import numpy as np

    from pgt2m_engine.model.loader import StepBatches, step_noise

    class Lengths:
        lengths = np.array([10, 50, 30, 80, 20])

    class Data:
        features = Lengths()

    def assemble(data, idx, rng):
        from pgt2m_engine.model.data import Batch

        z = np.zeros((1, 1), np.float32)
        return Batch(x0=idx.astype(np.float32)[None], pad=z.astype(bool), text=rng.random((1, 1)).astype(np.float32),
                     sub_text=z, poses=z, frame_sub=z)

    def run(first, workers):
        ds = StepBatches(Data(), assemble, batch=2, pool=3, max_frames=40, seed=1, rank=0, first=first, last=8)
        loader = torch.utils.data.DataLoader(ds, batch_size=None, num_workers=workers)
        return {m: (b["x0"].tolist(), b["text"].tolist()) for m, b in loader}

    whole = run(0, 0)
    assert list(whole) == list(range(8))
    assert run(5, 2) == {m: whole[m] for m in range(5, 8)}
    a, b = step_noise(1, 0, 7, (2, 3), 0.1, torch.device("cpu")), step_noise(1, 0, 7, (2, 3), 0.1, torch.device("cpu"))
    assert all(torch.equal(x, y) for x, y in zip(a, b))
    assert not torch.equal(a[2], step_noise(1, 1, 7, (2, 3), 0.1, torch.device("cpu"))[2])  # another rank, other noise


@pytest.mark.data
@pytest.mark.skipif(not SAMPLES, reason="HumanML3D samples not found under ../shared/data")
def test_two_process_ddp_run_has_equal_ranks_mean_loss_and_resumes(tmp_path):
    from pgt2m_engine.corpus.build import build_corpus

    make_humanml3d_folder(tmp_path / "HumanML3D")
    build_corpus(tmp_path / "corpus", humanml3d=tmp_path / "HumanML3D")
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY.format(steps=2, out=tmp_path / "run"))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    torchrun = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "-m", "pgt2m_engine", "train",
                "--config", str(cfg), "--corpus", str(tmp_path / "corpus")]
    done = subprocess.run(torchrun, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    # the logged loss is the mean of the ranks' own, which differ (each rank its own batches)
    line = re.search(r"step 2: train ([\d.]+) \(mean of 2 ranks: ([\d.]+), ([\d.]+)\), val [\d.]+", done.stdout)
    assert line, done.stdout
    mean, r0, r1 = (float(x) for x in line.groups())
    assert r0 != r1 and mean == pytest.approx((r0 + r1) / 2, abs=2e-4)
    assert done.stdout.count("checkpoint: ") == 1 and done.stdout.count("model: ") == 1  # one log, not one per rank
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    assert state["step"] == 2 and state["world"] == 2 and any("val_loss" in h for h in state["history"])
    assert state["data"]["licence"].startswith("as HumanML3D's")

    from pgt2m_engine.model.network import ModelConfig, PoseGuidedT2M

    model = PoseGuidedT2M(ModelConfig(**state["config"]["model"]))
    model.load_state_dict(state["model"])
    digest = re.search(r"parameters sha256 (\w+), identical on all 2 ranks", done.stdout)[1]
    assert parameters_sha256(model).startswith(digest)  # the ranks' common parameters are the ones saved

    cfg.write_text(TINY.format(steps=4, out=tmp_path / "run"))
    done = subprocess.run(torchrun + ["--resume"], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.count("resumed from") == 1 and "at step 2" in done.stdout
    assert re.search(r"step 4: train [\d.]+ \(mean of 2 ranks: ", done.stdout)
    assert "identical on all 2 ranks" in done.stdout
    assert torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)["step"] == 4


@pytest.mark.data
@pytest.mark.skipif(not SAMPLES, reason="HumanML3D samples not found under ../shared/data")
def test_a_rank_holds_only_what_it_reads(tmp_path):
    """Training reads features from a memory-mapped cache; the corpus's motions are never loaded
    by a process that finds the cache built."""
    import numpy as np

    from pgt2m_engine.assets import sha256_file, verify_file
    from pgt2m_engine.corpus.build import Corpus, build_corpus
    from pgt2m_engine.memory.default import MEMORY_ASSET
    from pgt2m_engine.model.data import normalise, prepare
    from pgt2m_engine.text.encoder import TextEncoder

    make_humanml3d_folder(tmp_path / "HumanML3D")
    build_corpus(tmp_path / "corpus", humanml3d=tmp_path / "HumanML3D")
    args = (TextEncoder(), sha256_file(verify_file(MEMORY_ASSET)))
    with np.load(tmp_path / "corpus" / "norm.npz") as norm:
        mean, std = norm["mean"], norm["std"]
    first = prepare(Corpus(tmp_path / "corpus"), "train", *args, mean, std)  # builds the cache
    corpus = Corpus(tmp_path / "corpus")
    data = prepare(corpus, "train", *args, mean, std)
    assert "_motions" not in vars(corpus)  # this "rank" never read motions.npz
    assert isinstance(data.features.flat, np.memmap)
    crop = data.features.crop(0, 5, 25)
    np.testing.assert_allclose(crop, normalise(np.asarray(first.features.flat[5:25]), mean, std), rtol=1e-6)
    assert crop.shape == (20, 140) and len(data.features) == 8
