"""The Guo et al. metrics on embeddings whose answers are known, the evaluator's ONNX export and
the results report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pgt2m_engine.evaluation import metrics


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def test_r_precision_perfect_and_chance():
    rng = np.random.default_rng(0)
    e = _unit(rng.standard_normal((320, 16)))
    assert metrics.r_precision(e, e, rng).tolist() == [1.0, 1.0, 1.0]
    big = _unit(rng.standard_normal((3200, 16)))
    chance = metrics.r_precision(big, _unit(rng.standard_normal((3200, 16))), np.random.default_rng(1))
    # a random motion ranks the true one uniformly among 32: top-k = k/32
    np.testing.assert_allclose(chance, [1 / 32, 2 / 32, 3 / 32], atol=0.015)
    assert chance[0] <= chance[1] <= chance[2]


def test_r_precision_drops_the_remainder_batch():
    e = _unit(np.random.default_rng(0).standard_normal((40, 8)))
    assert metrics.r_precision(e, e, np.random.default_rng(0))[0] == 1.0  # 32 scored, 8 dropped


def test_fid_matches_the_closed_form():
    rng = np.random.default_rng(0)
    a = rng.standard_normal((4000, 4))
    assert metrics.fid(a, a) == pytest.approx(0.0, abs=1e-9)
    # N(0, I) vs N(mu, 4I): |mu|^2 + 4 * (1 + 4 - 2 * 2) = |mu|^2 + 4
    b = 2.0 * rng.standard_normal((4000, 4)) + np.array([1.0, 0, 0, 0])
    assert metrics.fid(a, b) == pytest.approx(5.0, rel=0.08)


def test_mm_dist_diversity_multimodality():
    t = np.zeros((10, 3))
    m = np.zeros((10, 3))
    m[:, 0] = 2.0
    assert metrics.mm_dist(t, m) == pytest.approx(2.0)
    same = np.ones((50, 3))
    assert metrics.diversity(same, np.random.default_rng(0), pairs=30) == 0.0
    groups = np.zeros((4, 10, 3))
    groups[:, ::2, 1] = 1.0  # half the motions of each text at distance 1 from the other half
    mm = metrics.multimodality(groups, np.random.default_rng(0))
    assert 0.2 < mm < 0.8
    assert metrics.multimodality(np.zeros((4, 10, 3)), np.random.default_rng(0)) == 0.0


def test_ci95():
    assert metrics.ci95([1.0, 1.0, 1.0]) == 0.0
    assert float(metrics.ci95([0.0, 2.0])) == pytest.approx(1.96 * 1.0 / np.sqrt(2))
    np.testing.assert_allclose(metrics.ci95([[0.0, 1.0], [2.0, 1.0]]), [1.96 / np.sqrt(2), 0.0])
    assert np.isnan(metrics.ci95([3.0]))


def test_evaluator_onnx_matches_torch(tmp_path):
    torch = pytest.importorskip("torch")
    from pgt2m_engine.evaluation.evaluator import Evaluator
    from pgt2m_engine.evaluation.evaluator_net import EvaluatorConfig, MotionEncoder, TextEncoder, export_evaluator

    cfg = EvaluatorConfig(movement=32, hidden=16, text_hidden=32, embed=8)
    torch.manual_seed(0)
    motion, text = MotionEncoder(cfg).eval(), TextEncoder(cfg).eval()
    export_evaluator(motion, text, cfg, {"trained_on": {}}, tmp_path)
    np.savez(tmp_path / "norm.npz", mean=np.zeros(140, np.float32), std=np.ones(140, np.float32))
    ev = Evaluator(tmp_path, threads=1)
    rng = np.random.default_rng(0)
    feats = [rng.standard_normal((n, 140)).astype(np.float32) for n in (23, 80)]
    got = ev.embed_features(feats)
    with torch.no_grad():
        # padded batch with lengths (the training path) == one motion at a time (the ONNX path)
        x = torch.zeros(2, 80, 136)
        x[0, :23] = torch.from_numpy(feats[0][:, :-4])
        x[1] = torch.from_numpy(feats[1][:, :-4])
        want = motion(x, torch.tensor([23, 80])).numpy()
        emb = rng.standard_normal((3, 384)).astype(np.float32)
        want_t = text(torch.from_numpy(emb)).numpy()
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(got[1], want[1], atol=1e-4)
    np.testing.assert_allclose(ev.embed_texts(emb), want_t, atol=1e-5)
    # the padded row differs only where the stride-4 convolution saw padding at the end
    assert np.linalg.norm(got[0] - want[0]) < 0.5


def test_report_layout(tmp_path):
    from pgt2m_engine.evaluation.report import write_report
    from pgt2m_engine.evaluation.table import summarise

    runs = [{"r_precision": [0.5, 0.6, 0.7], "fid": 1.0 + r, "mm_dist": 0.9, "diversity": 1.1, "multimodality": 0.3} for r in range(2)]
    rows = [summarise("ours", "Ours", runs, 12.0, 64), summarise("ours_multi", "Ours, multi-action", runs, None, 20)]
    (tmp_path / "results-notes.md").write_text("## Reading the table\n\nhonest words\n")
    write_report(rows, tmp_path, command="pgt2m eval table --repeats 2", repeats=2, minutes=3.0)
    data = json.loads((tmp_path / "results.json").read_text())
    ours = data["rows"][0]
    assert ours["name"] == "ours" and ours["r_precision"] == pytest.approx([0.5, 0.6, 0.7])
    assert ours["fid"] == pytest.approx(1.5) and ours["ci95"]["fid"] == pytest.approx(1.96 * 0.5 / np.sqrt(2))
    assert set(ours["ci95"]) == {"r_precision", "fid", "mm_dist", "diversity", "multimodality", "r_precision_all",
                                 "r_precision_described", "style_accuracy", "skating", "pop_p999", "pop_max", "frame0_over_3cm", "floating_over_0_6s"}
    assert ours["r_precision_all"] is None and ours["skating"] is None  # runs without them: shown as "–"
    md = (tmp_path / "results.md").read_text()
    assert "| Ours (`ours`) | 0.500 ± 0.000" in md and "honest words" in md and "multi-action" in md
    assert (tmp_path / "results-fid.png").stat().st_size > 500


@pytest.mark.data
def test_table_end_to_end_is_cached_and_paired(tmp_path, shared_data):
    from pgt2m_engine.corpus.build import build_corpus
    from pgt2m_engine.evaluation.table import Row, build_table

    build_corpus(data_dir=shared_data)
    rows = [Row("ground_truth", "GT", real=True), Row("ours", "ours, 2 steps", steps=2)]
    logs = []
    first = build_table(rows, repeats=2, limit=64, mm=(2, 3), cache=tmp_path, log=logs.append, sentence_seeds=1)
    names = [r["name"] for r in first]
    assert names == ["ground_truth", "ground_truth_single", "ground_truth_multi", "ours", "ours_single", "ours_multi"]
    gt, ours = first[0], first[3]
    assert gt["fid"] == pytest.approx(0.0, abs=1e-6) and gt["multimodality"] is None
    assert gt["r_precision"][2] > 0.5  # real motion retrieves its own text well
    assert ours["multimodality"] > 0 and ours["repeats"] == 2 and ours["samples"] == 64
    # against every distinct test caption it is harder than within batches of 32
    assert gt["r_precision_all"][2] < gt["r_precision"][2] and 0 <= ours["r_precision_all"][0] <= ours["r_precision_all"][2]
    assert gt["r_precision_described"][0] >= gt["r_precision_all"][0]  # phrasings of one description no longer compete
    assert gt["style_accuracy"] > 0.5 and gt["style_samples"] > 0 and 0 <= ours["style_accuracy"] <= 1
    assert gt["frame0_over_3cm"] == 0 and 0 < gt["skating"] < 0.2 and ours["pop_max"] >= ours["pop_p999"] > 0
    assert len(ours["real_sentences"]) == 41 and "real_sentences" not in gt
    assert len(list(tmp_path.glob("ours-r*.npz"))) == 2 and (tmp_path / "ours-sentences-s1.npz").is_file()
    again = build_table(rows, repeats=2, limit=64, mm=(2, 3), cache=tmp_path, log=logs.append, sentence_seeds=1)
    assert again[3]["fid"] == ours["fid"]  # read back from the cache, not regenerated
    assert again[3]["pop_p999"] == ours["pop_p999"] and again[3]["real_sentences"] == ours["real_sentences"]


def test_a_rows_model_folder_brings_the_memory_it_was_trained_with(tmp_path):
    from pgt2m_engine.evaluation.table import Row, _row_memory

    assert _row_memory(Row("ours", "shipped")) is None
    folder = tmp_path / "no_pose"
    (folder / "model").mkdir(parents=True)
    (folder / "model" / "model.json").write_text("{}")
    assert _row_memory(Row("no_pose", "ablation", model=str(folder))) is None  # none in it: the shipped one
    (folder / "pose_memory").mkdir()
    (folder / "pose_memory" / "memory.npz").write_bytes(b"")
    assert _row_memory(Row("no_pose", "ablation", model=str(folder))) == folder / "pose_memory" / "memory.npz"
    assert _row_memory(Row("no_pose", "ablation", model=str(folder / "model"))) is None  # the bare model: shipped
    assert _row_memory(Row("k32", "k=32", memory=str(tmp_path / "m.npz"))) == tmp_path / "m.npz"
