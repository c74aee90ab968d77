"""The eval table's measures beyond Guo et al.'s: R-precision against every test caption, the
caption draw that skips captions the model cannot take, the cache that keeps joint positions for
the physical measures, the real sentences, and the report's new tables."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pgt2m_engine.evaluation import metrics

# the two corpus-v3 test captions the splitter cuts into 7 sub-actions ("dances ballet, leaps and
# turns" becomes "dances", "ballet", "leaps", "turns"): more than the model's 6 guide slots
SEVEN = ("a person lifts both arms up. then the person dances ballet, leaps and turns, and then turns right while walking",
         "first a person lifts both arms up, after that the person dances ballet, leaps and turns, and then turns right while walking")


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def test_r_precision_all_known_answers():
    rng = np.random.default_rng(0)
    caps = _unit(rng.standard_normal((50, 8)))
    own = rng.integers(0, 50, 300)
    assert metrics.r_precision_all(caps, caps[own], own).tolist() == [1.0, 1.0, 1.0]
    # a motion nearer another caption than its own ranks second; a tie counts for the own one
    axes = np.eye(6)
    assert metrics.r_precision_all(axes, _unit(axes[0] * 0.4 + axes[1] * 0.6)[None], np.array([0])).tolist() == [0.0, 1.0, 1.0]
    assert metrics.r_precision_all(axes, _unit(axes[0] + axes[1])[None], np.array([0])).tolist() == [1.0, 1.0, 1.0]
    # among descriptions (captions 0 and 1 say the same; 1 and 2 are shared by two), the nearest
    # caption of a description stands for it
    groups = [np.array([0, 1]), np.array([1, 2]), np.array([3]), np.array([4]), np.array([5])]
    m = _unit(axes[1] * 0.6 + axes[3] * 0.4)[None]
    assert metrics.r_precision_all(axes, m, np.array([0]), groups).tolist() == [1.0, 1.0, 1.0]  # tied with group 1
    assert metrics.r_precision_all(axes, m, np.array([2]), groups).tolist() == [0.0, 0.0, 1.0]  # groups 0 and 1 nearer
    # random motions rank their caption uniformly among all 50
    big = _unit(rng.standard_normal((5000, 8)))
    chance = metrics.r_precision_all(caps, big, rng.integers(0, 50, 5000))
    np.testing.assert_allclose(chance, [1 / 50, 2 / 50, 3 / 50], atol=0.01)


def test_captions_over_the_guide_slots_are_never_drawn():
    """The table's crash: a test caption cut into 7 sub-actions, which the generator refuses
    (the model takes 6 at once). The draw leaves such captions out, for every row alike."""
    from pgt2m_engine.evaluation.table import TestSet, _caption_draw, drawable_captions, guide_slots

    texts = sorted([*SEVEN, "a person walks forward", "a person lifts both arms up, then dances ballet"])
    ok = drawable_captions(texts, guide_slots())
    assert guide_slots() == 6
    assert [t for t, k in zip(texts, ok) if not k] == sorted(SEVEN)
    seven = [texts.index(t) for t in SEVEN]
    test = TestSet([np.zeros((40, 140))] * 3, [seven + [texts.index("a person walks forward")], seven + [0, 1], [0]],
                   texts, np.zeros((len(texts), 384)), np.zeros(3, bool), drawable=ok)
    drawn = np.concatenate([_caption_draw(test, r) for r in range(50)])
    assert not set(drawn) & set(seven) and set(drawn) >= {texts.index("a person walks forward")}
    test.captions = [seven]
    with pytest.raises(Exception, match="no caption the model can take"):
        _caption_draw(test, 0)


@pytest.mark.slow
def test_the_generator_refuses_what_the_draw_leaves_out():
    from pgt2m_engine.generate import GenerationError, Generator, Settings

    with pytest.raises(GenerationError, match="at most 6 at once"):
        Generator().generate(SEVEN[0], Settings(seconds=8.0, steps=1))


def _tiny_test_set():
    from pgt2m_engine.evaluation.table import TestSet

    texts = ["a happy person walks forward happily", "a person kicks", "a person walks forward, then bows"]
    return TestSet([np.zeros((44, 140), np.float32), np.zeros((30, 140), np.float32)], [[0], [1, 2]], texts,
                   np.zeros((3, 384), np.float32), np.array([False, True]), styles=["happy", None],
                   drawable=np.ones(3, bool))


@pytest.mark.slow
def test_generated_motions_are_cached_with_their_joints(tmp_path, monkeypatch):
    from pgt2m_engine.evaluation import table
    from pgt2m_engine.evaluation.evaluator import Evaluator
    from pgt2m_engine.evaluation.physics import physics_report

    test, row, ev = _tiny_test_set(), table.Row("ours", "ours, 1 step", steps=1), Evaluator(threads=1)
    first = table.generated_embeddings(row, test, ev, 0, tmp_path, mm=(1, 2), log=lambda *_: None, threads=1)
    assert first["motion"].shape[0] == 2 and first["mm"].shape[:2] == (1, 2)
    assert [p.shape for p in first["positions"]] == [(44, 22, 3), (30, 22, 3)]
    assert all(p.dtype == np.float32 for p in first["positions"])

    def no_generation(*_a, **_k):
        raise AssertionError("regenerated although cached")

    monkeypatch.setattr(table, "_generator", no_generation)
    again = table.generated_embeddings(row, test, ev, 0, tmp_path, mm=(1, 2), log=lambda *_: None, threads=1)
    np.testing.assert_array_equal(again["motion"], first["motion"])
    for a, b in zip(again["positions"], first["positions"]):
        np.testing.assert_array_equal(a, b)
    # the measures read the cached joints: the same numbers as physics.py on them
    got = table.score(np.zeros((2, 4)), _unit(np.ones((2, 4))), _unit(np.ones((2, 4))), None, 0, positions=again["positions"])
    want = physics_report([(p, 20.0) for p in first["positions"]])
    assert got["skating"] == want.skating and got["pop_p999"] == want.pop_p999 and got["frame0_over_3cm"] == want.frame0_over_3cm
    # another caption for a sample is another file's worth of motion, not this one
    test.texts[0] = "a sad person walks forward sadly"
    with pytest.raises(AssertionError, match="regenerated"):
        table.generated_embeddings(row, test, ev, 0, tmp_path, mm=(1, 2), log=lambda *_: None, threads=1)


def test_named_styles_and_style_accuracy():
    from pgt2m_engine.evaluation.style import STYLES, StyleHead
    from pgt2m_engine.evaluation.table import Targets, named_styles, score

    test = _tiny_test_set()
    named = named_styles(test, np.array([0, 1]))
    assert named.tolist() == [STYLES.index("happy"), -1]
    e = np.eye(4, dtype=np.float32)[:2]
    w = np.zeros((4, len(STYLES)))
    w[0, STYLES.index("happy")] = 1.0
    head = StyleHead(w, np.zeros(len(STYLES)), np.zeros(4), np.ones(4))
    targets = Targets(e, np.array([0, 1]), [np.array([0]), np.array([1])], np.array([0, 1]), named)
    got = score(e, e, e, None, 0, targets, head)
    assert got["style_accuracy"] == 1.0 and got["style_samples"] == 1
    assert got["r_precision_all"] == [1.0, 1.0, 1.0] and got["r_precision_described"] == [1.0, 1.0, 1.0]
    none = replace(targets, styles=np.array([-1, -1]))
    assert score(e, e, e, None, 0, none, head)["style_accuracy"] is None


def test_descriptions_join_samples_of_the_same_phrases_and_style():
    from pgt2m_engine.evaluation.table import descriptions

    def sample(clip, texts, captions, mirror=False):
        return {"segments": [{"clip": clip}], "sub_actions": [{"texts": texts}], "captions": captions, "mirror": mirror}

    samples = [sample("bandai/dataset-1_walk_happy_001", ["walks forward"], ["a happy person walks forward", "a person walks forward happily"]),
               sample("bandai/dataset-1_walk_happy_002", ["walks forward"], ["a cheerful person walks forward"]),
               sample("bandai/dataset-1_walk_sad_001", ["walks forward"], ["a sad person walks forward"]),
               sample("cmu/001_01", ["walks forward"], ["a person walks forward"])]
    texts = sorted({c for s in samples for c in s["captions"]})
    own, groups = descriptions(samples, {t: i for i, t in enumerate(texts)})
    assert own.tolist() == [0, 0, 1, 2]
    assert [[texts[i] for i in g] for g in groups] == [
        ["a cheerful person walks forward", "a happy person walks forward", "a person walks forward happily"],
        ["a sad person walks forward"], ["a person walks forward"]]


def test_sentence_results_use_the_realism_checks():
    from pgt2m_engine.evaluation.realism import real_sentence_passes, real_sentences, sentence_passed
    from pgt2m_engine.evaluation.table import sentence_results

    rng = np.random.default_rng(0)
    motions = [[rng.standard_normal((40, 22, 3)).astype(np.float32) * 0.1 + [0, 0, 1] for _ in range(3)]
               for _ in real_sentences()]
    got = sentence_results(motions)
    assert len(got) == len(real_sentences()) == 41
    first = real_sentences()[0]
    assert got[0]["passed"] == sum(real_sentence_passes(first["check"], first["value"], p) for p in motions[0])
    assert got[0]["of"] == 3 and sentence_passed({"passed": 2, "of": 3}) and not sentence_passed({"passed": 1, "of": 3})


def test_report_shows_the_new_columns(tmp_path):
    from pgt2m_engine.evaluation.report import write_report
    from pgt2m_engine.evaluation.table import summarise

    base = {"r_precision": [0.5, 0.6, 0.7], "fid": 1.0, "mm_dist": 0.9, "diversity": 1.1, "multimodality": None,
            "r_precision_all": [0.1, 0.2, 0.3], "r_precision_described": [0.2, 0.3, 0.5], "style_accuracy": 0.4, "style_samples": 10, "skating": 0.03,
            "pop_p999": 3.4, "pop_max": 18.0, "frame0_over_3cm": 0, "floating_over_0_6s": 1}
    gt = summarise("ground_truth", "GT", [base, base | {"floating_over_0_6s": 2}], 0.0, 64)
    ours = summarise("ours", "Ours", [base, base], 12.0, 64)
    ours["real_sentences"] = [{"text": "t", "check": "jump", "value": "", "passed": 2, "of": 3},
                              {"text": "u", "check": "kick-side", "value": "left", "passed": 1, "of": 3}]
    ours["real_sentences_passed"] = 1
    write_report([gt, ours], tmp_path, command="pgt2m eval table --repeats 2", repeats=2, minutes=1.0)
    md = (tmp_path / "results.md").read_text()
    assert "| Ours (`ours`) | 0.100 ± 0.000 | 0.300 ± 0.000 | 0.200 ± 0.000 | 0.500 ± 0.000 | 0.400 ± 0.000 (10) |" in md
    assert "| Ours (`ours`) | 0.030 ± 0.000 | 3.400 ± 0.000 | 18.000 ± 0.000 | 0 of 64 | 1 of 64 | 1 of 2 |" in md
    assert "| 0 of 64 | 1.5 ± 0.7 of 64 | – |" in md  # the ground truth's floating clips averaged over repeats
    assert "| jump | 1 | 1 |" in md and "| kick-side left | 1 | 0 |" in md and "| all | 2 | 1 |" in md


def test_a_missing_model_folder_fails_before_any_row_is_generated(tmp_path):
    from pgt2m_engine.errors import Pgt2mError
    from pgt2m_engine.evaluation.table import Row, build_table

    with pytest.raises(Pgt2mError, match="no model.json"):
        build_table([Row("ours", "shipped"), Row("no_pose", "missing", model=str(tmp_path / "none"))], repeats=1,
                    cache=tmp_path, log=lambda *_: None)


@pytest.mark.data
def test_the_shipped_evaluator_and_style_head_never_saw_a_test_clip(shared_data):
    import json

    from pgt2m_engine.assets import assets_dir
    from pgt2m_engine.corpus.build import Corpus, build_corpus
    from pgt2m_engine.evaluation.style import STYLES, StyleHead, sample_style

    build_corpus(data_dir=shared_data)
    samples = Corpus().samples
    test = {g["clip"] for s in samples if s["split"] == "test" for g in s["segments"]}
    trained = json.loads((assets_dir() / "evaluator" / "evaluator.json").read_text())["trained_on"]["source_clips"]
    assert test and not test & set(trained)
    head = StyleHead.load()
    styled_train = {s["segments"][0]["clip"] for s in samples if s["split"] == "train" and sample_style(s)}
    assert head.meta["train_source_clips"] == len(styled_train) and not styled_train & test
    assert head.w.shape[1] == len(STYLES) == 15 and head.meta["test"]["accuracy"] > 0.9
