"""The masked base model (engine/pgt2m_engine/masked/, docs/masked.md): token helpers, the
unmasking schedule, the VQ-VAE and the training losses on synthetic tensors, and a tiny
randomly initialised model exported to ONNX and generated with through the whole downstream
(real onnxruntime sessions)."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from pgt2m_engine.assets import assets_dir, read_manifest  # noqa: E402
from pgt2m_engine.corpus.build import SHARED_DATA  # noqa: E402
from pgt2m_engine.masked.network import MaskedT2M, TokenConfig  # noqa: E402
from pgt2m_engine.masked.rvq import CodeDecoder, ResidualVQVAE, VQConfig  # noqa: E402
from pgt2m_engine.masked.tokens import padded_frames, token_count, token_pad, token_weights  # noqa: E402
from pgt2m_engine.masked.unmask import masked_after, unmask  # noqa: E402

TINY_VQ = VQConfig(width=16, code_dim=8, codes=16, layers=3, res_blocks=1)
TINY = TokenConfig(d_model=16, layers=1, residual_layers=1, heads=2, ff=32, dropout=0.0)
needs_model = pytest.mark.skipif(not (assets_dir() / "model" / "model.json").is_file(), reason="no shipped model in assets/")


def test_frames_become_tokens_of_four():
    assert [token_count(n) for n in (1, 4, 5, 120, 121)] == [1, 1, 2, 30, 31]
    x, pad = padded_frames(np.ones((2, 6, 3), np.float32))
    assert x.shape == (2, 8, 3) and pad[:, 6:].all() and not pad[:, :6].any()
    assert token_pad(pad).tolist() == [[False, False]] * 2
    # a token on a boundary reads both sub-actions; padding frames do not dilute the last token
    frame_sub = np.zeros((1, 6, 2), np.float32)
    frame_sub[0, :3, 0], frame_sub[0, 3:, 1] = 1.0, 1.0
    w = token_weights(frame_sub)
    assert w.shape == (1, 2, 2) and np.allclose(w[0], [[0.75, 0.25], [0.0, 1.0]])


def test_unmasking_decides_every_token_by_the_cosine_schedule():
    assert [masked_after(10, i, 10) for i in range(10)] == [9, 9, 8, 8, 7, 5, 4, 3, 1, 0]
    seen = []

    def logits_of(codes):
        seen.append(int((codes == 16).sum()))
        out = np.zeros(codes.shape + (16,))
        out[..., 3] = 5.0  # code 3 is by far the likeliest everywhere
        return out

    codes = unmask(logits_of, 2, 10, 16, 10, np.random.default_rng(0))
    assert codes.shape == (2, 10) and (codes < 16).all()
    assert seen == [20, 18, 18, 16, 16, 14, 10, 8, 6, 2]  # masked positions seen by each iteration (2 rows)
    again = unmask(logits_of, 2, 10, 16, 10, np.random.default_rng(0))
    assert (codes == again).all()
    # known tokens stay, and only the free ones are scheduled
    known = (np.full((2, 10), 7), np.zeros((2, 10), bool))
    known[1][0, :4] = True
    seen.clear()
    codes = unmask(logits_of, 2, 10, 16, 10, np.random.default_rng(0), known=known)
    assert (codes[0, :4] == 7).all() and (codes[0, 4:] == 3).all() and seen[0] == 16


def test_vq_codes_and_decoder_agree():
    vq = ResidualVQVAE(TINY_VQ)
    x = torch.randn(2, 12, 140)
    recon, codes, commit = vq(x, torch.ones(2, 3))
    assert recon.shape == (2, 12, 140) and codes.shape == (2, 3, 3) and float(commit.detach()) >= 0
    vq.eval()
    assert (vq.encode(x) == vq(x, torch.ones(2, 3))[1]).all()  # the inference codes are the training ones
    assert torch.allclose(CodeDecoder(vq)(vq.encode(x)), vq.decoder(vq.quantizer(vq.encoder(x), torch.ones(2, 3))[0]), atol=1e-5)


def _batch(b: int = 3, frames: int = 16) -> dict:
    """A synthetic training batch as :func:`pgt2m_engine.masked.train._tensors` makes them."""
    from pgt2m_engine.masked.train import _tensors
    from pgt2m_engine.model.data import Batch

    rng = np.random.default_rng(0)
    pad = np.zeros((b, frames), bool)
    pad[0, 10:] = True
    frame_sub = np.zeros((b, frames, 6), np.float32)
    frame_sub[:, :, 0] = 1.0
    frame_sub[pad] = 0.0
    return _tensors(Batch(rng.standard_normal((b, frames, 140)).astype(np.float32), pad,
                          rng.standard_normal((b, 384)).astype(np.float32), rng.standard_normal((b, 6, 384)).astype(np.float32),
                          rng.standard_normal((b, 6, 132)).astype(np.float32), frame_sub))


def test_token_losses_train_both_transformers():
    from pgt2m_engine.masked.train import mask_base, token_losses

    t = _batch()
    g = torch.Generator().manual_seed(0)
    inputs, masked = mask_base(torch.zeros(3, 4, dtype=torch.long), t["valid"], 16, g)
    assert masked.any(dim=1).all() and not masked[0, 3]  # every sample masks something, never padding
    assert ((inputs == 16) | (inputs < 16)).all()
    net, vq = MaskedT2M(TINY, TINY_VQ.codes, TINY_VQ.layers), ResidualVQVAE(TINY_VQ)
    ce, rce, _, _ = token_losses(net, vq, t, torch.ones(3), g)
    (ce + rce).backward()
    assert net.base.embed.weight.grad is not None and net.residual.embed.grad is not None
    assert net.pose_encoder.inp.weight.grad is not None  # the pose tokens condition both


def tiny_checkpoint(path: Path, use_pose: bool = True) -> Path:
    """A randomly initialised tiny masked model saved as a token-stage checkpoint, with the shipped
    model's normalisation and ids (so the shipped pose memory and text encoder go with it)."""
    from pgt2m_engine.masked.config import MaskedTrainConfig

    meta = json.loads((assets_dir() / "model" / "model.json").read_text())
    torch.manual_seed(0)
    mc = TokenConfig(**{**asdict(TINY), "use_pose": use_pose})
    net, vq = MaskedT2M(mc, TINY_VQ.codes, TINY_VQ.layers), ResidualVQVAE(TINY_VQ)
    record = {"norm_mean": np.array(meta["norm_mean"]), "norm_std": np.array(meta["norm_std"]),
              "memory_sha256": meta["memory_sha256"], "encoder_id": meta["encoder_id"]}
    config = {"model": asdict(mc), "vq": asdict(TINY_VQ), "train": asdict(MaskedTrainConfig())}
    torch.save({"model": net.state_dict(), "config": config, "step": 1, "history": [], "optimizer": {},
                "vq_checkpoint": {"vq": vq.state_dict(), "config": config, "step": 1, "history": [], **record},
                "data": SHARED_DATA, **record}, path)
    return path


@pytest.fixture(scope="module")
def masked_assets(tmp_path_factory) -> Path:
    """The shipped assets (linked, not copied) with a tiny masked model exported beside them."""
    from pgt2m_engine.masked.export import export_masked, linked_assets

    root = linked_assets(tmp_path_factory.mktemp("assets"))
    export_masked(tiny_checkpoint(root / "tiny.pt"), root)
    return root


@needs_model
def test_exported_graphs_match_torch(masked_assets):
    """The ONNX graphs compute what the torch modules do, at another token count than exported."""
    from pgt2m_engine import places
    from pgt2m_engine.masked.export import load_masked_checkpoint
    from pgt2m_engine.masked.runtime import MaskedModel

    net, vq, _ = load_masked_checkpoint(masked_assets / "tiny.pt")
    with places.using("assets", masked_assets):
        model = MaskedModel(threads=1)
    rng = np.random.default_rng(1)
    codes = rng.integers(0, 16, (1, 7, 3))
    cond = {"f_text": rng.standard_normal((1, 384)).astype(np.float32),
            "sub_text": rng.standard_normal((1, 6, 384)).astype(np.float32),
            "f_pose": rng.standard_normal((1, 6, 16)).astype(np.float32),
            "token_sub": np.tile(np.eye(6, dtype=np.float32)[0], (1, 7, 1))}
    with torch.no_grad():
        tc = {k: torch.from_numpy(v) for k, v in cond.items()}
        want = [net.base(torch.from_numpy(codes[..., 0]), *tc.values(), torch.ones(1)) * 1.5
                - net.base(torch.from_numpy(codes[..., 0]), *tc.values(), torch.zeros(1)) * 0.5,
                CodeDecoder(vq)(torch.from_numpy(codes))]
    assert np.allclose(model.base_logits(codes[..., 0], cond, 1.5), want[0].numpy(), atol=1e-4)
    assert np.allclose(model.decode(codes), want[1].numpy(), atol=1e-4)
    assert model.residual_logits(codes, 2, cond, 1.0).shape == (1, 7, 16)


@needs_model
def test_masked_generation_runs_the_same_downstream(masked_assets, tmp_path, capfd):
    """``pgt2m generate --base masked``: a clip of the asked length, through cleanup, support and
    the clip file, with keys and loops handled by the diffusion model's projections."""
    from pgt2m_engine import places
    from pgt2m_engine.cli import main
    from pgt2m_engine.generate import Generator, Settings
    from pgt2m_engine.motion.clip import load_clip
    from pgt2m_engine.onnx_model import open_model

    out = tmp_path / "m.npz"
    with places.using("assets", masked_assets):
        assert main(["generate", "a person walks forward, then waves", "--base", "masked", "--seconds", "3", "--out", str(out),
                     "--json", "--threads", "1"]) == 0
    clip = load_clip(out)
    report = json.loads(capfd.readouterr().out)
    assert clip.num_frames == 60 and clip.model.startswith("pgt2m-masked@") and report["generation"]["steps"] == 10
    assert np.isfinite(clip.positions()).all() and clip.positions()[..., 2].min() > -0.05  # on the ground, not under it
    with places.using("assets", masked_assets):
        gen = Generator(open_model("masked", threads=1))
        loop = gen.generate("a person walks forward", Settings(seconds=2.0, steps=3, loop=True))
        assert loop.clip.generation["loop"] and np.allclose(loop.clip.positions()[0, :, 2], loop.clip.positions()[-1, :, 2],
                                                            atol=0.05)
        long = gen.generate("a person walks forward, then waves", Settings(seconds=11.0, steps=2))
        assert long.clip.num_frames == 220 and long.clip.generation["windows"] == 2
        # a keyed pose: the tokens around it are sampled again, and the pose is the key's at its frame
        from pgt2m_engine.control.constraints import Constraints
        from pgt2m_engine.control.keys import Key

        key = Key(30, long.clip.rotations[100])
        keyed = gen.generate("a person walks forward", Settings(seconds=3.0, steps=3, cleanup=False), Constraints([key]))
        got, want = keyed.clip.rotations[30, 1:], key.rotations[1:]
        assert np.allclose(np.abs(np.sum(got * want, axis=-1)), 1.0, atol=1e-3)  # the same body pose (q or -q)


@needs_model
def test_bad_base_and_missing_masked_model_are_one_line_errors(tmp_path):
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "pgt2m_engine", "generate", "a person walks", "--base", "gan",
                          "--out", str(tmp_path / "x.npz")], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and run.stderr.strip().count("\n") == 0 and "unknown base model 'gan'" in run.stderr
    if "masked/model.json" not in read_manifest()["files"]:
        run = subprocess.run([sys.executable, "-m", "pgt2m_engine", "generate", "a person walks", "--base", "masked",
                              "--out", str(tmp_path / "x.npz")], capture_output=True, text=True, timeout=60)
        assert run.returncode == 2 and "no masked model" in run.stderr and not (tmp_path / "x.npz").exists()


@needs_model
def test_bench_generate_reports_the_masked_base(masked_assets, capfd):
    from pgt2m_engine import places
    from pgt2m_engine.cli import main

    with places.using("assets", masked_assets):
        assert main(["bench", "generate", "--base", "masked", "--repeats", "1", "--json"]) == 0
    report = json.loads(capfd.readouterr().out)
    assert report["base"] == "masked" and report["steps"] == 10 and report["model"].startswith("pgt2m-masked@")
    assert report["end_to_end_s"] > 0 and report["denoiser_gflops"] is None


def test_train_flags_the_masked_model_does_not_take_are_one_line_errors(capfd):
    from pgt2m_engine.cli import main

    for flags, words in ((["--init", "assets/model"], "--init: not for --base masked"), (["--stage", "both"], "--stage 'both'")):
        assert main(["train", "--base", "masked", *flags]) == 2
        err = capfd.readouterr().err
        assert words in err and err.strip().count("\n") == 0
