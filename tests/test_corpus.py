"""The training corpus built from ../shared/data (built once into the user cache, ~2-4 min)."""

import numpy as np
import pytest

from pgt2m_engine.corpus.build import Corpus, build_corpus
from pgt2m_engine.corpus.captions import chain_caption, mirror_text
from pgt2m_engine.features import FEATURE_DIM, encode
from pgt2m_engine.skeleton import JOINT_INDEX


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
