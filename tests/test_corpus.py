"""The training corpus built from ../shared/data (built once into the user cache, ~2-4 min), and
builds from a HumanML3D folder and a small library: what is reported, what is never left behind."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from humanml3d_folder import SAMPLES, make_humanml3d_folder
from pgt2m_engine.cli import main
from pgt2m_engine.corpus.build import BuildConfig, Corpus, build_corpus, corpus_licence
from pgt2m_engine.corpus.captions import chain_caption, mirror_text
from pgt2m_engine.motion.features import FEATURE_DIM, encode
from pgt2m_engine.motion.skeleton import JOINT_INDEX


@pytest.fixture(scope="module")
def corpus(shared_data):
    stats = build_corpus(data_dir=shared_data)
    return stats, Corpus()


@pytest.mark.data
def test_stats_cover_all_real_clips(corpus):
    stats, _ = corpus
    assert stats["clips"] == 3137 and not stats["failed"]  # 3,076 Bandai + 61 CMU iClone
    assert 3.8 < stats["hours"] < 4.2
    assert stats["multi_action_samples"] > 3000 and stats["captions"] > 30000
    assert set(stats["splits"]) == {"train", "val", "test"}


@pytest.mark.data
def test_no_source_clip_in_two_splits(corpus):
    _, c = corpus
    split_of = {}
    for s in c.samples:
        for seg in s["segments"]:
            assert split_of.setdefault(seg["clip"], s["split"]) == s["split"]


@pytest.mark.data
def test_multi_action_samples_are_continuous_and_spanned(corpus):
    _, c = corpus
    multi = [s for s in c.samples if s["kind"] == "multi"][:20]
    for s in multi:
        clip = c.materialize(s)
        spans = [sa["span"] for sa in s["sub_actions"]]
        assert spans[0][0] == 0 and spans[-1][1] == clip.num_frames
        assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))
        step = np.linalg.norm(np.diff(clip.root_translation, axis=0), axis=1)
        assert step.max() < 0.35  # no teleport at the seams (a dash moves ~0.3 m per frame)
        assert any(w in s["captions"][0] for w in ("then", "after that"))


@pytest.mark.data
def test_mirrored_samples_swap_sides(corpus):
    _, c = corpus
    plain = next(s for s in c.samples if s["id"] == "bandai/dataset-2_wave-left-hand_normal_001")
    mirrored = next(s for s in c.samples if s["id"] == plain["id"] + "#m")
    assert "left" in plain["captions"][0] and "right" in mirrored["captions"][0]
    a, b = c.materialize(plain).positions(), c.materialize(mirrored).positions()
    np.testing.assert_allclose(a[:, JOINT_INDEX["left_wrist"], 2], b[:, JOINT_INDEX["right_wrist"], 2], atol=1e-5)


@pytest.mark.data
def test_features_and_normalisation(corpus):
    _, c = corpus
    with np.load(c.folder / "norm.npz") as norm:
        assert norm["mean"].shape == norm["std"].shape == (FEATURE_DIM,)
        assert np.all(norm["std"] > 0)
    f = encode(c.materialize(c.samples[0]))
    assert f.shape[1] == FEATURE_DIM and np.all(np.isfinite(f))


def test_caption_helpers():
    rng = np.random.default_rng(0)
    text = chain_caption("a tired person", ["walks forward", "waves the left hand"], rng)
    assert "walks forward" in text and "waves the left hand" in text
    assert mirror_text("raises the left hand, then the Right leg") == "raises the right hand, then the Left leg"


RIGS = Path(__file__).parent / "data" / "rigs"


def _library(root: Path, takes: list[str]) -> tuple[Path, Path]:
    (root / "takes").mkdir(parents=True)
    for name in takes:
        shutil.copy(RIGS / f"{name}.bvh", root / "takes" / f"{name}.bvh")
    (root / "c.csv").write_text("file,caption\n" + "".join(f"{n}.bvh,a person raises the left arm\n" for n in takes))
    return root / "takes", root / "c.csv"


def test_a_library_with_no_train_clip_says_why_and_leaves_no_corpus(tmp_path, capsys):
    takes, captions = _library(tmp_path / "two", ["mixamo", "sparse_no_collars"])  # both hash into val
    out = tmp_path / "corpus"
    assert main(["data", "build", "--bvh", str(takes), "--captions", str(captions), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "no clip landed in the train split (2 clips: val 2, test 0)" in err and err.count("\n") == 1
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # nothing half-built


def test_a_failed_rebuild_keeps_the_corpus_that_was_there(tmp_path, capsys):
    takes, captions = _library(tmp_path / "lib", ["mixamo", "cc4", "biped"])
    out = tmp_path / "corpus"
    assert main(["data", "build", "--bvh", str(takes), "--captions", str(captions), "--out", str(out), "--workers", "1"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    captions.write_text("file,caption\nmixamo.bvh,a person waves\n")  # only a val clip left
    assert main(["data", "build", "--bvh", str(takes), "--captions", str(captions), "--out", str(out), "--workers", "1"]) == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["corpus", "lib"]


@pytest.mark.data
@pytest.mark.skipif(not SAMPLES, reason="HumanML3D samples not found under ../shared/data")
def test_humanml3d_sub_ranges_drops_and_cache_names(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PGT2M_CACHE", str(tmp_path / "cache"))
    root = tmp_path / "HumanML3D"
    ids = make_humanml3d_folder(root)
    shutil.copy(root / "new_joints" / f"{ids[0]}.npy", root / "new_joints" / "extra_no_split.npy")
    shutil.copy(root / "new_joints" / f"{ids[0]}.npy", root / "new_joints" / "no_text.npy")
    with open(root / "train.txt", "a") as fh:
        fh.write("no_text\n")
    assert main(["data", "build", "--humanml3d", str(root), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "skipped extra_no_split: in none of train.txt, val.txt, test.txt" in printed
    assert "skipped no_text: no texts/no_text.txt" in printed and "2 clips or files skipped" in printed
    folder = Path(printed.strip().splitlines()[-1].split("corpus folder ")[1])
    corpus = Corpus(folder)
    ranged = [s for s in corpus.samples if s["id"].startswith(f"humanml3d/{ids[0]}@")]
    assert len(ranged) == 1 and ranged[0]["segments"][0]["start"] == 0 and ranged[0]["frames"] == 50  # 0-2.5 s at 20 fps
    assert ranged[0]["captions"] == ["a person waves with the right hand slowly.", "a man waves with the right hand"]
    assert ranged[0]["split"] == "train" and len(corpus.samples) == 12  # 6 clips + 6 ranges; the 0.5 s ranges dropped
    whole = next(s for s in corpus.samples if s["id"] == f"humanml3d/{ids[0]}")
    assert whole["captions"] == ["a person walks forward.", "someone walks forward"]
    other = tmp_path / "copy"
    shutil.copytree(root, other)
    assert build_corpus(humanml3d=other, config=BuildConfig(workers=1))["folder"] != str(folder)  # one cache per source
    assert corpus_licence(folder)["licence"].startswith("as HumanML3D's")
