"""HumanML3D new_joints -> canonical clips (the six real samples in ../shared/data)."""

import numpy as np
import pytest

from pgt2m_engine.corpus.paths import shared_data_dir
from pgt2m_engine.rig.humanml3d import HumanML3DError, import_new_joints, read_index, read_split

H3D = shared_data_dir() / "humanml3d-format"
SAMPLES = sorted((H3D / "new_joints").glob("*.npy")) if H3D.is_dir() else []


@pytest.mark.data
@pytest.mark.skipif(not SAMPLES, reason=f"HumanML3D samples not found under {H3D}")
@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.stem)
def test_round_trip_reproduces_joint_positions(path):
    result = import_new_joints(path, keep_proportions=True)
    assert result.error_max < 1e-4  # FK of the recovered rotations vs the file's joints (m)
    assert result.clip.num_frames == np.load(path).shape[0]
    canonical = import_new_joints(path)
    assert canonical.error_mean < 0.08  # onto the canonical proportions


@pytest.mark.data
@pytest.mark.skipif(not SAMPLES, reason=f"HumanML3D samples not found under {H3D}")
def test_index_and_splits():
    rows = read_index(H3D)
    assert {"source_path", "start_frame", "end_frame", "new_name"} <= set(rows[0])
    assert len(read_split(H3D, "test")) > 1000


def test_bad_new_joints(tmp_path):
    bad = tmp_path / "x.npy"
    np.save(bad, np.zeros((10, 21, 3)))
    with pytest.raises(HumanML3DError, match="shape"):
        import_new_joints(bad)


@pytest.mark.data
@pytest.mark.skipif(not SAMPLES, reason=f"HumanML3D samples not found under {H3D}")
def test_data_build_from_a_humanml3d_folder(tmp_path):
    # HumanML3D's captions are not in ../shared/data: a folder laid out like the dataset is made
    # from the six real sample clips with hand-written captions in its texts/ format
    import shutil

    from pgt2m_engine.corpus.build import Corpus, build_corpus

    root = tmp_path / "HumanML3D"
    (root / "new_joints").mkdir(parents=True)
    (root / "texts").mkdir()
    for p in SAMPLES:
        shutil.copy(p, root / "new_joints" / p.name)
        (root / "texts" / f"{p.stem}.txt").write_text(
            f"a person moves around#a/DET person/NOUN#0.0#0.0\nsomeone performs motion {p.stem}#x#0.0#0.0\n"
            "only the middle part#x#1.0#2.0\n")
    ids = [p.stem for p in SAMPLES]
    for name, part in (("train", ids[:4]), ("val", ids[4:5]), ("test", ids[5:])):
        (root / f"{name}.txt").write_text("\n".join(part) + "\n")
    stats = build_corpus(out=tmp_path / "corpus", humanml3d=root)
    assert stats["clips"] == 6 and not stats["failed"]
    assert {k: v["source_clips"] for k, v in stats["splits"].items()} == {"train": 4, "val": 1, "test": 1}
    corpus = Corpus(tmp_path / "corpus")
    sample = next(s for s in corpus.samples if s["id"] == f"humanml3d/{ids[0]}")
    assert sample["captions"] == ["a person moves around", f"someone performs motion {ids[0]}"]  # sub-range caption left out
    assert corpus.materialize(sample).num_frames == np.load(SAMPLES[0]).shape[0]
    assert build_corpus(out=tmp_path / "corpus", humanml3d=root)["up_to_date"]
