"""A studio's own mocap library: data build --bvh/--captions over rigs of every naming, the
report of what was skipped, and (with ../shared/data) fine-tune -> export -> generate --model."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from pgt2m_engine.cli import main
from pgt2m_engine.corpus.build import build_corpus
from pgt2m_engine.errors import Pgt2mError

RIGS = Path(__file__).parent / "data" / "rigs"


@pytest.fixture
def library(tmp_path) -> Path:
    """Every naming fixture as a studio's takes, each captioned; one named file is missing and one
    take has no caption."""
    bvh = tmp_path / "takes"
    bvh.mkdir()
    for f in RIGS.glob("*.bvh"):
        shutil.copy(f, bvh / f.name)
    rows = ["file,caption,start,end"]
    for f in sorted(RIGS.glob("*.bvh")):
        if f.stem == "vrm":
            continue  # left without a caption
        if f.stem == "mixamo":  # two sub-actions with their spans (seconds)
            rows += ["mixamo.bvh,raises the left arm,0,0.05", "mixamo.bvh,bends the right knee,0.05,0.1"]
        else:
            rows.append(f"{f.name},a person raises the left arm and bends the right knee,,")
    rows.append("not_here.bvh,a person waves,,")
    (tmp_path / "captions.csv").write_text("\n".join(rows) + "\n")
    return tmp_path


def test_build_from_a_library_of_every_naming(library, capsys):
    out = library / "corpus"
    code = main(["data", "build", "--bvh", str(library / "takes"), "--captions", str(library / "captions.csv"),
                 "--out", str(out), "--workers", "1"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "not_here.bvh: named in captions.csv but not found" in printed
    assert "vrm.bvh: no caption in captions.csv" in printed
    stats = json.loads((out / "stats.json").read_text())
    assert stats["clips"] == len(list(RIGS.glob("*.bvh"))) - 1  # every naming imported through the mapper
    samples = {json.loads(line)["id"]: json.loads(line) for line in (out / "samples.jsonl").read_text().splitlines()}
    mixamo = samples["library/mixamo"]
    assert mixamo["captions"] == ["raises the left arm then bends the right knee"]
    assert [s["texts"] for s in mixamo["sub_actions"]] == [["raises the left arm"], ["bends the right knee"]]
    assert [s["span"] for s in mixamo["sub_actions"]] == [[0, 1], [1, 2]]  # 20 fps, clipped to the clip


def test_json_captions_and_bad_captions_files(library, tmp_path, capsys):
    (library / "c.json").write_text(json.dumps([{"file": "mixamo.bvh", "captions": ["a person waves"]},
                                                {"file": "cc4.bvh", "caption": "a person bows"}]))
    stats = build_corpus(tmp_path / "j", library=(library / "takes", library / "c.json"))
    assert stats["clips"] == 2 and any("biped.bvh: no caption" in f for f in stats["failed"])
    (library / "bad.json").write_text("{")
    with pytest.raises(Pgt2mError, match="not JSON"):
        build_corpus(tmp_path / "b", library=(library / "takes", library / "bad.json"))
    (library / "bad.csv").write_text("name,text\nx.bvh,a\n")
    with pytest.raises(Pgt2mError, match="header with 'file' and 'caption'"):
        build_corpus(tmp_path / "c", library=(library / "takes", library / "bad.csv"))
    (library / "overlap.json").write_text(json.dumps([
        {"file": "mixamo.bvh", "sub_actions": [{"text": "walks", "start": 0, "end": 2}, {"text": "waves", "start": 1, "end": 3}]},
        {"file": "cc4.bvh", "caption": "a person bows"}]))
    stats = build_corpus(tmp_path / "o", library=(library / "takes", library / "overlap.json"))
    assert any("mixamo.bvh: sub-actions 'walks' and 'waves' overlap" in f for f in stats["failed"])
    assert main(["data", "build", "--bvh", str(library / "takes")]) == 2
    assert "--bvh DIR and --captions FILE go together" in capsys.readouterr().err


@pytest.mark.data
@pytest.mark.slow
def test_fine_tune_export_and_generate_with_the_library_model(raw_bvh, tmp_path, capsys):
    """The tutorial's steps (docs/own-mocap.md) on 24 CMU takes: build, fine-tune the shipped model
    a few steps, build its pose memory, export a model folder, generate with it."""
    pytest.importorskip("torch")
    takes = tmp_path / "takes"
    takes.mkdir()
    captions = (Path(__file__).parents[1] / "docs" / "examples" / "library-captions.csv").read_text()
    for line in captions.splitlines()[1:]:
        name = line.split(",")[0]
        src = raw_bvh / "All_BVH" / "subjects" / name.split("_")[0] / name
        if src.is_file():
            shutil.copy(src, takes / name)
    (tmp_path / "captions.csv").write_text(captions)
    corpus, run, folder = tmp_path / "corpus", tmp_path / "run", tmp_path / "my-model"
    assert main(["data", "build", "--bvh", str(takes), "--captions", str(tmp_path / "captions.csv"), "--out", str(corpus)]) == 0
    assert main(["memory", "build", "--corpus", str(corpus), "--k", "8", "--out", str(tmp_path / "memory.npz")]) == 0
    assert main(["train", "--config", str(Path(__file__).parents[1] / "configs" / "default.toml"), "--init", "assets/model",
                 "--corpus", str(corpus), "--memory", str(tmp_path / "memory.npz"), "--steps", "2", "--out", str(run)]) == 0
    assert main(["memory", "action-stats", "--corpus", str(corpus), "--out", str(tmp_path / "stats.npz")]) == 0
    assert main(["export-model", str(run / "checkpoint.pt"), "--out", str(folder), "--memory", str(tmp_path / "memory.npz"),
                 "--action-stats", str(tmp_path / "stats.npz")]) == 0
    assert (folder / "pose_memory" / "action_stats.npz").read_bytes() == (tmp_path / "stats.npz").read_bytes()
    meta = json.loads((folder / "model" / "model.json").read_text())
    assert meta["init"]["id"].startswith("pgt2m-default@") and meta["steps"] == meta["init"]["steps"] + 2
    capsys.readouterr()
    assert main(["generate", "a person walks forward", "--seconds", "2", "--steps", "4", "--model", str(folder),
                 "--out", str(tmp_path / "c.npz"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["frames"] == 40
